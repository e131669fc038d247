"""The commands of an experiment's grid: `sweep` (local, Slurm) and `status`."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from mp1bench.cli.common import add_roots, at_least_one, seed, split
from mp1bench.errors import UserError

# Imports of the harness sit inside the commands: `mp1bench --help` and a mistyped command
# answer without importing torch, MuJoCo or the suites (seconds on a laptop).


def _expansion(args: argparse.Namespace):
    from mp1bench import registry
    from mp1bench.runner import expand

    seeds = [seed(x) for x in split(args.seeds)] or None
    methods = split(args.methods) or None
    for method in methods or []:
        registry.get_policy_class(method)  # an unknown name fails here, with the closest one
    from mp1bench.grid import task_list

    wanted = [t for t in task_list(split(args.tasks)) if not t.startswith("!")]  # @suite macros
    tasks = [registry.find_task(t)[1].name for t in wanted] or None
    groups = split(args.groups) or None
    exp = expand(args.experiment, tasks, methods, seeds, args.profile, groups)
    if not exp.jobs and (tasks or methods or seeds or groups):
        given = {"groups": groups, "tasks": tasks, "methods": methods, "seeds": seeds}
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
    from mp1bench.devices import training_device
    from mp1bench.runner import experiment_names
    from mp1bench.runner.status import pending, split_in_run

    _check_gpus(args)
    exp = _expansion(args)
    built_in = exp.jobs if args.experiment in experiment_names() else None
    todo, in_run = split_in_run(pending(exp.jobs, args.results), args.results, built_in)
    _say_plan(exp, todo, in_run, args.executor)
    opts = _slurm_options(args, todo) if args.executor in ("slurm", "submitit-local") else None
    if args.dry_run:
        from mp1bench.runner.cost import describe

        print(describe(exp.profile, todo, args.results))
        if line := _running_line(exp.jobs, args.results):
            print(line)
        return 0
    if not todo:
        return 0
    if args.executor in ("local", "debug"):  # refused before any run starts
        for job in {(j.spec.profile, j.spec.train.get("precision")): j for j in todo}.values():
            training_device(job.spec, args.device)
    if opts is not None:
        return _submit(exp, todo, opts, args)
    return _run_here(exp, todo, args)


def _say_plan(exp: Any, todo: list[Any], in_run: list[Any], executor: str) -> None:
    """Print what the sweep holds, what is done or running and what is left to run."""
    n_var = sum(bool(j.runtime) for j in exp.jobs)
    n_todo_var = sum(bool(j.runtime) for j in todo)
    what = f"{len(exp.jobs) - n_var} runs" + (
        f" and {n_var} inference-only variants" if n_var else ""
    )
    left = f"{len(todo) - n_todo_var} runs and {n_todo_var} variants" if n_var else f"{len(todo)}"
    done = len(exp.jobs) - len(todo) - len(in_run)
    print(
        f"{exp.name} [{exp.profile} profile]: {what}, {done} "
        f"done or running, {left} to run with the {executor} executor"
    )
    if in_run:
        print(
            f"{len(in_run)} variants are evaluated by their runs right after training: "
            "not submitted as jobs of their own"
        )


def _submit(exp: Any, todo: list[Any], opts: Any, args: argparse.Namespace) -> int:
    """Submit `todo` through submitit (Slurm, or its local cluster); wait when asked."""
    from mp1bench.records.layout import results_root
    from mp1bench.runner import slurm

    folder = results_root(args.results) / "slurm" / exp.name
    cluster = "slurm" if args.executor == "slurm" else "local"
    handles = slurm.submit_slurm(todo, args.results, args.data, folder, opts, cluster, args.device)
    ids = sorted({str(h.job_id).split("_")[0] for h in handles})
    print(f"submitted {len(handles)} jobs ({cluster}: {', '.join(ids)}); logs in {folder}")
    if args.wait or cluster == "local":
        outcomes = [_result(h) for h in handles]
        _print_status(exp, args.results)
        return 1 if any(o["status"] == "failed" for o in outcomes) else 0
    return 0


def _run_here(exp: Any, todo: list[Any], args: argparse.Namespace) -> int:
    """Run `todo` on this machine (debug: in this process, raising the first error)."""
    from mp1bench.runner import executors

    if args.executor == "debug":
        outcomes = executors.run_debug(todo, args.results, args.data, args.device)
    else:
        try:
            outcomes = executors.run_local(
                todo, args.results, args.data, args.jobs, device=args.device
            )
        except executors.SweepStopped as exc:
            print(f"mp1bench: sweep stopped by {exc}", file=sys.stderr)
            return 3
    failed = [o for o in outcomes if o["status"] == "failed"]
    for o in failed:
        print(f"failed {o['run_id']}: {o['error']}", file=sys.stderr)
    _print_status(exp, args.results)
    return 1 if failed else 0


def _check_gpus(args: argparse.Namespace) -> None:
    """Raise UserError for --gpus below 0, or given to a sweep that does not go to Slurm (a
    local sweep trains on the GPUs it sees and would ignore it)."""
    if args.gpus is None:
        return
    if args.gpus < 0:
        raise UserError(f"--gpus {args.gpus} must be at least 0")
    if args.executor not in ("slurm", "submitit-local"):
        raise UserError(
            f"--gpus {args.gpus} is for Slurm jobs (--executor slurm or submitit-local); a "
            f"{args.executor} sweep trains on the GPUs it sees (CUDA_VISIBLE_DEVICES, --device)"
        )


def _slurm_options(args: argparse.Namespace, todo: list) -> Any:
    """Return the SlurmOptions of `todo`'s array tasks (the profile's GPUs, CPUs and memory,
    the cost model's time limit unless given) and print them in one line."""
    from mp1bench.runner import slurm
    from mp1bench.runner.cost import time_limit

    cpus, mem_gb, gpus = slurm.default_resources(todo)
    minutes, basis = (args.time, "--time") if args.time else time_limit(todo, args.results)
    if minutes is None:
        minutes, basis = DEFAULT_TIME_MIN, f"the default: {basis}; a longer run requeues"
    opts = slurm.SlurmOptions(
        partition=args.partition,
        time_min=minutes,
        gpus=gpus if args.gpus is None else args.gpus,
        cpus=args.cpus or cpus,
        mem_gb=args.mem_gb or (mem_gb if args.cpus is None else 4.0 * args.cpus),
        array_parallelism=args.array_parallelism,
        signal_delay_s=args.signal_delay,
        extra=dict(kv.split("=", 1) for kv in args.slurm_extra),
        fit_time=not args.time,
    )
    print(
        f"slurm: one array task per run: {opts.gpus} GPU, {opts.cpus} CPUs, {opts.mem_gb:g} GB, "
        f"time limit {opts.time_min} min ({basis})"
    )
    return opts


