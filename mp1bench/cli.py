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
    from mp1bench.config import to_dict
    from mp1bench.profiles import resolve

    task = args.task
    if task is None:  # any task: the settings shown differ only by suite section
        from mp1bench.registry import all_suites

        suite = next(iter(all_suites().values()))
        task = suite.task_names()[0]
    spec, pcfg, tcfg, prof = resolve(args.method, task, 0, args.profile, args.overrides)
    if args.json:
        out = {
            "profile": prof.name,
            "task": spec.task,
            "run_id_seed0": spec.run_id,
            "versions": dict(spec.versions),
            "train": to_dict(tcfg),
            "policy": to_dict(pcfg),
            "task_settings": dict(spec.task_settings),
        }
        print(json.dumps(out, indent=2))
        return 0
    print(f"# {args.method} on {spec.task}, profile {prof.name}: {prof.description}")
    for line in prof.deviations:
        print(f"#   differs from the paper's text: {line}")
    print(f"# run id at seed 0: {spec.run_id}")
    sections = {
        "versions": dict(spec.versions),
        "train": to_dict(tcfg),
        "policy": to_dict(pcfg),
        "task_settings": dict(spec.task_settings),
    }
    for section, values in sections.items():
        print(f"\n[{section}]")
        for key, value in values.items():
            print(f"{key} = {json.dumps(value)}")
    return 0


def _cmd_tasks_check(args: argparse.Namespace) -> int:
    from pathlib import Path

    from mp1bench import registry
    from mp1bench.envs.check import check_tasks, format_checks, to_json
    from mp1bench.store import write_atomic, write_json

    tasks = _split(args.tasks) or [
        t for s in registry.all_suites().values() for t in s.task_names()
    ]
    tasks = [registry.find_task(t)[1].name for t in tasks]  # unknown names fail here, at once
    reference = registry.find_task(args.reference)[1].name if args.reference else tasks[0]
    checks, ref_s = check_tasks(tasks, args.episodes, args.vis_episodes, True, reference)
    table = format_checks(checks, ref_s, reference)
    print(table, end="")
    if args.out:
        out = Path(args.out)
        write_atomic(out.with_suffix(".md"), table.encode())
        write_json(out.with_suffix(".json"), to_json(checks, ref_s, args.episodes, reference))
        print(f"wrote {out.with_suffix('.md')} and {out.with_suffix('.json')}")
    return 0


def _cmd_show(args: argparse.Namespace) -> int:
    from pathlib import Path

    from mp1bench import registry
    from mp1bench.envs.show import figure_task, figure_tasks

    if args.table1:
        names = [
            t
            for s in registry.all_suites().values()
            for t in s.task_names()
            if s.task_info(t).in_table1
        ]
        out = figure_tasks(names, args.points, Path(args.out or "docs/tasks.png"))
    else:
        if not args.task:
            raise UserError("show: name a TASK, or give --table1 for every Table-1 task")
        name = registry.find_task(args.task)[1].name
        out = figure_task(name, args.points, Path(args.out or f"{name}.png"), args.seed)
    print(f"wrote {out}")
    return 0


def _split(items: Sequence[str] | str | None) -> list[str]:
    """Return list arguments given as `a b`, `a,b` or both, flattened."""
    if isinstance(items, str):
        items = [items]
    return [x.strip() for item in items or [] for x in item.split(",") if x.strip()]


