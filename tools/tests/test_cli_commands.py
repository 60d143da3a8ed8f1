"""`rtod`'s command table (rtod_tools.cli.COMMANDS): each command line
imports only the module that registers its command, and the table says
exactly what each module registers, so it cannot drift from the modules."""
from __future__ import annotations

import argparse
import importlib
import json
import subprocess
import sys

import pytest

from rtod_tools import cli


def _registered_by(module: str) -> list[str]:
    """The top-level command names a module's register() adds, on a fresh parser."""
    sub = argparse.ArgumentParser().add_subparsers()
    importlib.import_module(module).register(sub)
    return list(sub.choices)


def _commands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(subs[0].choices) if subs else {}


def _parser_tree(parser: argparse.ArgumentParser, path=()) -> dict:
    """Every parser under this one (nested actions too) by its command path:
    its help text and its option strings, what a user sees of it."""
    out = {path: (parser.format_help(),
                  [(a.dest, tuple(a.option_strings), a.nargs, a.default, a.required) for a in parser._actions])}
    for name, p in _commands(parser).items():
        out.update(_parser_tree(p, path + (name,)))
    return out


@pytest.mark.parametrize("module", cli.SUBCOMMAND_MODULES)
def test_the_table_names_exactly_what_each_module_registers(module):
    assert _registered_by(module) == [c for c, m in cli.COMMANDS.items() if m == module]


def test_every_command_of_the_whole_parser_is_in_the_table_in_its_order():
    # the order is `rtod --help`'s list of commands
    assert list(_commands(cli.build_parser())) == list(cli.COMMANDS)
    assert cli.SUBCOMMAND_MODULES == list(dict.fromkeys(cli.COMMANDS.values()))


@pytest.mark.parametrize("command", list(cli.COMMANDS))
def test_a_lazy_parse_builds_the_same_parser_for_its_command(command, monkeypatch):
    monkeypatch.setenv("COLUMNS", "100")   # the same wrapping for both helps
    lazy = cli.build_parser([command, "--help"])
    assert list(_commands(lazy)) == [c for c, m in cli.COMMANDS.items() if m == cli.COMMANDS[command]]
    full = _commands(cli.build_parser())[command]
    assert _parser_tree(_commands(lazy)[command]) == _parser_tree(full)


@pytest.mark.parametrize("argv, modules", [
    (["--version"], []),                       # argparse acts on it before any command
    (["--version", "demo"], []),
    (["sketch", "build", "x"], ["rtod_tools.cli_sketch"]),
    (["record", "--help"], ["rtod_tools.replay.cli"]),
    ([], cli.SUBCOMMAND_MODULES),              # the help: every command
    (["--help"], cli.SUBCOMMAND_MODULES),
    (["-h", "demo"], cli.SUBCOMMAND_MODULES),
    (["--vers"], cli.SUBCOMMAND_MODULES),      # an abbreviation: argparse's to resolve
    (["--", "demo"], cli.SUBCOMMAND_MODULES),
    (["dem"], cli.SUBCOMMAND_MODULES),         # invalid choice: the whole list in the error
])
def test_which_modules_a_command_line_needs(argv, modules):
    assert cli.modules_for(argv) == modules


_LOADED = (
    "import argparse, importlib, json, sys\n"
    "from rtod_tools import cli\n"
    "argv = json.loads(sys.argv[1])\n"
    "if argv[0] == 'register':\n"
    "    importlib.import_module(argv[1]).register(argparse.ArgumentParser().add_subparsers())\n"
    "else:\n"
    "    try:\n"
    "        cli.main(argv)\n"
    "    except SystemExit:\n"
    "        pass\n"
    "print(json.dumps(sorted(m for m in cli.SUBCOMMAND_MODULES if m in sys.modules)))\n")


def _loaded_after(argv: list[str]) -> list[str]:
    """The subcommand modules a fresh interpreter holds after `rtod argv`
    (or after ["register", module]: that module imported and registered alone)."""
    r = subprocess.run([sys.executable, "-c", _LOADED, json.dumps(argv)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout.splitlines()[-1])


def test_a_command_imports_no_other_commands_module():
    """A bad flag (exit 2 before any work, as most of test_bad_inputs.py's
    command lines) loads the command's module and what that module itself
    imports (`rtod threshold` runs demo's closed loop; `rtod emu` takes
    demo's options), nothing else."""
    for command, module in cli.COMMANDS.items():
        own = _loaded_after(["register", module])
        assert module in own
        assert _loaded_after([command, "--no-such-flag"]) == own, command
    assert _loaded_after(["--version"]) == []
    assert _loaded_after(["no-such-command"]) == sorted(cli.SUBCOMMAND_MODULES)
