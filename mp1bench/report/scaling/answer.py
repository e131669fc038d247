"""The scaling report's answer, in sentences computed from the curves: does the reference
overtake the other method with more training, at the shorter (early) budget and at the last
step both have reached, with its caveats; one paragraph per group."""

from __future__ import annotations

import pandas as pd

from mp1bench.report.scaling.declared import Early
from mp1bench.report.scaling.points import curves
from mp1bench.report.scaling.tables import reach_table
from mp1bench.report.table_defs import label


def summary_paragraphs(points: pd.DataFrame, reference: str, other: str, early: Early) -> list:
    """Return the report's answer: one paragraph computed from the first group's curves (the
    reference against `other` at the early budget and at the last step both have reached, on
    how many tasks it is ahead there, and what that says, with its caveats), then one for
    each later group where both have evaluations (e.g. Adroit)."""
    groups = list(dict.fromkeys(points.group)) if len(points) else [None]
    r, o = label(reference), label(other)
    first = points[points.group == groups[0]]
    answer = _answer(first, reference, other, early)
    if answer is None:
        return [f"No task has evaluations of both {r} and {o} yet: nothing to answer from."]
    # a run with evaluations that has not finished (a pending run has none, and says nothing)
    under_way = "Some of this is from runs still under way (dashed; * in the tables). "
    evaluated = points[points.step.notna()]
    caveats = (
        (under_way if _unfinished(first) else "")
        + f"Seeds {join(evaluated.seed)}, {join(evaluated.n)} episodes per evaluation. One "
        "evaluation of 20 episodes has a 95% interval about 40 points wide near 50%, so a "
        "one-seed gap under about 20 points on one task is not a finding; the mean over tasks "
        "is steadier."
    )
    out = [f"**Does {r} overtake {o} with more training?** {answer[0]} {answer[1]} {caveats}"]
    for group in groups[1:]:
        g = points[points.group == group]
        if (answer := _answer(g, reference, other, early)) is not None:
            out.append(f"**The {group} tasks** ({_which_tasks(g, reference, other)}): "
                       f"{answer[0]} {answer[1]}")  # fmt: skip
    return out


def _which_tasks(points: pd.DataFrame, reference: str, other: str) -> str:
    """Return a later group's tasks with both methods, those with one only, and whether runs
    are still under way."""
    both = _both_tasks(points, reference, other)
    seen = points[points.step.notna()]
    alone = [
        f"; {t}: {', '.join(map(label, dict.fromkeys(seen.method[seen.task == t])))} only"
        for t in dict.fromkeys(seen.task)
        if t not in both
    ]
    return (
        ", ".join(both) + "".join(alone) + ("; runs still under way" if _unfinished(points) else "")
    )


def _both_tasks(points: pd.DataFrame, reference: str, other: str) -> list[str]:
    """Return the tasks (in order) on which both methods have evaluations."""
    seen = points[points.step.notna()]
    has = [set(seen.task[seen.method == m]) for m in (reference, other)]
    return [t for t in dict.fromkeys(seen.task) if t in has[0] & has[1]]


def _unfinished(points: pd.DataFrame) -> bool:
    """Return whether a run with evaluations has not finished (a pending run has none)."""
    return bool(((points.state != "done") & points.step.notna()).any())


def _answer(
    points: pd.DataFrame, reference: str, other: str, early: Early
) -> tuple[str, str] | None:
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
    at_early = both[both.step == early.steps]
    parts = []
    if len(at_early):
        parts.append(
            f"At the {early.profile} profile's {early.steps:,} steps {r} averages "
            f"{at_early.mean_r.mean():.1f}% against {o}'s {at_early.mean_o.mean():.1f}% "
            f"({_tasks(len(at_early))})"
        )
    parts.append(
        f"At the last step both have reached on each task ({_steps(last.step)}), {r} averages "
        f"{last.mean_r.mean():.1f}% against {o}'s {last.mean_o.mean():.1f}% and is at or "
        f"above it on {int((last.mean_r >= last.mean_o).sum())} of {_tasks(len(last))}"
    )
    nil = last.task[(last.mean_r == 0) & (last.mean_o == 0)].tolist()
    if nil and len(nil) < len(last):  # a tie at 0% counts as "at or above" but says nothing
        parts[-1] += f" (both at 0% on {', '.join(nil)})"
    gap_early = float((at_early.mean_r - at_early.mean_o).mean()) if len(at_early) else None
    verdict = _verdict(points, reference, other, early, last, gap_early)
    if len(last) < 2:  # one task cannot speak for the suite
        verdict = f"On this one task so far: {verdict[0].lower()}{verdict[1:]}"
    return " ".join(p + "." for p in parts), verdict