def _seed(text: str | int) -> int:
    """Return a seed argument as an int >= 0 (raises UserError otherwise)."""
    try:
        seed = int(text)
    except ValueError:
        raise UserError(f"seed {text!r} is not an integer") from None
    if seed < 0:
        raise UserError(f"seed {seed} must be >= 0")
    return seed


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
    from mp1bench.profiles import resolve, split_inference_only
    from mp1bench.registry import get_policy_class
    from mp1bench.runner.lock import RunBusy, run_lock
    from mp1bench.store import RunDir
    from mp1bench.train import NonFiniteLoss, Preempted, configs_of, train

    overrides, runtime = split_inference_only(args.overrides, get_policy_class(args.method))
    runtime = [*runtime, *args.runtime]
    spec, _, _, prof = resolve(args.method, args.task, _seed(args.seed), args.profile, overrides)
    configs_of(spec, runtime)  # runtime values are checked before anything is written
    run = RunDir.of(spec.run_id, args.results)
    print(f"run {spec.run_id}: {run.path}", flush=True)
    if runtime:
        print(f"runtime settings (not part of the run id): {' '.join(runtime)}", flush=True)
    try:
        with run_lock(run.weights):  # the lock a sweep takes: one writer per run folder
            summary = train(spec, results=args.results, data=args.data, runtime=runtime)
    except RunBusy as exc:
        raise UserError(f"run {spec.run_id} is being trained by another process ({exc})") from exc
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
        f"{', reduced: not comparable to the paper' if prof.reduced else ''}]: "
        f"top-5 success {summary['top5_mean']:.3f}, final {summary['final']:.3f}; "
        f"per-epoch success {rates}; {summary['infer_ms_median']:.1f} ms per action chunk; "
        f"{summary['wall_s']:.0f} s"
    )
    return 0


def _expansion(args: argparse.Namespace):
    from mp1bench import registry
    from mp1bench.runner import expand

    seeds = [_seed(x) for x in _split(args.seeds)] or None
    methods = _split(args.methods) or None
    for method in methods or []:
        registry.get_policy_class(method)  # an unknown name fails here, with the closest one
    tasks = [registry.find_task(t)[1].name for t in _split(args.tasks)] or None
    exp = expand(args.experiment, tasks, methods, seeds, args.profile)
    if not exp.jobs and (tasks or methods or seeds):
        given = {"tasks": tasks, "methods": methods, "seeds": seeds}
        shown = "; ".join(f"--{k} {' '.join(map(str, v))}" for k, v in given.items() if v)
        raise UserError(f"no run of experiment {exp.name} matches {shown}")
    if exp.missing_tasks:
        print(
            f"note: {len(exp.missing_tasks)} tasks have no installed suite and are not run: "
            f"{', '.join(exp.missing_tasks)}",
            file=sys.stderr,
        )
    return exp


def _cmd_sweep(args: argparse.Namespace) -> int:
    from mp1bench.runner import executors
    from mp1bench.runner.status import pending
    from mp1bench.store import results_root

    exp = _expansion(args)
    todo = pending(exp.jobs, args.results)
    n_var = sum(bool(j.runtime) for j in exp.jobs)
    n_todo_var = sum(bool(j.runtime) for j in todo)
    what = f"{len(exp.jobs) - n_var} runs" + (
        f" and {n_var} inference-only variants" if n_var else ""
    )
    left = f"{len(todo) - n_todo_var} runs and {n_todo_var} variants" if n_var else f"{len(todo)}"
    print(
        f"{exp.name} [{exp.profile} profile]: {what}, {len(exp.jobs) - len(todo)} "
        f"done or running, {left} to run with the {args.executor} executor"
    )
    if args.dry_run:
        _print_cost(exp, todo, args.results)
        return 0
    if not todo:
        return 0
    if args.executor in ("slurm", "submitit-local"):
        cpus, mem_gb = executors.default_resources(todo)
        opts = executors.SlurmOptions(
            partition=args.partition,
            time_min=args.time,
            gpus=args.gpus,
            cpus=args.cpus or cpus,
            mem_gb=args.mem_gb or (mem_gb if args.cpus is None else 4.0 * args.cpus),
            array_parallelism=args.array_parallelism,
            signal_delay_s=args.signal_delay,
            extra=dict(kv.split("=", 1) for kv in args.slurm_extra),
        )
        folder = results_root(args.results) / "slurm" / exp.name
        cluster = "slurm" if args.executor == "slurm" else "local"
        handles = executors.submit_slurm(todo, args.results, args.data, folder, opts, cluster)
        ids = sorted({str(h.job_id).split("_")[0] for h in handles})
        print(f"submitted {len(handles)} jobs ({cluster}: {', '.join(ids)}); logs in {folder}")
        if args.wait or cluster == "local":
            outcomes = [_result(h) for h in handles]
            _print_status(exp, args.results)
            return 1 if any(o["status"] == "failed" for o in outcomes) else 0
        return 0
    if args.executor == "debug":
        outcomes = executors.run_debug(todo, args.results, args.data)
    else:
        try:
            outcomes = executors.run_local(todo, args.results, args.data, args.jobs)
        except executors.SweepStopped as exc:
            print(f"mp1bench: sweep stopped by {exc}", file=sys.stderr)
            return 3
    failed = [o for o in outcomes if o["status"] == "failed"]
    for o in failed:
        print(f"failed {o['run_id']}: {o['error']}", file=sys.stderr)
    _print_status(exp, args.results)
    return 1 if failed else 0


