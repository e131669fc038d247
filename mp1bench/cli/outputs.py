"""The commands that write results: `report` (tables, figures) and `latency`."""

from __future__ import annotations

import argparse
from typing import Any

from mp1bench.cli.common import add_roots, seed, split

# Imports of the harness sit inside the commands: `mp1bench --help` and a mistyped command
# answer without importing torch, MuJoCo or the suites (seconds on a laptop).


def _cmd_report(args: argparse.Namespace) -> int:
    from mp1bench.report import build_report

    seeds = [seed(s) for s in split(args.seeds)] or None
    print(build_report(args.experiment, args.results, args.out, args.profile, seeds))
    return 0


def _cmd_latency(args: argparse.Namespace) -> int:
    from mp1bench import registry
    from mp1bench.files import write_json
    from mp1bench.latency import measure_latency
    from mp1bench.records.layout import results_root
    from mp1bench.report.tables import latency_markdown

    reps = args.reps or (20 if args.size == "paper" else 50)
    methods = split(args.methods) or registry.POLICIES.names()
    for method in methods:
        registry.get_policy_class(method)  # unknown names fail here, in one line
    rows = measure_latency(
        methods,
        size=args.size,
        device=args.device,
        batch=args.batch,
        reps=reps,
        train=args.train,
        fast=args.fast,
    )
    print(latency_markdown(rows))
    path = results_root(args.results) / "latency" / f"{args.device}_{args.size}.json"
    write_json(path, rows)
    print(f"written to {path}")
    return 0


def add_report(sub: Any) -> None:
    """Add the `report` command to the sub-command parsers `sub`."""
    p = sub.add_parser(
        "report",
        help="tables and figures of an experiment from stored runs",
        epilog="Example: mp1bench report table1 --profile cpu --seeds 0 --out results/table1_cpu",
    )
    p.add_argument("experiment", help="smoke | mini | table1 | ablations | curves | path.toml")
    add_roots(p, data=False)
    p.add_argument("--out", default=None, help="output folder (default <results>/reports/<exp>)")
    p.add_argument("--profile", help="the profile whose runs to report (default: the experiment's)")
    p.add_argument("--seeds", nargs="+", help="only these seeds (e.g. 0 for a first tier)")
    p.set_defaults(func=_cmd_report)


def add_latency(sub: Any) -> None:
    """Add the `latency` command to the sub-command parsers `sub`."""
    p = sub.add_parser(
        "latency",
        help="time predict_action (and a training step) per method",
        epilog="Example: mp1bench latency --size cpu --train",
    )
    p.add_argument(
        "--methods", nargs="+", default=None, help="methods to time (default: every policy)"
    )
    p.add_argument("--size", choices=["cpu", "paper"], default="cpu", help="network sizes")
    p.add_argument("--device", choices=["cpu", "cuda"], default="cpu", help="where to time")
    p.add_argument("--batch", type=int, default=1, help="observations per call (default 1)")
    p.add_argument("--reps", type=int, default=0, help="repetitions (default 50 cpu / 20 paper)")
    p.add_argument("--train", action="store_true", help="also time one training step")
    p.add_argument("--fast", action="store_true", help="the fast inference path")
    p.add_argument("--results", default=None, help="results root (writes <results>/latency/)")
    p.set_defaults(func=_cmd_latency)
