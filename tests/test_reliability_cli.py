"""Reliability matrix, part 4: ``--help`` everywhere. Iterates ``runtime/cli/__init__.py``'s COMMANDS, so a new
subcommand is covered without editing this file; usage errors exit 2."""

import subprocess
import sys

import pytest

from armgen.runtime.cli import COMMANDS, build_parser, main


def test_every_registered_command_is_in_the_parser():
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    assert set(sub.choices) == set(COMMANDS)


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_subcommand_prints_help_and_exits_0(command, capsys):
    with pytest.raises(SystemExit) as info:
        main([command, "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: armgen {command}") and "--help" in out


def test_top_level_help_lists_every_command(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert all(c in out for c in COMMANDS) and "Exit codes" in out


@pytest.mark.parametrize("argv", [["bogus"], [], ["check"], ["simulate", "--scheme", "pid"]],
                         ids=["unknown-command", "no-command", "missing-argument", "bad-choice"])
def test_usage_errors_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "usage: armgen" in err and "error:" in err
    if argv == ["bogus"]:
        assert "invalid choice: 'bogus'" in err


def test_console_entry_point_help_in_a_real_process():
    r = subprocess.run([sys.executable, "-m", "armgen.runtime.cli", "check", "--help"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.startswith("usage: armgen check") and r.stderr == ""