def _result(handle) -> dict:
    """Return a submitit job's outcome; a job that ended without one counts as failed."""
    try:
        return handle.result()
    except Exception as exc:  # UncompletedJobError for a cancelled or killed task
        return {"run_id": str(handle.job_id), "status": "failed", "error": str(exc).splitlines()[0]}


def _print_status(exp, results) -> int:
    from mp1bench.runner.status import job_state

    rows = [job_state(j, results) for j in exp.jobs]
    print(f"{'group':12s} {'variant':18s} {'method':11s} {'task':22s} seed {'run_id':12s} state")
    for r in rows:
        extra = f" {r['success']:.2f}" if "success" in r else ""
        extra += f" {r['error']}" if "error" in r else ""
        print(
            f"{r['group']:12s} {r['variant']:18s} {r['method']:11s} {r['task']:22s} "
            f"{r['seed']:4d} {r['run_id']:12s} {r['state']}{extra}"
        )
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["state"]] = counts.get(r["state"], 0) + 1
    print(
        f"{exp.name} [{exp.profile}]: " + ", ".join(f"{v} {k}" for k, v in sorted(counts.items()))
    )
    return 0


def _cmd_status(args: argparse.Namespace) -> int:
    return _print_status(_expansion(args), args.results)


def _cmd_report(args: argparse.Namespace) -> int:
    from mp1bench.report import build_report

    seeds = [_seed(s) for s in _split(args.seeds)] or None
    print(build_report(args.experiment, args.results, args.out, args.profile, seeds))
    return 0


ENV_STEP_MS = 7.0  # Meta-World step + 512-point observation on 2 CPU cores (obs_pipeline.py)


def _cmd_latency(args: argparse.Namespace) -> int:
    from mp1bench import registry
    from mp1bench.latency import markdown_table, measure_latency
    from mp1bench.store import results_root, write_json

    reps = args.reps or (20 if args.size == "paper" else 50)
    methods = _split(args.methods) or registry.POLICIES.names()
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
    print(markdown_table(rows))
    path = results_root(args.results) / "latency" / f"{args.device}_{args.size}.json"
    write_json(path, rows)
    print(f"written to {path}")
    return 0


