"""The commands that write results, their work stubbed: `report` passes its seeds on, `latency`
checks its methods before timing, picks its repetitions and writes its JSON."""

import json

import pytest

from mp1bench import latency, report
from mp1bench.cli import main
from mp1bench.report import tables


@pytest.fixture
def built(monkeypatch):
    calls = []

    def build_report(*args):
        calls.append(args)
        return "REPORT"

    monkeypatch.setitem(vars(report), "build_report", build_report)  # setattr would import it
    return calls


def test_report_passes_the_parsed_seeds(built, tmp_path, capsys):
    assert main(["report", "smoke", "--results", str(tmp_path), "--seeds", "0,2", "1"]) == 0
    assert built == [("smoke", str(tmp_path), None, None, [0, 2, 1])]
    assert capsys.readouterr().out == "REPORT\n"
    assert main(["report", "table1", "--profile", "cpu", "--out", "o"]) == 0
    assert built[1] == ("table1", None, "o", "cpu", None)  # no --seeds: every seed


@pytest.fixture
def timed(monkeypatch):
    calls = []

    def measure(methods, **kwargs):
        calls.append((methods, kwargs))
        return [{"method": m, "median_ms": 1.0} for m in methods]

    monkeypatch.setattr(latency, "measure_latency", measure)
    monkeypatch.setattr(tables, "latency_markdown", lambda rows: f"TABLE of {len(rows)}")
    return calls


@pytest.mark.parametrize("size, reps", [("cpu", 50), ("paper", 20)])
def test_latency_writes_its_rows_with_default_repetitions(timed, tmp_path, capsys, size, reps):
    args = ["latency", "--methods", "mp1", "--size", size, "--results", str(tmp_path)]
    assert main(args) == 0
    ((methods, kwargs),) = timed
    assert methods == ["mp1"] and kwargs["reps"] == reps and kwargs["device"] == "cpu"
    path = tmp_path / "latency" / f"cpu_{size}.json"
    assert json.loads(path.read_text()) == [{"method": m, "median_ms": 1.0} for m in methods]
    assert capsys.readouterr().out == f"TABLE of 1\nwritten to {path}\n"


def test_latency_refuses_an_unknown_method_before_timing(timed, tmp_path, capsys):
    assert main(["latency", "--methods", "mp1", "mp2", "--results", str(tmp_path)]) == 2
    assert "mp2" in capsys.readouterr().err
    assert timed == [] and not (tmp_path / "latency").exists()
