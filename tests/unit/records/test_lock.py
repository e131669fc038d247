"""The run lock: one holder at a time, the holder's pid in the refusal, never stale after its
holder dies."""

import os
import signal
import subprocess
import sys
import textwrap

import pytest

from mp1bench.records.lock import RunBusy, is_locked, run_lock


def test_lock_is_exclusive(tmp_path):
    with run_lock(tmp_path):
        assert is_locked(tmp_path)
        with pytest.raises(RunBusy), run_lock(tmp_path):
            pass
    assert not is_locked(tmp_path)


def test_lock_of_a_killed_process_is_not_stale(tmp_path):
    code = textwrap.dedent(f"""
        import sys, time
        from pathlib import Path
        from mp1bench.records.lock import run_lock
        with run_lock(Path({str(tmp_path)!r})):
            print("locked", flush=True)
            time.sleep(60)
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "locked"
    assert is_locked(tmp_path)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not is_locked(tmp_path)
    with run_lock(tmp_path):
        pass


def test_the_refusal_names_the_holder_and_a_folder_never_locked_is_free(tmp_path):
    run = tmp_path / "run"
    assert not is_locked(run)  # no lock file yet
    with run_lock(run):  # the folder is made
        with pytest.raises(RunBusy, match=f"is locked by pid {os.getpid()}$"), run_lock(run):
            pass
        assert (run / "lock").read_text() == f"{os.getpid()}\n"
    with run_lock(run):  # released: the next holder takes it
        assert is_locked(run)
