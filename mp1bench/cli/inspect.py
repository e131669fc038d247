"""The commands that look without training: `list`, `config`, `tasks check`, `show`."""

from __future__ import annotations

import argparse
import json
from typing import Any

from mp1bench.cli.common import Parser, profile_names, split
from mp1bench.errors import UserError

# Imports of the harness sit inside the commands: `mp1bench --help` and a mistyped command
# answer without importing torch, MuJoCo or the suites (seconds on a laptop).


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

    task, chosen = args.task, ""
    if task is None:  # any task: the settings shown differ only by suite section
        from mp1bench.registry import all_suites

        suite = next(iter(all_suites().values()))
        task = suite.task_names()[0]
        chosen = (
            f" (no --task: the first task of the {suite.name} suite; the settings differ "
            "between tasks only by their suite's profile section and task settings)"
        )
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
    print(f"# {args.method} on {spec.task}{chosen}, profile {prof.name}: {prof.description}")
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
    from mp1bench.files import write_atomic, write_json

    tasks = split(args.tasks) or [t for s in registry.all_suites().values() for t in s.task_names()]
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
    from mp1bench.records.layout import results_root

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
        default = results_root(args.results) / "reports" / "show" / f"{name}.png"
        out = figure_task(name, args.points, Path(args.out or default), args.seed)
    print(f"wrote {out}")
    return 0


def add_list(sub: Any) -> None:
    """Add the `list` command to the sub-command parsers `sub`."""
    p = sub.add_parser(
        "list",
        help="list installed policies or tasks",
        epilog="Example: mp1bench list tasks --table1",
    )
    p.add_argument("what", choices=["policies", "tasks"], help="policies or tasks")
    p.add_argument("--table1", action="store_true", help="only the paper's Table 1 tasks")
    p.set_defaults(func=_cmd_list)


def add_config(sub: Any) -> None:
    """Add the `config` command to the sub-command parsers `sub`."""
    p = sub.add_parser(
        "config",
        help="print the train and policy settings a run would use",
        description="Print the resolved train and policy settings, versions and task settings "
        "of METHOD on TASK under PROFILE, after key=value overrides.",
        epilog="Example: mp1bench config mp1 --profile released --task push",
    )
    p.add_argument("method", help="a registered policy (mp1bench list policies)")
    p.add_argument("overrides", nargs="*", metavar="key=value", help="settings to change")
    p.add_argument(
        "--profile", default="cpu", help=f"{profile_names()} or a TOML path (default cpu)"
    )
    p.add_argument("--task", help="task (its suite's profile section applies; default: the first)")
    p.add_argument("--json", action="store_true", help="print JSON instead of TOML-like lines")
    p.set_defaults(func=_cmd_config)


def add_tasks(sub: Any) -> None:
    """Add the `tasks` command to the sub-command parsers `sub`."""
    p = sub.add_parser(
        "tasks",
        help="check the installed tasks: expert success, demo cost, object visibility",
        description="Check tasks: run each task's expert on the demo seeds and count the "
        "points of the policy's cloud on the task's objects (segmentation rendering).",
        epilog="Example: mp1bench tasks check push reach --episodes 5",
    )
    tsub = p.add_subparsers(dest="tasks_command", required=True, parser_class=Parser)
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


def add_show(sub: Any) -> None:
    """Add the `show` command to the sub-command parsers `sub`."""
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
    p.add_argument(
        "--out",
        help="PNG to write (default <results>/reports/show/TASK.png; --table1: docs/tasks.png)",
    )
    p.add_argument(
        "--results",
        default=None,
        help="results root (default $MP1BENCH_RESULTS, else the project's results/)",
    )
    p.set_defaults(func=_cmd_show)
