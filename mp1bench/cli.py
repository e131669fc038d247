"""The `mp1bench` console script; the only place that turns errors into exit statuses."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from collections.abc import Sequence

from mp1bench.errors import UserError


class _Parser(argparse.ArgumentParser):
    """An argparse parser whose usage errors become UserError (one line, exit status 2)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UserError(f"{self.prog}: {message}")


def _cmd_list(args: argparse.Namespace) -> int:
    from mp1bench import registry

    if args.what == "policies":
        for name in registry.POLICIES.names():
            print(f"{name:16s} {registry.POLICIES.targets()[name]}")
        return 0
    for suite_name, suite in registry.all_suites().items():
        rows = [suite.task_info(t) for t in suite.task_names()]
        if args.table1:
            rows = [r for r in rows if r.in_table1]
        groups: dict[str, list[str]] = {}
        for row in rows:
            groups.setdefault(row.difficulty, []).append(row.name)
        print(f"{suite_name} ({len(rows)} tasks)")
        for difficulty, names in groups.items():
            print(f"  {difficulty} ({len(names)}): {', '.join(names)}")
    return 0


def _cmd_config(args: argparse.Namespace) -> int:
    from mp1bench import registry
    from mp1bench.config import apply_overrides, to_dict

    cls = registry.get_policy_class(args.method)
    cfg = apply_overrides(cls.config_class(), args.overrides, what=f"policy {args.method}")
    print(json.dumps(to_dict(cfg), indent=2, sort_keys=True))
    return 0


def _cmd_demos(args: argparse.Namespace) -> int:
    from mp1bench.data.demos import generate_demos

    path = generate_demos(args.task, n=args.n, points=args.points, seed=args.seed, root=args.data)
    print(path)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of every sub-command."""
    parser = _Parser(prog="mp1bench", description=__doc__)
    parser.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("list", help="list installed policies or tasks")
    p.add_argument("what", choices=["policies", "tasks"])
    p.add_argument("--table1", action="store_true", help="only the paper's Table 1 tasks")
    p.set_defaults(func=_cmd_list)

    p = sub.add_parser("config", help="print a policy's config after key=value overrides")
    p.add_argument("method")
    p.add_argument("overrides", nargs="*", metavar="key=value")
    p.set_defaults(func=_cmd_config)

    p = sub.add_parser("demos", help="generate expert demonstrations for a task")
    p.add_argument("task")
    p.add_argument("--n", type=int, default=10, help="episodes to keep")
    p.add_argument("--points", type=int, default=512)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--data", default=None, help="data root (default $MP1BENCH_DATA or ./data)")
    p.set_defaults(func=_cmd_demos)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return 0 on success, 2 for a user error (one line on stderr)."""
    try:
        args = build_parser().parse_args(argv)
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
