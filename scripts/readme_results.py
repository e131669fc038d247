"""Write the README's "Results at a glance" block from the committed reports (each report's
tables/headline.md, the scaling report's tables/summary.md and a figure), so that the README
states no number or count that the reports do not. `--check` exits 1 if the README is stale.

    python scripts/readme_results.py [--check]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BEGIN = "<!-- results:begin (written by scripts/readme_results.py from the reports) -->"
END = "<!-- results:end -->"
REPORTS = [  # (title, report folder, figure, what the figure shows)
    (
        "Table 1 at the cpu profile",
        "results/table1_cpu",
        "figures/iqm.png",
        "The figure: each method's IQM (interquartile mean over tasks) of top-5 success, not the "
        "means of the table above; one seed, 10 episodes per evaluation, 1,008 steps.",
    ),
    (
        "Does MP1 overtake DP3 with more training? The cpu profile trained 15x longer",
        "results/scaling_cpu",
        "figures/curves_steps.png",
        "The figure: success of one evaluation (20 episodes) against training steps, per task "
        "and method, seed 0, up to 15,120 steps.",
    ),
    (
        "The paper's ablations at the cpu profile",
        "results/ablations_cpu",
        "figures/paired.png",
        "The figure: per-task differences of three ablations (filled ours, hollow the paper's) "
        "and their mean with a 95% interval over tasks; one seed, 10 episodes, 1,008 steps.",
    ),
]
LONG = (
    "Table 1 at 10,080 steps (the cpu-long profile)",
    "results/table1_cpu-long",
    "figures/budgets.png",
    "The figure: each method's mean top-5 success over the tasks it has at both budgets, at "
    "1,008 and at 10,080 steps, beside the paper's 37-task average; one seed, 20 episodes.",
)


def _long_ready() -> bool:
    """Return True once MP1 and DP3 are done on every Meta-World task of the cpu-long Table 1
    (its tiers table): from then on its section leads the block."""
    tiers = ROOT / LONG[1] / "tables" / "tiers.csv"
    if not tiers.exists():
        return False
    import pandas as pd

    rows = pd.read_csv(tiers).set_index("Method")
    done = [rows.loc[m, "metaworld"].split(" / ") for m in ("MP1", "DP3") if m in rows.index]
    return len(done) == 2 and all(a == b for a, b in done)


def reports() -> list[tuple[str, str, str, str]]:
    """Return the reports of the block in order: the cpu-long Table 1 first once its first
    tier is done, else after the others while it is under way (when it has a report)."""
    if not (ROOT / LONG[1] / "REPORT.md").exists():
        return REPORTS
    if _long_ready():
        return [LONG, *REPORTS]
    return [*REPORTS, (LONG[0] + ": under way", *LONG[1:])]


def _section(title: str, folder: str, figure: str, caption: str) -> list[str]:
    base = ROOT / folder
    lines = [f"### {title}", ""]
    if not (base / "REPORT.md").exists():
        return [*lines, f"No report yet: `{folder}` has none.", ""]
    for name in ("summary.md", "headline.md", "budget_means.md"):
        part = base / "tables" / name
        if part.exists():
            lines += [part.read_text().strip(), ""]
    if (base / figure).exists():
        lines += [f"![{title}]({folder}/{figure})", "", f"*{caption}*", ""]
    return [*lines, f"Full report: [{folder}/REPORT.md]({folder}/REPORT.md).", ""]


def block() -> str:
    """Return the block between the markers, markers included."""
    lines = [BEGIN, ""]
    for title, folder, figure, caption in reports():
        lines += _section(title, folder, figure, caption)
    return "\n".join([*lines, END])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if the README is stale")
    args = parser.parse_args()
    readme = ROOT / "README.md"
    text = readme.read_text()
    start, end = text.index(BEGIN), text.index(END) + len(END)
    new = text[:start] + block() + text[end:]
    if args.check:
        if new != text:
            print("README.md's results block is stale: run python scripts/readme_results.py")
            return 1
        return 0
    readme.write_text(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
