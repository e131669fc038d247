"""Where a run ran (Slurm ids included), and signals that ask a run to stop: recorded instead of
killing it, then handed to the handler installed before (submitit's requeue)."""

import os
import signal

from mp1bench.host import stop_signals, where


def test_where_names_the_host_and_the_slurm_job(monkeypatch):
    monkeypatch.setenv("SLURM_ARRAY_JOB_ID", "42")
    info = where()
    assert info["slurm_array_job_id"] == "42" and info["python"] and info["torch"]


def test_a_signal_is_recorded_then_handed_to_the_previous_handler():
    seen = []
    before = signal.signal(signal.SIGUSR2, lambda s, _f: seen.append(s))
    try:
        with stop_signals() as stop:
            os.kill(os.getpid(), signal.SIGUSR2)
            assert stop == {"signal": signal.SIGUSR2} and seen == []  # not yet handed on
        assert seen == [signal.SIGUSR2]
        assert signal.getsignal(signal.SIGUSR2) is not None  # the old handler is back
    finally:
        signal.signal(signal.SIGUSR2, before)


def test_a_signal_before_a_run_opens_its_handler_reaches_the_run():
    """A SIGTERM recorded by the sweep while a run starts is the run's from its first check;
    one before the sweep's own context, or after the run's, is not carried into a new one."""
    with stop_signals((signal.SIGTERM,), hand_on=False) as sweep:
        with stop_signals() as first_run:
            assert first_run == {}
        os.kill(os.getpid(), signal.SIGTERM)  # between runs: the sweep records it
        assert sweep == {"signal": signal.SIGTERM}
        with stop_signals() as run:
            assert run == {"signal": signal.SIGTERM}
    with stop_signals() as later:  # the sweep's context is closed: nothing carried over
        assert later == {}
