"""The `mp1bench` console script; the only place that turns errors into exit statuses.

One module per group of commands (`inspect`, `make`, `sweep`, `outputs`), each holding its
commands and the functions that add their parsers."""

from __future__ import annotations

import argparse
import logging
import select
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
        print(
            "mp1bench: interrupted; run the same command again to resume (finished runs are "
            "kept, a run in training goes on from its last checkpoint)",
            file=sys.stderr,
        )
        return 130
    except OSError as exc:  # a read-only folder, a full disk: one line naming the path
        if isinstance(exc, BrokenPipeError) and stdout_closed():  # `mp1bench list | head -1`
            sys.stderr.close()
            return 0
        where = f": {exc.filename}" if exc.filename else ""
        if isinstance(exc, BrokenPipeError | ConnectionResetError):
            where += " (a pipe to another process, not stdout)"
        print(f"mp1bench: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 2


def stdout_closed() -> bool:
    """Return True when stdout is a pipe or socket whose reader has gone (a BrokenPipeError
    from any other pipe, such as an evaluation worker's, is an error, not a closed stdout)."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # no file behind it (a test's capture)
        return False
    poller = select.poll()
    poller.register(fd, 0)  # POLLERR and POLLHUP are reported whatever the mask
    return any(ev & (select.POLLERR | select.POLLHUP) for _, ev in poller.poll(0))
