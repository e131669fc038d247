"""The profiles' descriptions and the README's profile table state the counts the settings give
(demos, points, batch, epochs, optimisation steps, evaluation episodes and schedule): a changed
setting with a stale sentence fails here."""

import math
import re
from pathlib import Path

import pytest

from mp1bench.profiles import load_profile, resolve
from mp1bench.train import eval_epochs

README = Path(__file__).resolve().parents[2] / "README.md"
DEMO_STEPS = 200  # a Meta-World demo's length: windows per demo


def counts(profile: str) -> dict[str, int]:
    """Return the counts a profile's settings give on a Meta-World task."""
    cfg = resolve("mp1", "door-open", 0, profile)[2]
    batches = math.ceil(cfg.n_demos * DEMO_STEPS / cfg.batch_size)
    return {
        "demos": cfg.n_demos,
        "points": cfg.num_points,
        "batch": cfg.batch_size,
        "epochs": cfg.epochs,
        "steps": (cfg.epochs + 1) * batches,
        "passes": cfg.epochs + 1,
        "batches": batches,
        "episodes": cfg.eval_episodes,
        "every": cfg.eval_every,
        "evaluations": len(eval_epochs(cfg)),
    }


PATTERNS = {  # what a description says -> the count it must equal
    r"(\d+) demos": "demos",
    r"(\d+) points": "points",
    r"batch (\d+)": "batch",
    r"(\d+) epochs(?! \()| (\d+) epochs \(": "epochs",
    r"([\d,]+) steps": "steps",
    r"(\d+) passes": "passes",
    r"of (\d+) batches": "batches",
    r"(\d+) (?:evaluation )?episodes": "episodes",
    r"episodes every (\d+) epochs": "every",
}


@pytest.mark.parametrize("profile", ["smoke", "cpu", "cpu-long", "paper"])
def test_a_profiles_description_states_its_settings_counts(profile):
    text = load_profile(profile).description
    want = counts(profile)
    found = 0
    for pattern, key in PATTERNS.items():
        for match in re.finditer(pattern, text):
            value = next(g for g in match.groups() if g)
            assert int(value.replace(",", "")) == want[key], (profile, match.group(0), want[key])
            found += 1
            break  # the first mention (paper: "1000 epochs Meta-World / 3000 Adroit")
    assert found >= 4, text


def test_the_readmes_profile_table_states_the_settings_counts():
    rows = {
        m.group(1): m.group(2)
        for m in re.finditer(r"^\| `([\w-]+)` \| ([^|]+) \|", README.read_text(), re.M)
    }
    cpu, smoke, long = counts("cpu"), counts("smoke"), counts("cpu-long")
    assert f"{long['steps']:,} steps" in rows["cpu-long"]
    assert f"{long['episodes']} episodes at six evaluations" in rows["cpu-long"]
    assert long["evaluations"] == 6
    assert f"{cpu['steps']:,} steps" in rows["cpu"]
    assert f"{cpu['episodes']} episodes at six evaluations" in rows["cpu"]
    assert cpu["evaluations"] == 6
    assert f"{cpu['demos']} demos, {cpu['points']} points, batch {cpu['batch']}" in rows["cpu"]
    assert f"epochs 0-{smoke['epochs']}, {smoke['episodes']} episodes" in rows["smoke"]
    assert f"{smoke['demos']} demos, {smoke['points']} points" in rows["smoke"]
