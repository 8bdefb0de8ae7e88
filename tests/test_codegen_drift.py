"""The committed generated/paper/ is what the generator makes today (SPEC §2): any difference fails.

The one allowed skip: the installed CasADi or SymPy differ from requirements.lock (their output may then
differ legitimately); the skip message reports the differences found.
"""

import re
from pathlib import Path

import casadi
import sympy
import pytest

from armgen.derive import codegen

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "generated" / "paper"


def locked_versions() -> dict[str, str]:
    out = {}
    for line in (ROOT / "requirements.lock").read_text().splitlines():
        m = re.match(r"^\s*([A-Za-z0-9_.-]+)==([^\s;#]+)", line)
        if m:
            out[m.group(1).lower()] = m.group(2)
    return out


def test_committed_folder_verifies():
    manifest = codegen.verify_generated(COMMITTED)
    assert manifest["name"] == "paper"
    assert not [p for p in COMMITTED.iterdir() if p.suffix in (".so", ".o", ".dylib")]


def test_regenerating_paper_gives_the_committed_folder(paper_generated):
    diffs = codegen.compare_folders(COMMITTED, paper_generated.path)
    lock = locked_versions()
    installed = {"casadi": casadi.__version__, "sympy": sympy.__version__}
    mismatched = {k: (v, lock.get(k)) for k, v in installed.items() if lock.get(k) != v}
    if diffs and mismatched:
        pytest.skip(f"installed versions differ from requirements.lock ({mismatched}); generated/paper "
                    f"differs in: {'; '.join(diffs[:5])}")
    assert diffs == [], ("generated/paper/ is stale or was edited; regenerate it with "
                         "'armgen generate --study paper --out generated/paper':\n  " + "\n  ".join(diffs))
