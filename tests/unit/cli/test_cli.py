"""The command line as a user meets it: every option says what it does, every command's help
ends with an example."""

import argparse

from mp1bench.cli import build_parser


def _commands(parser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield name, sub
                yield from ((f"{name} {n}", s) for n, s in _commands(sub))


def test_every_option_has_help_and_every_command_an_example():
    parser = build_parser()
    assert parser.epilog.startswith("Example:")
    commands = dict(_commands(parser))
    assert {"train", "sweep", "report", "tasks check", "show"} <= set(commands)
    for name, sub in commands.items():
        if any(isinstance(a, argparse._SubParsersAction) for a in sub._actions):
            continue  # a command group (`tasks`): its commands are checked
        assert (sub.epilog or "").startswith("Example: mp1bench"), name
        for action in sub._actions:
            if not isinstance(action, argparse._HelpAction):
                assert action.help, f"{name}: {action.dest} has no help"


def test_only_a_closed_stdout_is_a_quiet_broken_pipe(monkeypatch, capsys):
    """A BrokenPipeError exits 0 in silence only when stdout's reader has gone (`| head`); one
    from another pipe (an evaluation worker's, say) is one line and a non-zero exit."""
    import os
    import sys

    from mp1bench.cli import inspect, main, stdout_closed

    def broken(_args):
        raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(inspect, "_cmd_list", broken)
    assert not stdout_closed()  # capsys: no file behind stdout
    assert main(["list", "policies"]) == 2
    err = capsys.readouterr().err
    assert err == "mp1bench: error: Broken pipe (a pipe to another process, not stdout)\n"
    read, write = os.pipe()
    with os.fdopen(write, "w") as pipe:
        monkeypatch.setattr(sys, "stdout", pipe)
        assert not stdout_closed() and main(["list", "policies"]) == 2  # the reader is still there
        os.close(read)
        assert stdout_closed()
        monkeypatch.setattr(sys, "stderr", open(os.devnull, "w"))  # noqa: SIM115 (main closes it)
        assert main(["list", "policies"]) == 0
        monkeypatch.undo()
