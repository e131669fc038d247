"""Write the run id of every job of every built-in experiment at every built-in profile to a
JSON file, to compare two code versions: a change that must leave run ids as they are leaves
this file byte-identical.

    python scripts/run_ids.py before.json   # on the old commit (PYTHONPATH=<its checkout>)
    python scripts/run_ids.py after.json && cmp before.json after.json
"""

from __future__ import annotations

import json
import sys

from mp1bench.grid import expand, experiment_names

PROFILES = ("smoke", "cpu", "cpu-long", "paper", "released")


def main(out: str) -> None:
    ids: dict[str, object] = {}
    for exp in experiment_names():
        for profile in PROFILES:
            try:
                jobs = expand(exp, profile=profile).jobs
            except Exception as exc:  # an experiment a profile cannot expand: say so, go on
                ids[f"{exp}/{profile}"] = f"error {type(exc).__name__}: {exc}"
                continue
            ids[f"{exp}/{profile}"] = sorted(
                f"{j.group}/{j.variant}/{j.spec.run_id}/{'|'.join(j.runtime)}" for j in jobs
            )
    with open(out, "w") as f:
        json.dump(ids, f, indent=0, sort_keys=True)
    print(sum(len(v) for v in ids.values() if isinstance(v, list)), "jobs")


if __name__ == "__main__":
    main(sys.argv[1])
