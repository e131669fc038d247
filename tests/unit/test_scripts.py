"""The compute scripts under scripts/ stop at a sweep stopped by a signal (exit 3: the user or
the cluster asked it to stop) and go on past any other failing sweep."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = {
    "campaign.sh": ["cpu", "0", "1"],
    "scaling.sh": ["cpu"],
    "ablations.sh": ["cpu", "0"],
    "table1_long.sh": ["0", "cpu-long"],
}


def _fake_python(tmp_path: Path, sweep_rc: int) -> tuple[Path, Path]:
    """A Python that logs each `-m mp1bench sweep` call and exits `sweep_rc` for it, and runs
    everything else (the scripts' task listings) with the real interpreter."""
    calls = tmp_path / "calls"
    fake = tmp_path / "python"
    fake.write_text(
        "#!/usr/bin/env bash\n"
        f'if [ "$1" = "-m" ]; then echo "$*" >> {calls}; exit {sweep_rc}; fi\n'
        f'exec {sys.executable} "$@"\n'
    )
    fake.chmod(0o755)
    return fake, calls


@pytest.mark.parametrize("script", SCRIPTS)
@pytest.mark.parametrize("sweep_rc", [3, 1])
def test_script_stops_only_on_a_signalled_sweep(tmp_path, script, sweep_rc):
    fake, calls = _fake_python(tmp_path, sweep_rc)
    proc = subprocess.run(
        ["bash", str(ROOT / "scripts" / script), *SCRIPTS[script]],
        env={**os.environ, "PYTHON": str(fake)},
        capture_output=True,
        text=True,
        timeout=120,
    )
    n = len(calls.read_text().splitlines())
    if sweep_rc == 3:
        assert proc.returncode == 3 and n == 1, (proc.returncode, n, proc.stderr)
    else:  # every sweep of the pass is tried, and the pass ends
        assert proc.returncode == 0 and n > 1, (proc.returncode, n, proc.stderr)
        assert "pass finished" in proc.stdout


def test_the_scaling_script_trains_the_experiment_files_tasks(tmp_path):
    """scaling.sh lists no task of its own: its sweeps cover the scaling experiment's tasks."""
    from mp1bench.grid import load_experiment

    fake, calls = _fake_python(tmp_path, 0)
    subprocess.run(
        ["bash", str(ROOT / "scripts" / "scaling.sh"), "cpu"],
        env={**os.environ, "PYTHON": str(fake)}, capture_output=True, timeout=120, check=True,
    )  # fmt: skip
    swept = {line.split("--tasks ")[1].split()[0] for line in calls.read_text().splitlines()}
    assert swept == {t for g in load_experiment("scaling")["grid"] for t in g["tasks"]}
