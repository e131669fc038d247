"""Print the README's compact task table from `mp1bench tasks check` JSON outputs: the
Table-1 tasks with expert success and the fewest points on an object at 128 points (reset /
mid), before and after the crop mend.

    python scripts/tasks_table.py results/tasks_check.json results/tasks_check_before.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def main(after_path: str, before_path: str) -> None:
    after = {t["task"]: t for t in json.loads(Path(after_path).read_text())["tasks"]}
    before = {t["task"]: t for t in json.loads(Path(before_path).read_text())["tasks"]}
    print("| task | expert success | object points of 128, reset / mid: before -> after | flag |")
    print("|---|---|---|---|")
    for name, t in after.items():
        if not t["in_table1"]:
            continue
        mp = t["min_points"]
        now = f"{mp.get('reset_128', '-')} / {mp.get('mid_128', '-')}"
        b = before.get(name, {}).get("min_points", {})
        was = f"{b.get('reset_128', '-')} / {b.get('mid_128', '-')} -> " if b else ""
        flag = "; ".join(t["flags"]) or "ok"
        print(f"| {name} | {t['successes']}/{t['episodes']} | {was}{now} | {flag} |")


if __name__ == "__main__":
    main(*sys.argv[1:3])
