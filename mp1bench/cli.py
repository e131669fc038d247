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


def _cmd_train(args: argparse.Namespace) -> int:
    from mp1bench.profiles import resolve
    from mp1bench.store import RunDir
    from mp1bench.train import NonFiniteLoss, Preempted, train

    spec, _, _, prof = resolve(args.method, args.task, args.seed, args.profile, args.overrides)
    run = RunDir.of(spec.run_id, args.results)
    print(f"run {spec.run_id}: {run.path}", flush=True)
    try:
        summary = train(spec, results=args.results, data=args.data, runtime=args.runtime)
    except NonFiniteLoss as exc:
        print(f"mp1bench: run failed: {exc} (see {run.error})", file=sys.stderr)
        return 1
    except Preempted as exc:
        print(f"mp1bench: stopped: {exc}; run the same command again to resume", file=sys.stderr)
        return 3
    rates = ", ".join(
        f"{e}:{r:.2f}" for e, r in zip(summary["eval_epochs"], summary["success_rates"])
    )
    print(
        f"{spec.method} on {spec.task} seed {spec.seed} [{prof.name} profile"
        f"{'' if prof.is_paper else ', reduced: not comparable to the paper'}]: "
        f"top-5 success {summary['top5_mean']:.3f}, final {summary['final']:.3f}; "
        f"per-epoch success {rates}; {summary['infer_ms_median']:.1f} ms per action chunk; "
        f"{summary['wall_s']:.0f} s"
    )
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

    p = sub.add_parser("train", help="train and evaluate one method on one task")
    p.add_argument("method")
    p.add_argument("task")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--profile", default="smoke", help="smoke | cpu | paper | path/to/profile.toml")
    p.add_argument("--results", default=None, help="results root (default $MP1BENCH_RESULTS)")
    p.add_argument("--data", default=None, help="demo root (default $MP1BENCH_DATA or ./data)")
    p.add_argument(
        "--runtime",
        action="append",
        default=[],
        metavar="key=value",
        help="inference-only setting (device, nfe, ddim_steps), not part of the run id",
    )
    p.add_argument("overrides", nargs="*", metavar="key=value")
    p.set_defaults(func=_cmd_train)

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
