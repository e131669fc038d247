"""The commands that make data and runs: `demos`, `import-minari`, `train`."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from mp1bench.cli.common import add_roots, add_store_options, profile_names, seed
from mp1bench.errors import UserError

# Imports of the harness sit inside the commands: `mp1bench --help` and a mistyped command
# answer without importing torch, MuJoCo or the suites (seconds on a laptop).


def _cmd_demos(args: argparse.Namespace) -> int:
    from mp1bench.data.demos import generate_demos

    path = generate_demos(args.task, n=args.n, points=args.points, seed=args.seed, root=args.data)
    print(path)
    return 0


def _cmd_import_minari(args: argparse.Namespace) -> int:
    from mp1bench.data.minari_import import import_minari

    path = import_minari(
        args.task, args.dataset_dir, n=args.n, points=args.points, seed=args.seed, root=args.data
    )
    print(path)
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    from mp1bench.profiles import configs_of, resolve, runtime_items, split_inference_only
    from mp1bench.records import RunRecords
    from mp1bench.registry import get_policy_class
    from mp1bench.runner import Job
    from mp1bench.runner.run import run_one
    from mp1bench.train import NonFiniteLoss

    overrides, runtime = split_inference_only(args.overrides, get_policy_class(args.method))
    runtime = [*runtime, *args.runtime]
    spec, _, train, prof = resolve(args.method, args.task, seed(args.seed), args.profile, overrides)
    configs_of(spec, runtime)  # runtime values are checked before anything is written
    records = RunRecords.of(spec.run_id, args.results)
    print(f"run {spec.run_id}: {records.path}", flush=True)
    if runtime:
        print(f"runtime settings (not part of the run id): {' '.join(runtime)}", flush=True)
    job = Job(spec, group="train", variant="default", settings=runtime_items(train))
    outcome = run_one(job, args.results, args.data, runtime, progress=True, record_refusals=False)
    if outcome.status == "busy":
        raise UserError(f"run {spec.run_id} is being trained by another process ({outcome.error})")
    if outcome.status == "refused":
        raise outcome.cause  # type: ignore[misc]  # bad input, a full disk: one line, exit 2
    if outcome.status == "preempted":
        print(f"mp1bench: stopped: {outcome.error}; run the same command again to resume",
              file=sys.stderr)  # fmt: skip
        return outcome.exit_code
    if outcome.status == "failed":  # a non-finite loss, a method's own bug (a plugin's loss)
        exc = outcome.cause
        if isinstance(exc, NonFiniteLoss):
            said = f"{exc} (see {records.error_path})"
        else:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
            said = f"{type(exc).__name__}: {first} (traceback in {records.error_path})"
        print(f"mp1bench: run failed: {said}", file=sys.stderr)
        return outcome.exit_code
    summary = outcome.summary or {}
    rates = ", ".join(
        f"{e}:{r:.2f}" for e, r in zip(summary["eval_epochs"], summary["success_rates"])
    )
    print(
        f"{spec.method} on {spec.task} seed {spec.seed} [{prof.name} profile"
        f"{', reduced: not comparable to the paper' if prof.reduced else ''}]: "
        f"top-5 success {summary['top5_mean']:.3f}, final {summary['final']:.3f}; "
        f"per-epoch success {rates}; {summary['infer_ms_median']:.1f} ms per action chunk; "
        f"{summary['wall_s']:.0f} s"
    )
    return 0


def _cmd_eval(args: argparse.Namespace) -> int:
    from mp1bench.pretrained import evaluate_weights

    rec = evaluate_weights(
        args.weights, args.overrides, args.episodes, args.results, args.out, progress=True
    )
    success = rec["success"]
    print(
        f"run {rec['run_id']}: success {rec['success_rate']:.3f} over {len(success)} episodes "
        f"({sum(bool(s) for s in success)} succeeded), nfe {rec['nfe']}, "
        f"{rec['infer_ms_median']:.1f} ms per action chunk"
    )
    return 0


def add_eval(sub: Any) -> None:
    """Add the `eval` command to the sub-command parsers `sub`."""
    p = sub.add_parser(
        "eval",
        help="re-evaluate a finished run's weights on its task (no demos needed)",
        epilog="Example: mp1bench eval 1acd3e15461b --episodes 20 nfe=2",
    )
    p.add_argument("weights", help="a run id, a run's weights folder, or its final.pt")
    p.add_argument("--episodes", type=int, default=None, help="episodes (default: the run's)")
    p.add_argument("--out", default=None, help="where videos go (default: the run's records)")
    add_roots(p, data=False)
    p.add_argument(
        "overrides", nargs="*", metavar="key=value", help="inference-only settings (nfe, ...)"
    )
    p.set_defaults(func=_cmd_eval)


def add_demos(sub: Any) -> None:
    """Add the `demos` command to the sub-command parsers `sub`."""
    p = sub.add_parser(
        "demos",
        help="generate expert demonstrations for a task",
        epilog="Example: mp1bench demos push --n 10 --points 512",
    )
    p.add_argument("task", help="a task of an installed suite")
    p.add_argument("--n", type=int, default=10, help="episodes to keep")
    add_store_options(p, "demo base seed (default 0)")
    p.set_defaults(func=_cmd_demos)


def add_import_minari(sub: Any) -> None:
    """Add the `import-minari` command to the sub-command parsers `sub`."""
    p = sub.add_parser(
        "import-minari",
        help="import a local Minari (D4RL) Adroit dataset as demos",
        epilog="Example: mp1bench import-minari door ~/datasets/door-expert-v2",
    )
    p.add_argument("task", help="an Adroit task (door, hammer, pen)")
    p.add_argument("dataset_dir", help="the dataset folder (holding data/main_data.hdf5)")
    p.add_argument("--n", type=int, default=None, help="episodes to import (default all)")
    add_store_options(p, "demo seed the store is filed under")
    p.set_defaults(func=_cmd_import_minari)


def add_train(sub: Any) -> None:
    """Add the `train` command to the sub-command parsers `sub`."""
    p = sub.add_parser(
        "train",
        help="train and evaluate one method on one task",
        epilog="Example: mp1bench train mp1 push --profile cpu --seed 1 lr=3e-4",
    )
    p.add_argument("method", help="a registered policy (mp1bench list policies)")
    p.add_argument("task", help="a task of an installed suite (mp1bench list tasks)")
    p.add_argument("--seed", type=int, default=0, help="training and evaluation seed (default 0)")
    p.add_argument(
        "--profile", default="cpu", help=f"{profile_names()} or a TOML path (default cpu)"
    )
    add_roots(p)
    p.add_argument(
        "--runtime",
        action="append",
        default=[],
        metavar="key=value",
        help="inference-only setting (device, inference_path, nfe, ddim_steps), not part of the"
        " run id (a bare key=value of one of these is moved here)",
    )
    p.add_argument(
        "overrides", nargs="*", metavar="key=value", help="train or policy settings to change"
    )
    p.set_defaults(func=_cmd_train)
