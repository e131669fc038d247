"""Demo stores regenerate identically: the same task, count, points and seed give the same
content digest, here and against the digest a committed run recorded on the machine it ran on."""

import json
from pathlib import Path

import pytest

from mp1bench.data.demos import generate_demos
from mp1bench.data.store import read_store

pytestmark = pytest.mark.slow
RECORDS = Path(__file__).resolve().parents[2] / "results" / "records"


def test_same_seed_same_digest(tmp_path):
    a = read_store(generate_demos("reach", 2, 64, 3, tmp_path / "a", progress=False)).digest()
    b = read_store(generate_demos("reach", 2, 64, 3, tmp_path / "b", progress=False)).digest()
    c = read_store(generate_demos("reach", 2, 64, 4, tmp_path / "c", progress=False)).digest()
    assert a == b != c


def _committed_metaworld_run():
    for path in sorted(RECORDS.glob("*/summary.json")):
        summary = json.loads(path.read_text())
        spec = json.loads((path.parent / "spec.json").read_text())["spec"]
        if summary.get("demo_digest") and not spec["task"].startswith("adroit"):
            return summary, spec
    return None


@pytest.mark.skipif(_committed_metaworld_run() is None, reason="no committed Meta-World record")
def test_regenerated_store_matches_a_committed_runs_digest(tmp_path):
    summary, spec = _committed_metaworld_run()
    train = spec["train"]
    store = generate_demos(
        spec["task"], train["n_demos"], train["num_points"], train["demo_seed"], tmp_path,
        progress=False,
    )  # fmt: skip
    assert read_store(store).digest() == summary["demo_digest"], spec["task"]
