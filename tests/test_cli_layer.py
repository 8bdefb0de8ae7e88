"""The command line is a thin layer over the public API: every ``runtime/cli/cmd_*.py`` imports nothing of armgen's but
``armgen`` itself (and of the standard library only argparse and sys), and uses only names in ``armgen.__all__``."""

import ast
from pathlib import Path

import armgen
from armgen.runtime.cli import COMMANDS

RUNTIME = Path(__file__).resolve().parents[1] / "runtime"
CLI = RUNTIME / "cli"
ALLOWED_MODULES = {"__future__", "argparse", "sys", "armgen"}


def command_modules():
    files = sorted(CLI.glob("cmd_*.py"))
    assert {f.stem for f in files} == set(COMMANDS.values())  # every command is checked, and only commands
    return files


def test_command_modules_import_only_the_public_surface():
    for path in command_modules():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
                assert all(n in ALLOWED_MODULES for n in names), (path.name, names)
            elif isinstance(node, ast.ImportFrom):
                assert node.level == 0 and node.module in ALLOWED_MODULES, (path.name, node.module, node.level)
                if node.module == "armgen":
                    assert all(a.name in armgen.__all__ for a in node.names), (path.name, [a.name for a in node.names])


def test_command_modules_use_only_names_in_armgen_all():
    for path in command_modules():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        used = {n.attr for n in ast.walk(tree)
                if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name) and n.value.id == "armgen"}
        assert used <= set(armgen.__all__), (path.name, used - set(armgen.__all__))


def test_the_library_prints_no_notices():
    """Outside the CLI, the progress lines a caller asks for (progress=True) are the only prints to stderr;
    notices go through logging: no module of derive/ or runtime/ but cli and cmd_* prints 'armgen: ...'."""
    root = RUNTIME.parent
    modules = sorted((root / "derive").rglob("*.py")) + sorted(RUNTIME.rglob("*.py"))
    assert len(modules) > 40   # the subpackages are searched too
    for path in modules:
        if path.parent == CLI:
            continue
        text = path.read_text(encoding="utf-8")
        assert 'print(f"armgen: ' not in text and "print('armgen: " not in text and 'print("armgen: ' not in text, path
