"""Print the README's compact task table from `mp1bench tasks check` JSON outputs: the
Table-1 tasks with expert success and the fewest points on an object in a 128-point cloud
(reset / mid), before the crop mends, after the first (table top and rims) and, where made,
after each later one (the second: upper arm above z = 0.45; the third: new Meta-World
experts; the fourth: the pen expert's second MPPI iteration).

    python scripts/tasks_table.py results/tasks_check_before.json results/tasks_check.json \
        results/tasks_check_zcap.json results/tasks_check_experts.json \
        results/tasks_check_pen.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def _rows(path: str) -> dict[str, dict]:
    return {t["task"]: t for t in json.loads(Path(path).read_text())["tasks"]}


def _points(t: dict | None) -> str:
    if not t:
        return ""
    mp = t["min_points"]
    return f"{mp.get('reset_128', '-')} / {mp.get('mid_128', '-')}"


def main(before_path: str, after_path: str, *later_paths: str) -> None:
    before, after = _rows(before_path), _rows(after_path)
    later = [_rows(path) for path in later_paths]  # each mend after the first, in order
    mends = "".join(f" | after mend {k + 2}" for k in range(len(later)))
    print(f"| task | expert success | object points of 128, reset / mid: before | after mend 1"
          f"{mends} | flag now |")  # fmt: skip
    print("|---" * (5 + len(later)) + "|")
    for name, t in after.items():
        if not t["in_table1"]:
            continue
        now = next((rows[name] for rows in reversed(later) if name in rows), t)
        flag = "; ".join(now["flags"]) or "ok"
        cells = "".join(f" | {_points(rows.get(name))}" for rows in later)
        print(
            f"| {name} | {now['successes']}/{now['episodes']} | {_points(before.get(name))} | "
            f"{_points(t)}{cells} | {flag} |"
        )


if __name__ == "__main__":
    main(*sys.argv[1:])