def _print_cost(exp, jobs, results) -> None:
    """Print the compute estimate of `jobs`: calibrated on this machine's finished runs of the
    same methods and profile when there are any, else from a `latency --train` measurement."""
    import math

    from mp1bench.latency import episode_seconds, estimate_sweep_cost, format_sweep_cost
    from mp1bench.runner.cost import calibrate, estimate, format_estimate
    from mp1bench.store import read_json, results_root

    cal = calibrate(results)
    if any(p == exp.profile for _m, p in cal.step_s):
        print(format_estimate(estimate(jobs, cal), cal))
        return

    size = "paper" if exp.profile == "paper" else "cpu"
    found = sorted((results_root(results) / "latency").glob(f"*_{size}.json"))
    rows = [r for r in (read_json(found[-1]) if found else []) if r.get("train_step_ms")]
    if not rows:
        print(f"cost: run `mp1bench latency --size {size} --train` first to estimate compute")
        return
    cost = estimate_sweep_cost(
        jobs,
        {r["method"]: r["train_step_ms"] for r in rows},
        {r["method"]: episode_seconds(r["median_ms"], 3, ENV_STEP_MS) for r in rows},
        lambda j: math.ceil(j.spec.train["n_demos"] * 200 / j.spec.train["batch_size"]),
        device=rows[0].get("device_name", ""),
    )
    print(format_sweep_cost(cost))


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of every sub-command."""
    parser = _Parser(
        prog="mp1bench",
        description="Train and compare point-cloud manipulation policies (MP1, DP3, Simple DP3, "
        "FlowPolicy) on Meta-World and Adroit, and turn the runs into the paper's tables.",
        epilog="Example: mp1bench train mp1 push --profile cpu; mp1bench COMMAND --help",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser(
        "list",
        help="list installed policies or tasks",
        epilog="Example: mp1bench list tasks --table1",
    )
    p.add_argument("what", choices=["policies", "tasks"], help="policies or tasks")
    p.add_argument("--table1", action="store_true", help="only the paper's Table 1 tasks")
    p.set_defaults(func=_cmd_list)

    p = sub.add_parser(
        "config",
        help="print the train and policy settings a run would use",
        description="Print the resolved train and policy settings, versions and task settings "
        "of METHOD on TASK under PROFILE, after key=value overrides.",
        epilog="Example: mp1bench config mp1 --profile released --task push",
    )
    p.add_argument("method", help="a registered policy (mp1bench list policies)")
    p.add_argument("overrides", nargs="*", metavar="key=value", help="settings to change")
    p.add_argument("--profile", default="cpu", help="profile name or TOML path (default: cpu)")
    p.add_argument("--task", help="task (its suite's profile section applies; default: the first)")
    p.add_argument("--json", action="store_true", help="print JSON instead of TOML-like lines")
    p.set_defaults(func=_cmd_config)

    p = sub.add_parser(
        "train",
        help="train and evaluate one method on one task",
        epilog="Example: mp1bench train mp1 push --profile cpu --seed 1 lr=3e-4",
    )
    p.add_argument("method", help="a registered policy (mp1bench list policies)")
    p.add_argument("task", help="a task of an installed suite (mp1bench list tasks)")
    p.add_argument("--seed", type=int, default=0, help="training and evaluation seed (default 0)")
    p.add_argument("--profile", default="smoke", help="smoke | cpu | paper | path/to/profile.toml")
    p.add_argument("--results", default=None, help="results root (default $MP1BENCH_RESULTS)")
    p.add_argument("--data", default=None, help="demo root (default $MP1BENCH_DATA or ./data)")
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

    for name, func, text in (
        ("sweep", _cmd_sweep, "run every pending run of an experiment"),
        ("status", _cmd_status, "show the state of every run of an experiment"),
    ):
        p = sub.add_parser(
            name,
            help=text,
            epilog=f"Example: mp1bench {name} table1 --profile cpu --seeds 0 --tasks push reach",
        )
        p.add_argument("experiment", help="smoke | mini | table1 | ablations | curves | path.toml")
        p.add_argument("--tasks", nargs="+", help="only these tasks (a b or a,b)")
        p.add_argument("--methods", nargs="+", help="only these methods (a b or a,b)")
        p.add_argument("--seeds", nargs="+", help="only these seeds (0 1 or 0,1)")
        p.add_argument("--profile", help="override the experiment's profile")
        p.add_argument("--results", default=None, help="results root (default ./results)")
        p.add_argument("--data", default=None, help="demo root (default ./data)")
        p.set_defaults(func=func)
        if name == "status":
            continue
        p.add_argument(
            "--executor",
            choices=["local", "debug", "slurm", "submitit-local"],
            default="local",
            help="where runs go: this machine (local), in-process raising errors (debug), "
            "Slurm job arrays, or submitit's local executor",
        )
        p.add_argument("--jobs", type=int, default=1, help="local: parallel processes")
        p.add_argument("--dry-run", action="store_true", help="print what would run")
        p.add_argument("--wait", action="store_true", help="slurm: wait for the jobs")
        p.add_argument("--partition", help="slurm: partition (default: the cluster's)")
        p.add_argument("--time", type=int, default=600, help="slurm: minutes per job")
        p.add_argument("--gpus", type=int, default=0, help="slurm: GPUs per run (default 0)")
        p.add_argument(
            "--cpus", type=int, default=None, help="slurm: CPUs per run (default: the profile's)"
        )
        p.add_argument(
            "--mem-gb", type=float, default=None, help="slurm: memory per run (default 4 per CPU)"
        )
        p.add_argument(
            "--array-parallelism", type=int, default=64, help="slurm: array tasks at once"
        )
        p.add_argument("--signal-delay", type=int, default=90, help="slurm: seconds of warning")
        p.add_argument(
            "--slurm-extra",
            action="append",
            default=[],
            metavar="key=value",
            help="slurm: any other sbatch option (repeatable)",
        )

    p = sub.add_parser(
        "report",
        help="tables and figures of an experiment from stored runs",
        epilog="Example: mp1bench report table1 --profile cpu --seeds 0 --out results/table1_cpu",
    )
    p.add_argument("experiment", help="smoke | mini | table1 | ablations | curves | path.toml")
    p.add_argument("--results", default=None, help="results root (default ./results)")
    p.add_argument("--out", default=None, help="output folder (default <results>/reports/<exp>)")
    p.add_argument("--profile", help="the profile whose runs to report (default: the experiment's)")
    p.add_argument("--seeds", nargs="+", help="only these seeds (e.g. 0 for a first tier)")
    p.set_defaults(func=_cmd_report)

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

    p = sub.add_parser(
        "tasks",
        help="check the installed tasks: expert success, demo cost, object visibility",
        description="Check tasks: run each task's expert on the demo seeds and count the "
        "points of the policy's cloud on the task's objects (segmentation rendering).",
        epilog="Example: mp1bench tasks check push reach --episodes 5",
    )
    tsub = p.add_subparsers(dest="tasks_command", required=True, parser_class=_Parser)
    q = tsub.add_parser(
        "check",
        help="expert success, demo seconds and object visibility",
        epilog="Example: mp1bench tasks check push reach --episodes 5 --out results/check",
    )
    q.add_argument("tasks", nargs="*", help="tasks (default: every task of every suite)")
    q.add_argument("--episodes", type=int, default=20, help="expert episodes per task")
    q.add_argument("--vis-episodes", type=int, default=3, help="episodes measured for visibility")
    q.add_argument("--out", help="write OUT.md and OUT.json (e.g. results/tasks_check)")
    q.add_argument(
        "--reference", help="demo cost is a ratio to this task's, same run (default: the first)"
    )
    q.set_defaults(func=_cmd_tasks_check)

    p = sub.add_parser(
        "show",
        help="draw a task's point cloud (three views; robot, objects, rest in colour)",
        description="Draw the point cloud a policy sees at reset, coloured by robot, the "
        "task's objects and the rest.",
        epilog="Example: mp1bench show push --points 512",
    )
    p.add_argument("task", nargs="?", help="the task to draw")
    p.add_argument("--points", type=int, default=512, help="cloud size (default 512)")
    p.add_argument("--seed", type=int, default=0, help="reset seed (default 0)")
    p.add_argument("--table1", action="store_true", help="every Table-1 task in one grid")
    p.add_argument("--out", help="PNG to write (default TASK.png, or docs/tasks.png)")
    p.set_defaults(func=_cmd_show)

    p = sub.add_parser(
        "demos",
        help="generate expert demonstrations for a task",
        epilog="Example: mp1bench demos push --n 10 --points 512",
    )
    p.add_argument("task", help="a task of an installed suite")
    p.add_argument("--n", type=int, default=10, help="episodes to keep")
    p.add_argument("--points", type=int, default=512, help="points per cloud (default 512)")
    p.add_argument("--seed", type=int, default=0, help="demo base seed (default 0)")
    p.add_argument("--data", default=None, help="data root (default $MP1BENCH_DATA or ./data)")
    p.set_defaults(func=_cmd_demos)

    p = sub.add_parser(
        "import-minari",
        help="import a local Minari (D4RL) Adroit dataset as demos",
        epilog="Example: mp1bench import-minari door ~/datasets/door-expert-v2",
    )
    p.add_argument("task", help="an Adroit task (door, hammer, pen)")
    p.add_argument("dataset_dir", help="the dataset folder (holding data/main_data.hdf5)")
    p.add_argument("--n", type=int, default=None, help="episodes to import (default all)")
    p.add_argument("--points", type=int, default=512, help="points per cloud (default 512)")
    p.add_argument("--seed", type=int, default=0, help="demo seed the store is filed under")
    p.add_argument("--data", default=None, help="data root (default $MP1BENCH_DATA or ./data)")
    p.set_defaults(func=_cmd_import_minari)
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
