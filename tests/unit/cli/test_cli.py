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
