"""The Adroit diagnosis's training runs beside the Table-1 runs they are measured against: one
row per (profile, grid, task) of `adroit_diagnosis` and of Table 1's Adroit DP3 cells, read
from the committed records through the report's own reader (`report.collect`).

    python benchmarks/adroit_diagnosis_runs.py --out results/adroit/diagnosis_runs.md

`top-5` is the mean of the five best evaluations (the paper's score); `final` the final
weights' success on the held-out episodes (cpu-long) or the last evaluation (cpu); `best`
the best single evaluation. Table-1 and scaling cells not yet run say so; a diagnosis grid
not run at a profile is left out.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd


def _pct(value: object) -> str:
    return "—" if value is None or pd.isna(value) else f"{100 * float(value):.0f}"


def rows(profiles: list[str]) -> list[str]:
    """Return the Markdown rows of every diagnosis and Table-1 Adroit DP3 cell at `profiles`
    (and the scaling study's, at the cpu profile)."""
    from mp1bench.report.collect import collect

    def dp3_adroit(frame: pd.DataFrame, label: str) -> pd.DataFrame:
        keep = (frame.suite == "adroit") & (frame.method == "dp3") & (frame.variant == "default")
        return frame[keep & frame.group.isin(["main", "adroit"])].assign(group=label)

    out = []
    for profile in profiles:
        frames = [dp3_adroit(collect("table1", profile=profile, seeds=[0]), "Table 1")]
        if profile == "cpu":
            frames.append(dp3_adroit(collect("scaling", profile=profile, seeds=[0]), "scaling"))
        diag = collect("adroit_diagnosis", profile=profile)
        frames.append(diag[diag.state != "missing"])
        for _, r in pd.concat(frames).iterrows():
            held = r.held_out if r.state == "done" and pd.notna(r.held_out) else r.final
            score = _pct(r.top5) if r.state == "done" else f"— {r.state}"
            out.append(
                f"| {profile} | {r.group} | {r.task} | {r.epochs} | {score} | {_pct(held)} | "
                f"{_pct(r.best)} | `{r.run_id}` |"
            )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profiles", nargs="+", default=["cpu", "cpu-long"])
    parser.add_argument("--out", type=Path, help="also write the Markdown here")
    args = parser.parse_args()
    head = [
        "| profile | grid | task | epochs | top-5 (%) | final (%) | best (%) | run |",
        "|---|---|---|---|---|---|---|---|",
    ]
    text = "\n".join(head + rows(args.profiles)) + "\n"
    print(text)
    if args.out:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