def _verdict(
    points: pd.DataFrame,
    reference: str,
    other: str,
    early: Early,
    last: pd.DataFrame,
    gap_early: float | None,
) -> str:
    """Return what the gap at the last common steps (`last`) says beside the early one."""
    r, o, p = label(reference), label(other), early.profile
    gap_late = float((last.mean_r - last.mean_o).mean())
    if last.step.max() < early.steps:
        return f"Too early to tell: no run has passed the {p} profile's budget yet."
    if max(last.mean_r.max(), last.mean_o.max()) == 0:
        return "Neither has any success yet, so nothing is settled."
    if gap_late >= 0:
        verdict = f"{r} has caught up with {o} on the mean by then."
        if gap_early is not None and gap_early < 0:
            verdict += " " + _budget_meaning(points, reference, other, early)
        return verdict
    if gap_early is not None and gap_late > gap_early:
        return (
            f"The gap narrows with training ({gap_early:+.1f} to {gap_late:+.1f} points), so "
            f"the {p} Table 1's order is in part the short budget's, but "
            f"{r} has not overtaken {o} by then."
        )
    return (
        f"The gap does not narrow ({gap_late:+.1f} points at the end), so the {p} Table 1's "
        "order is not only the short budget's."
    )


def _budget_meaning(points: pd.DataFrame, reference: str, other: str, early: Early) -> str:
    """Return what a catch-up after the early budget means for that profile's Table 1 and its
    budget, on the tasks measured: their gap there is one of budget, the step by which the
    reference had first reached the other on each of them, and the step from which it stays
    at or above it on each (a first reach can be one noisy evaluation)."""
    r, o, p = label(reference), label(other), early.profile
    table = reach_table(points, reference, [other])
    reached, stays = table["first step reached"], table["ahead from step"]
    where = "this task" if len(reached) == 1 else f"these {len(reached)} tasks"
    text = (
        f"On {where} the {p} Table 1's gap is one of budget: at {early.steps:,} steps {r} "
        "is still learning."
    )
    steps = [int(v) for v in reached if not isinstance(v, str)]
    held = [int(v) for v in stays if not isinstance(v, str)]
    if not steps or len(steps) != len(reached):
        return text
    most = max(steps)
    text += f" It first reached {o} by {most:,} steps ({_times(most, early)} the {p} budget)"
    if held and len(held) == len(stays):
        return text + (
            f" and stays at or above it from {max(held):,} steps ({_times(max(held), early)}) "
            f"on every task. A {p} profile meant to rank the two needs about that many steps."
        )
    return text + f", but ends below {o} on some task."


def _times(steps: int, early: Early) -> str:
    """Return `steps` as a multiple of the early budget ("15x", "0.25x")."""
    x = steps / early.steps
    return f"{x:.0f}x" if x >= 1 else f"{x:.2g}x"


def _tasks(n: int) -> str:
    return f"{n} task" + ("s" if n != 1 else "")


def _steps(steps: pd.Series) -> str:
    lo, hi = int(steps.min()), int(steps.max())
    return f"{lo:,} steps" if lo == hi else f"{lo:,} to {hi:,} steps"


def join(values: pd.Series) -> str:
    """Return the distinct integers of `values`, ascending, comma-separated ("none": none)."""
    vals = sorted({int(v) for v in values.dropna()})
    return ", ".join(map(str, vals)) or "none"
