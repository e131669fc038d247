"""The `mp1bench` console script; the only place that turns errors into exit statuses.

One module per group of commands (`inspect`, `make`, `sweep`, `outputs`), each holding its
commands and the functions that add their parsers."""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence

from mp1bench.cli import inspect, make, outputs, sweep
from mp1bench.cli.common import Parser
from mp1bench.errors import UserError

ADD_COMMANDS = (
    inspect.add_list,
    inspect.add_config,
    make.add_train,
    make.add_eval,
    sweep.add_sweep_and_status,
    outputs.add_report,
    outputs.add_latency,
    inspect.add_tasks,
    inspect.add_show,
    make.add_demos,
    make.add_import_minari,
)


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of every sub-command."""
    parser = Parser(
        prog="mp1bench",
        description="Train and compare point-cloud manipulation policies (MP1, DP3, Simple DP3, "
        "FlowPolicy) on Meta-World and Adroit, and turn the runs into the paper's tables.",
        epilog="Example: mp1bench train mp1 push --profile cpu; mp1bench COMMAND --help",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)

    for add in ADD_COMMANDS:
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return 0 on success, 2 for a user error (one line on stderr)."""
    try:
        parser = build_parser()
        args, extra = parser.parse_known_args(argv)
        if extra:  # key=value overrides may come after options (`train mp1 t --seed 1 lr=1`)
            if hasattr(args, "overrides") and all("=" in e and e[0] != "-" for e in extra):
                args.overrides = [*args.overrides, *extra]
            else:
                raise UserError(f"unrecognized arguments: {' '.join(extra)}")
        logging.basicConfig(
            level=logging.INFO if args.verbose else logging.WARNING,
            format="%(levelname)s %(name)s: %(message)s",
        )
        return int(args.func(args) or 0)
    except UserError as exc:
        print(f"mp1bench: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mp1bench: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:  # a read-only folder, a full disk: one line naming the path
        if isinstance(exc, BrokenPipeError):
            sys.stderr.close()
            return 0
        where = f": {exc.filename}" if exc.filename else ""
        print(f"mp1bench: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 2