DEFAULT_TIME_MIN = 600  # a Slurm job's minutes when nothing has been measured


def _result(handle) -> dict:
    """Return a submitit job's outcome; a job that ended without one counts as failed."""
    try:
        return handle.result()
    except Exception as exc:  # UncompletedJobError for a cancelled or killed task
        return {"run_id": str(handle.job_id), "status": "failed", "error": str(exc).splitlines()[0]}


def _running_line(jobs: list, results) -> str:
    """Return the dry run's line on the runs training now (not in its estimate): how many
    and about how long they have left; "" when none is."""
    from mp1bench.runner.status import job_state, with_time_left

    train = list({j.spec.run_id: j for j in jobs if not j.runtime}.values())
    rows = [job_state(j, results) for j in train]
    running = [(j, r) for j, r in zip(train, rows) if r["state"] == "running"]
    if not running:
        return ""
    with_time_left([j for j, _ in running], [r for _, r in running], results)
    left = [r["left_h"] for _, r in running if r.get("left_h") is not None]
    hours = f": about {sum(left):.1f} single-thread hours left" if left else ""
    return f"{len(running)} runs training now (not in the estimate){hours}"


def _print_status(exp, results) -> int:
    from mp1bench.records.layout import no_records_note, results_root
    from mp1bench.runner.status import describe, job_state, with_time_left

    if note := no_records_note(results):
        print(f"note: {note}", file=sys.stderr)
    rows = [job_state(j, results) for j in exp.jobs]
    with_time_left(exp.jobs, rows, results)
    print(f"{'group':12s} {'variant':18s} {'method':11s} {'task':22s} seed {'run_id':12s} state")
    for r in rows:
        extra = describe(r)
        extra = f" {extra}" if extra else ""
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
    print(f"records read from {results_root(results).resolve()}")
    return 0


def _cmd_status(args: argparse.Namespace) -> int:
    return _print_status(_expansion(args), args.results)


def add_sweep_and_status(sub: Any) -> None:
    """Add the `sweep` command to the sub-command parsers `sub`."""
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
        p.add_argument(
            "--tasks", nargs="+", help="only these tasks (a b or a,b; @metaworld: a suite's)"
        )
        p.add_argument("--methods", nargs="+", help="only these methods (a b or a,b)")
        p.add_argument("--seeds", nargs="+", help="only these seeds (0 1 or 0,1)")
        p.add_argument("--groups", nargs="+", help="only these grid groups (a b or a,b)")
        p.add_argument("--profile", help="override the experiment's profile")
        add_roots(p)
        p.set_defaults(func=func)
        if name == "sweep":
            _add_sweep_options(p)


def _add_sweep_options(p: Any) -> None:
    """Add the options of `sweep` alone: the executor, a dry run, and the Slurm requests."""
    p.add_argument(
        "--executor",
        choices=["local", "debug", "slurm", "submitit-local"],
        default="local",
        help="where runs go: this machine (local), in-process raising errors (debug), "
        "Slurm job arrays, or submitit's local executor",
    )
    p.add_argument("--jobs", type=at_least_one, default=1, help="local: parallel processes (>= 1)")
    p.add_argument("--dry-run", action="store_true", help="print what would run")
    p.add_argument("--wait", action="store_true", help="slurm: wait for the jobs")
    p.add_argument("--partition", help="slurm: partition (default: the cluster's)")
    p.add_argument(
        "--time",
        type=int,
        default=None,
        help="slurm: minutes per job (default: the cost model's, with margin; else 600)",
    )
    p.add_argument(
        "--gpus",
        type=int,
        default=None,
        help="slurm: GPUs per run (default: 1 at a full-scale profile, paper or released)",
    )
    p.add_argument(
        "--device",
        choices=["auto", "cpu", "cuda"],
        default="auto",
        help="train.device of every run (cpu lets a full-scale profile train on CPUs)",
    )
    p.add_argument(
        "--cpus", type=int, default=None, help="slurm: CPUs per run (default: the profile's)"
    )
    p.add_argument(
        "--mem-gb", type=float, default=None, help="slurm: memory per run (default 4 per CPU)"
    )
    p.add_argument("--array-parallelism", type=int, default=64, help="slurm: array tasks at once")
    p.add_argument("--signal-delay", type=int, default=90, help="slurm: seconds of warning")
    p.add_argument(
        "--slurm-extra",
        action="append",
        default=[],
        metavar="key=value",
        help="slurm: any other sbatch option (repeatable)",
    )
