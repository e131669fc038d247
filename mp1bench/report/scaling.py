"""The scaling report: success against training steps and training seconds, per task and
method, from every evaluation a run has recorded so far (a run still training, or stopped, is
drawn as far as its evaluations go and marked part-way), with success at fixed step budgets and
the first evaluated step at which the reference method reaches each other method."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pandas as pd
import scipy.stats as sps

from mp1bench.config import TrainConfig, apply_overrides, eval_epochs
from mp1bench.errors import UserError
from mp1bench.grid import expand
from mp1bench.records import RunRecords
from mp1bench.report import plots
from mp1bench.report import tables as tb
from mp1bench.report.job import ReportJob
from mp1bench.report.stats import wilson_interval
from mp1bench.report.table_defs import label

BUDGETS = (1000, 2000, 4000, 8000, 15000)
"""Training steps the budget table reads (each at the nearest evaluated step)."""

EVAL_COLUMNS = [
    "group", "method", "task", "seed", "run_id", "profile", "epochs", "state", "expected",
    "evaluated",
    "epoch", "step", "train_s", "train_cpu_s", "success_rate", "k", "n",
]  # fmt: skip


def eval_points(
    experiment: str,
    results_root: str | Path | None = None,
    profile: str | None = None,
    seeds: list[int] | None = None,
) -> pd.DataFrame:
    """Return one row per recorded evaluation of each training run of `experiment` (columns
    EVAL_COLUMNS), whatever the run's state (done, running, partial); `train_s` is the run's
    wall time at that evaluation less its evaluations' time, `train_cpu_s` the CPU seconds its
    training epochs took (NaN where the record predates it), `expected` the evaluations its
    train config implies. A run with no evaluation yet has one row with step NaN, so that it
    is counted."""
    rows = []
    for job in expand(experiment, seeds=seeds, profile=profile).jobs:
        if job.runtime:
            continue
        spec = job.spec
        cfg = apply_overrides(TrainConfig(), dict(spec.train), what="train")
        records = RunRecords.of(spec.run_id, results_root)
        try:
            state, evals = records.state(spec)["state"], records.evaluations()
        except UserError:
            state, evals = "failed", []
        if state in ("running", "partial"):  # a report is of the records, not of who runs
            state = "part-way"
        base = {
            "group": job.group,
            "method": spec.method,
            "task": spec.task,
            "seed": spec.seed,
            "run_id": spec.run_id,
            "profile": spec.profile,
            "epochs": cfg.epochs,
            "state": state,
            "expected": len(eval_epochs(cfg)),
            "evaluated": len(evals),
        }
        eval_s = 0.0
        for ev in evals:
            eval_s += ev.eval_s
            wall = ev.wall_s if ev.wall_s is not None else math.nan
            rows.append(
                {
                    **base,
                    "epoch": ev.epoch,
                    "step": ev.step,
                    "train_s": wall - eval_s,
                    "train_cpu_s": math.nan if ev.train_cpu_s is None else ev.train_cpu_s,
                    "success_rate": ev.success_rate,
                    "k": ev.k,
                    "n": ev.n,
                }
            )
        if not evals:
            rows.append({**base, "epoch": math.nan, "step": math.nan})
    numeric = ["epoch", "step", "train_s", "train_cpu_s", "success_rate", "k", "n"]
    return pd.DataFrame(rows, columns=EVAL_COLUMNS).astype(dict.fromkeys(numeric, float))


def curves(points: pd.DataFrame, x: str = "step") -> pd.DataFrame:
    """Return per (group, method, task, x) the mean success (%) over the seeds evaluated there
    and its 95% band: Wilson's interval of the pooled episodes for one seed, the t interval
    over seeds for more; `partial` marks points where some seed's run is not finished. Groups,
    methods and tasks keep the order they first come in (the experiment file's), x ascends."""
    rows = []
    pts = points[points.step.notna()]
    keys = ["group", "method", "task"]
    first = {k: {v: i for i, v in enumerate(dict.fromkeys(points[k]))} for k in keys}
    pts = pts.sort_values(keys + [x], key=lambda c: c.map(first[c.name]) if c.name in first else c)
    for (group, method, task, xv), g in pts.groupby(keys + [x], sort=False):
        rates = 100.0 * g.success_rate.to_numpy()
        if len(g) == 1:
            lo, hi = wilson_interval(int(g.k.iloc[0]), int(g.n.iloc[0]))
            lo, hi = 100.0 * lo, 100.0 * hi
        else:
            half = sps.t.ppf(0.975, len(g) - 1) * rates.std(ddof=1) / math.sqrt(len(g))
            lo, hi = max(0.0, rates.mean() - half), min(100.0, rates.mean() + half)
        rows.append(
            {
                "group": group,
                "method": method,
                "task": task,
                x: xv,
                "mean": rates.mean(),
                "lo": lo,
                "hi": hi,
                "seeds": len(g),
                "partial": bool((g.state != "done").any()),
            }
        )
    cols = ["group", "method", "task", x, "mean", "lo", "hi", "seeds", "partial"]
    return pd.DataFrame(rows, columns=cols)


def training_clock(points: pd.DataFrame) -> tuple[str, str, str]:
    """Return the column the time figure draws, its axis label and the report's line on it:
    CPU seconds in training epochs when every evaluation has them (pauses and other
    processes' load leave them as they are), else wall time less evaluations."""
    pts = points[points.step.notna()]
    if len(pts) and pts.train_cpu_s.notna().all():
        return (
            "train_cpu_s",
            "training CPU time (hours, all the run's threads; log)",
            "training time is the CPU time of the runs' training epochs (evaluations, pauses "
            "and other processes' load left out)",
        )
    return (
        "train_s",
        "training time (wall hours less evaluations; log)",
        "training time is the runs' wall time less their evaluations: some records predate "
        "CPU-time accounting, so a pause or a loaded machine stretches their curves to the right",
    )


def _curve_by_seed_mean(points: pd.DataFrame, clock: str = "train_s") -> pd.DataFrame:
    """Return per (group, method, task, step) the mean success (%) over seeds, its seed count,
    the mean training seconds (column `clock`) and whether it is part-way."""
    keys = ["group", "method", "task", "step"]
    out = curves(points, "step")
    secs = points[points.step.notna()].groupby(keys)[clock].mean().rename("train_s")
    if out.empty:
        return out.assign(train_s=pd.Series(dtype=float))
    return out.merge(secs.reset_index(), on=keys, how="left")


def budget_table(points: pd.DataFrame, methods: list[str], budgets=BUDGETS) -> pd.DataFrame:
    """Return success (%) per task and method at each step budget: the evaluation whose step
    is nearest the budget (within 10%), "—" where no run has reached it yet; "*" marks a value
    from a run that is still part-way."""
    cur = curves(points, "step")
    rows = []
    for (group, task), g in cur.groupby(["group", "task"], sort=False):
        for method in methods:
            m = g[g.method == method]
            if m.empty:
                continue
            row: dict[str, Any] = {"group": group, "task": task, "method": label(method)}
            for b in budgets:
                near = m.iloc[(m.step - b).abs().argsort()[:1]]
                ok = len(near) and abs(float(near.step.iloc[0]) - b) <= 0.1 * b
                row[f"~{b // 1000}k steps"] = (
                    f"{near['mean'].iloc[0]:.0f}" + ("*" if near.partial.iloc[0] else "")
                    if ok
                    else "—"
                )
            rows.append(row)
    return pd.DataFrame(rows)


def _first_group(points: pd.DataFrame) -> str:
    return str(points.group.iloc[0]) if len(points) else "?"


def headline_table(points: pd.DataFrame, methods: list[str], budgets=BUDGETS) -> pd.DataFrame:
    """Return per method of the first group its mean success (%) at each step budget over the
    tasks every method has reached it on (a mean over other tasks would compare the tasks,
    not the methods): "(k of n tasks)" when that is not every task, "—" when no task is
    common yet; * if part-way."""
    first = points[points.group == _first_group(points)]
    cur = curves(first, "step")
    n_tasks = first.task.nunique()
    shown = [m for m in methods if (cur.method == m).any()]
    rows: list[dict[str, Any]] = [{"Method": label(m)} for m in shown]
    for b in budgets:
        near = cur[cur.method.isin(shown) & ((cur.step - b).abs() <= 0.1 * b)]
        common = set.intersection(*(set(near.task[near.method == m]) for m in shown))
        for row, method in zip(rows, shown):
            m = near[(near.method == method) & near.task.isin(common)]
            if not common:
                row[f"~{b // 1000}k steps"] = "—"
                continue
            text = f"{m['mean'].mean():.1f}" + ("*" if m.partial.any() else "")
            if len(common) < n_tasks:
                text += f" ({len(common)} of {n_tasks} tasks)"
            row[f"~{b // 1000}k steps"] = text
    return pd.DataFrame(rows)


def reach_table(points: pd.DataFrame, reference: str, others: list[str]) -> pd.DataFrame:
    """Return per task and other method: the first evaluated step at which the reference's
    mean success is at least the other's (both evaluated there, one of them above 0), the step
    from which it stays so at every later common step, and the last common step."""
    cur = curves(points, "step")
    rows = []
    for (group, task), g in cur.groupby(["group", "task"], sort=False):
        ref = g[g.method == reference].set_index("step")["mean"]
        for other in others:
            oth = g[g.method == other].set_index("step")["mean"]
            common = sorted(set(ref.index) & set(oth.index))
            if not common:
                continue
            ahead = [ref[s] >= oth[s] and max(ref[s], oth[s]) > 0 for s in common]
            first = next((int(s) for s, a in zip(common, ahead) if a), None)
            stays = None
            for i in range(len(common) - 1, -1, -1):
                if not ahead[i]:
                    break
                stays = int(common[i])
            last = int(common[-1])
            rows.append(
                {
                    "group": group,
                    "task": task,
                    "vs": label(other),
                    "first step reached": first if first is not None else f"not within {last:,}",
                    "ahead from step": stays if stays is not None else "—",
                    "last common step": last,
                    f"{label(reference)} there": f"{ref[last]:.0f}",
                    f"{label(other)} there": f"{oth[last]:.0f}",
                }
            )
    return pd.DataFrame(rows)


def progress_table(points: pd.DataFrame) -> pd.DataFrame:
    """Return per run: its state and evaluations recorded of those its config implies."""
    runs = points.drop_duplicates("run_id")
    last = points[points.step.notna()].groupby("run_id").step.max()
    return pd.DataFrame(
        {
            "group": runs.group,
            "method": runs.method.map(label),
            "task": runs.task,
            "seed": runs.seed,
            "run": runs.run_id,
            "state": runs.state,
            "evaluations": [f"{e}/{x}" for e, x in zip(runs.evaluated, runs.expected)],
            "last evaluated step": [
                f"{int(last[r]):,}" if r in last.index else "—" for r in runs.run_id
            ],
        }
    )


CPU_BUDGET = 1008
"""The cpu profile's training steps (its Table 1): the early point the summary reads."""


def summary_lines(points: pd.DataFrame, reference: str, other: str) -> list[str]:
    """Return the report's answer: one paragraph computed from the first group's curves (the
    reference against `other` at the cpu profile's budget and at the last step both have
    reached, on how many tasks it is ahead there, and what that says, with its caveats),
    then one line for each later group where both have evaluations (e.g. Adroit)."""
    groups = list(dict.fromkeys(points.group)) if len(points) else [None]
    r, o = label(reference), label(other)
    first = points[points.group == groups[0]]
    answer = _answer(first, reference, other)
    if answer is None:
        return [f"No task has evaluations of both {r} and {o} yet: nothing to answer from.", ""]
    found, verdict = answer
    # a run with evaluations that has not finished (a pending run has none, and says nothing)
    under_way = "Some of this is from runs still under way (dashed; * in the tables). "
    evaluated = points[points.step.notna()]
    caveats = (
        (under_way if _unfinished(first) else "")
        + f"Seeds {_join(evaluated.seed)}, {_join(evaluated.n)} episodes per evaluation. One "
        "evaluation of 20 episodes has a 95% interval about 40 points wide near 50%, so a "
        "one-seed gap under about 20 points on one task is not a finding; the mean over tasks "
        "is steadier."
    )
    lines = [
        f"**Does {r} overtake {o} with more training?** {found} {verdict} {caveats}",
        "",
    ]
    for group in groups[1:]:
        g = points[points.group == group]
        if (answer := _answer(g, reference, other)) is not None:
            both = _both_tasks(g, reference, other)
            seen = g[g.step.notna()]
            alone = [
                f"; {t}: {', '.join(map(label, dict.fromkeys(seen.method[seen.task == t])))} only"
                for t in dict.fromkeys(seen.task)
                if t not in both
            ]
            part = "".join(alone)
            part += "; runs still under way" if _unfinished(g) else ""
            lines += [
                f"**The {group} tasks** ({', '.join(both)}{part}): {answer[0]} {answer[1]}",
                "",
            ]
    return lines


def _both_tasks(points: pd.DataFrame, reference: str, other: str) -> list[str]:
    """Return the tasks (in order) on which both methods have evaluations."""
    seen = points[points.step.notna()]
    has = [set(seen.task[seen.method == m]) for m in (reference, other)]
    return [t for t in dict.fromkeys(seen.task) if t in has[0] & has[1]]


def _unfinished(points: pd.DataFrame) -> bool:
    """Return whether a run with evaluations has not finished (a pending run has none)."""
    return bool(((points.state != "done") & points.step.notna()).any())


def _answer(points: pd.DataFrame, reference: str, other: str) -> tuple[str, str] | None:
    """Return (what was measured, what it says) for one group's curves, each as whole
    sentences, or None when no task has evaluations of both methods."""
    cur = curves(points, "step")
    r, o = label(reference), label(other)
    both = cur[cur.method == reference].merge(
        cur[cur.method == other], on=["task", "step"], suffixes=("_r", "_o")
    )
    if both.empty:
        return None
    last = both.loc[both.groupby("task").step.idxmax()]
    early = both[both.step == CPU_BUDGET]
    gap_late = float((last.mean_r - last.mean_o).mean())
    parts = []
    if len(early):
        gap_early = float((early.mean_r - early.mean_o).mean())
        parts.append(
            f"At the cpu profile's {CPU_BUDGET:,} steps {r} averages {early.mean_r.mean():.1f}% "
            f"against {o}'s {early.mean_o.mean():.1f}% ({_tasks(len(early))})"
        )
    parts.append(
        f"At the last step both have reached on each task ({_steps(last.step)}), {r} averages "
        f"{last.mean_r.mean():.1f}% against {o}'s {last.mean_o.mean():.1f}% and is at or "
        f"above it on {int((last.mean_r >= last.mean_o).sum())} of {_tasks(len(last))}"
    )
    nil = last.task[(last.mean_r == 0) & (last.mean_o == 0)].tolist()
    if nil and len(nil) < len(last):  # a tie at 0% counts as "at or above" but says nothing
        parts[-1] += f" (both at 0% on {', '.join(nil)})"
    if last.step.max() < CPU_BUDGET:
        verdict = "Too early to tell: no run has passed the cpu profile's budget yet."
    elif max(last.mean_r.max(), last.mean_o.max()) == 0:
        verdict = "Neither has any success yet, so nothing is settled."
    elif gap_late >= 0:
        verdict = f"{r} has caught up with {o} on the mean by then."
        if len(early) and gap_early < 0:
            verdict += " " + _budget_meaning(points, reference, other)
    elif len(early) and gap_late > gap_early:
        verdict = (
            f"The gap narrows with training ({gap_early:+.1f} to {gap_late:+.1f} points), so "
            "the cpu Table 1's order is in part the short budget's, but "
            f"{r} has not overtaken {o} by then."
        )
    else:
        verdict = (
            f"The gap does not narrow ({gap_late:+.1f} points at the end), so the cpu Table 1's "
            "order is not only the short budget's."
        )
    if len(last) < 2:  # one task cannot speak for the suite
        verdict = f"On this one task so far: {verdict[0].lower()}{verdict[1:]}"
    return " ".join(p + "." for p in parts), verdict


def _budget_meaning(points: pd.DataFrame, reference: str, other: str) -> str:
    """Return what a catch-up after the cpu budget means for the cpu Table 1 and its budget,
    on the tasks measured: their gap at the cpu budget is one of budget, the step by which the
    reference had first reached the other on each of them, and the step from which it stays
    at or above it on each (a first reach can be one noisy evaluation)."""
    r, o = label(reference), label(other)
    table = reach_table(points, reference, [other])
    reached, stays = table["first step reached"], table["ahead from step"]
    where = "this task" if len(reached) == 1 else f"these {len(reached)} tasks"
    text = (
        f"On {where} the cpu Table 1's gap is one of budget: at {CPU_BUDGET:,} steps {r} "
        "is still learning."
    )
    steps = [int(v) for v in reached if not isinstance(v, str)]
    held = [int(v) for v in stays if not isinstance(v, str)]
    if steps and len(steps) == len(reached):
        most = max(steps)
        text += f" It first reached {o} by {most:,} steps ({_times(most)} the cpu budget)"
        if held and len(held) == len(stays):
            last = max(held)
            text += (
                f" and stays at or above it from {last:,} steps ({_times(last)}) "
                "on every task. A cpu profile meant to rank the two needs about that many steps."
            )
        else:
            text += f", but ends below {o} on some task."
    return text


def _times(steps: int) -> str:
    """Return `steps` as a multiple of the cpu profile's budget ("15x", "0.25x")."""
    x = steps / CPU_BUDGET
    return f"{x:.0f}x" if x >= 1 else f"{x:.2g}x"


def _tasks(n: int) -> str:
    return f"{n} task" + ("s" if n != 1 else "")


def _steps(steps: pd.Series) -> str:
    lo, hi = int(steps.min()), int(steps.max())
    return f"{lo:,} steps" if lo == hi else f"{lo:,} to {hi:,} steps"


def _join(values: pd.Series) -> str:
    vals = sorted({int(v) for v in values.dropna()})
    return ", ".join(map(str, vals)) or "none"


def build_scaling_report(job: ReportJob) -> Path:
    """Write the scaling report's tables, figures and REPORT.md into `job.out_dir` (built aside by
    the caller); return REPORT.md's path."""
    exp, experiment, root, out_dir = job.exp, job.experiment, job.root, job.out_dir
    points = eval_points(experiment, root, job.profile, job.seeds)
    methods = list(dict.fromkeys(points.method))
    reference = exp.get("reference") or methods[0]
    others = [m for m in methods if m != reference]
    baseline = exp.get("baseline") or (others[0] if others else reference)
    tdir, fdir = out_dir / "tables", out_dir / "figures"
    tdir.mkdir(parents=True, exist_ok=True)
    points.to_csv(tdir / "evaluations.csv", index=False)
    prov = _provenance(points)
    lines = [f"# Report: {exp['name']}", "", prov, ""]
    summary = summary_lines(points, reference, baseline)
    (tdir / "summary.md").write_text("\n".join(summary).strip() + "\n")  # what the README shows
    lines += summary
    lines += [f"- note: {n}" for n in exp.get("notes", [])]
    lines += [
        "- every evaluation a run has recorded is drawn, finished or not: a part-way run "
        "(still training, or stopped) is drawn dashed and its table values carry a *;",
        "- bands: 95% Wilson interval of the episodes for one seed, t interval over seeds for "
        "more.",
        f"- {training_clock(points)[2]}.",
        "",
    ]
    figures = []
    for group in dict.fromkeys(points.group):
        g = points[points.group == group]
        clock, clock_label, _ = training_clock(g)
        cur = _curve_by_seed_mean(g, clock)
        panels = list(dict.fromkeys(g.task))  # the experiment file's order (the paper's)
        if cur.empty:
            figures.append((group, None, None))
            continue
        steps = plots.scaling_curves(
            cur, "step", "training steps (log)", fdir / f"{group}_steps.png", prov, label,
            budget=CPU_BUDGET, order=methods, xlim=(50, 2e4), panels=panels,
        )  # fmt: skip
        secs = plots.scaling_curves(
            cur.dropna(subset=["train_s"]).assign(train_h=lambda d: d.train_s / 3600),
            "train_h",
            clock_label,
            fdir / f"{group}_time.png",
            prov,
            label,
            order=methods,
            panels=panels,
        )
        figures.append((group, steps, secs))
    lines += ["## Figures", ""]
    for group, steps, secs in figures:
        if steps is None:
            lines += [f"### {group}", "", "no evaluation recorded yet", ""]
            continue
        lines += [
            f"### {group}: success against training steps",
            "",
            f"![{group} steps](figures/{steps.name})",
            "",
            f"### {group}: success against training time",
            "",
            f"![{group} time](figures/{secs.name})",
            "",
        ]
    head = headline_table(points, [reference, *others])
    if len(head):  # what the README shows (scripts/readme_results.py)
        tb.write_table(
            head,
            "headline",
            f"Mean success over the {_first_group(points)} tasks that every method has reached "
            f"each budget on. {prov}",
            tdir,
        )
    tables = {
        "budgets": (
            budget_table(points, [reference, *others]),
            "Success (%) at about 1k, 2k, 4k, 8k and 15k training steps",
            "mean over seeds of the evaluation nearest each budget; * a part-way run; — not "
            "reached yet",
        ),
        "reach": (
            reach_table(points, reference, others),
            f"First evaluated step at which {label(reference)} reaches each method",
            f"{label(reference)}'s mean success at least the other's at the same step, one of "
            "them above 0",
        ),
        "progress": (
            progress_table(points),
            "Runs and how far each has got",
            "evaluations recorded of those the run's train config implies",
        ),
    }
    lines += ["## Tables", ""]
    for name, (table, title, extra) in tables.items():
        caption = f"{title}. {extra}; profile {_join_str(points.profile)}, a reduced scale"
        if table.empty:
            lines += [f"### {title}", "", "no data yet (no evaluation of both methods)", ""]
            continue
        tb.write_table(table, name, caption, tdir)
        if name == "progress":  # the started runs here, every run in its own file
            started = table[table.state != "pending"]
            lines += [f"### {title}", "", tb.to_markdown(started, caption + "; started runs")]
            lines += [f"All {len(table)} runs: `tables/progress.md`.", ""]
        else:
            lines += [f"### {title}", "", tb.to_markdown(table, caption), ""]
    lines += ["Every evaluation of every run: `tables/evaluations.csv`.", ""]
    report = out_dir / "REPORT.md"
    report.write_text("\n".join(lines))
    return report


def _provenance(points: pd.DataFrame) -> str:
    """Return the line that says how the numbers were obtained."""
    runs = points.drop_duplicates("run_id")
    done = int((runs.state == "done").sum())
    part = int(((runs.state != "done") & (runs.evaluated > 0)).sum())
    evaluated = points[points.step.notna()]
    return (
        f"Profile {_join_str(points.profile)} (a reduced scale: not comparable to the paper's "
        f"numbers), epochs 0 to {_join(points.epochs)}; {len(runs)} training runs in the grid: "
        f"{done} finished, {part} part-way, {len(runs) - done - part} not started; seeds with "
        f"evaluations {_join(evaluated.seed)}; {_join(evaluated.n)} episodes per evaluation."
    )


def _join_str(values: pd.Series) -> str:
    return ", ".join(sorted({str(v) for v in values.dropna()})) or "?"
