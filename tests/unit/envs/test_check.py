"""`tasks check`'s verdicts and outputs, from measured numbers: the visibility flag at the
threshold, success rates, the Markdown table and the JSON with demo cost as a ratio."""

import json
import math

from mp1bench.envs.check import MIN_OBJECT_POINTS, TaskCheck, format_checks, to_json


def check(task="door-open", objects=("door",), mid_128=MIN_OBJECT_POINTS, demo_s=2.0):
    points = {("reset", 128): 10, ("mid", 128): mid_128, ("reset", 512): 40, ("mid", 512): 16}
    share = {("reset", 128): 0.25, ("mid", 128): 0.4}
    return TaskCheck(task, "metaworld", True, objects, 4, 3, demo_s, points, share)


def test_an_object_with_too_few_points_in_any_frame_or_no_object_is_flagged():
    assert check().flags == [] and check().success_rate == 0.75
    assert check(mid_128=MIN_OBJECT_POINTS - 1).flags == [
        f"an object has < {MIN_OBJECT_POINTS} of 128 points"
    ]
    assert check(objects=()).flags == ["no object to see (the goal is drawn in no image)"]
    unmeasured = TaskCheck("reach", "metaworld", True, ("goal",), 0, 0, 0.0)
    assert unmeasured.flags == ["visibility not measured"]  # not '< 4 points'
    assert math.isnan(unmeasured.success_rate)


def test_the_table_has_a_row_per_task_with_cost_relative_to_the_reference():
    checks = [check(), check("push", mid_128=1, demo_s=5.0)]
    lines = format_checks(checks, 2.0, "door-open").splitlines()
    assert len(lines) == 4 and "(x door-open)" in lines[0]
    assert all(line.count("|") == 11 for line in lines)
    assert "| door-open | yes | 3/4 | 1.00 | door | 10 / 4 | 40 / 16 | 25% / 40% | ok |" in lines[2]
    assert "| 2.50 |" in lines[3] and lines[3].endswith("points |")


def test_the_json_holds_the_tables_numbers():
    out = to_json([check(), check("push", demo_s=1.0)], 2.0, 5, "door-open")
    assert json.loads(json.dumps(out)) == out
    assert out["reference_task"] == "door-open" and out["min_object_points"] == MIN_OBJECT_POINTS
    door, push = out["tasks"]
    assert door["demo_ratio"] == 1.0 and push["demo_ratio"] == 0.5
    assert door["min_points"] == {"reset_128": 10, "mid_128": 4, "reset_512": 40, "mid_512": 16}
    assert door["flags"] == [] and door["objects"] == ["door"] and door["successes"] == 3
