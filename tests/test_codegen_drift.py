"""The committed generated/paper/ is what the generator makes today (docs/conventions.md §1): any difference fails.

Byte for byte: every file the manifest lists (C sources, headers, loader, Makefile, CMakeLists.txt, README).
manifest.json is parsed and compared field by field: exactly, except the values that eq. 21's numerical solution
gives (P and every p entry copied from it, marked ``computed`` in the manifest), which may differ by
``drift.COMPUTED_RTOL`` = 1e-10 norm-wise relative (armgen rounds them correctly, so they agree to the bit on every
CPU; the tolerance is the drift check's own margin), and ``manifest_sha256``, which each manifest must match for
itself.

The one allowed skip: the installed CasADi or SymPy differ from requirements.lock (their output may then
differ legitimately); the skip message reports the differences found.
"""

import json
import re
import shutil
from pathlib import Path

import casadi
import numpy as np
import sympy
import pytest

from armgen.derive.codegen import drift
from armgen.derive.codegen import folder as codegen
from armgen.derive.codegen.manifest import verify_generated

from armgen.derive.control import controllers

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
    manifest = verify_generated(COMMITTED)
    assert manifest["name"] == "paper"
    assert not [p for p in COMMITTED.iterdir() if p.suffix in (".so", ".o", ".dylib")]


def test_regenerating_paper_gives_the_committed_folder(paper_generated):
    diffs = drift.compare_folders(COMMITTED, paper_generated.path)
    lock = locked_versions()
    installed = {"casadi": casadi.__version__, "sympy": sympy.__version__}
    mismatched = {k: (v, lock.get(k)) for k, v in installed.items() if lock.get(k) != v}
    if diffs and mismatched:
        pytest.skip(f"installed versions differ from requirements.lock ({mismatched}); generated/paper "
                    f"differs in: {'; '.join(diffs[:5])}")
    assert diffs == [], ("generated/paper/ is stale or was edited; regenerate it with "
                         "'armgen generate --study paper --out generated/paper':\n  " + "\n  ".join(diffs))


def test_the_computed_entries_are_exactly_eq21s_solution():
    """The manifest marks P (16 entries per layout that holds it) and nothing else as computed."""
    layouts = json.loads((COMMITTED / codegen.MANIFEST).read_text())["p_layouts"]
    assert layouts["paper_ctrl"]["computed"] == [f"P[{i}]" for i in range(16)]
    assert layouts["paper_ffc"]["computed"] == [f"P[{i}]" for i in range(16)]
    assert layouts["two_link_paper"]["computed"] == []


def _generate_with_perturbed_riccati(monkeypatch, tmp_path, rel, seed):
    from armgen.runtime.api.generation import study_folder
    solve = controllers.solve_riccati
    rng = np.random.default_rng(seed)

    def perturbed(*args, **kw):
        P = solve(*args, **kw)
        noise = rng.standard_normal(P.shape)
        return P * (1.0 + rel * 0.5 * (noise + noise.T))  # symmetric, like a solver's last bits

    monkeypatch.setattr(controllers, "solve_riccati", perturbed)
    return study_folder("paper", tmp_path / f"paper-{rel:g}-{seed}").path


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_last_bit_noise_in_eq21_is_no_drift(monkeypatch, tmp_path, seed):
    out = _generate_with_perturbed_riccati(monkeypatch, tmp_path, 1e-12, seed)
    m_new = json.loads((out / codegen.MANIFEST).read_text())
    m_old = json.loads((COMMITTED / codegen.MANIFEST).read_text())
    assert m_new["p_layouts"]["paper_ctrl"]["values"] != m_old["p_layouts"]["paper_ctrl"]["values"]  # really perturbed
    assert drift.compare_folders(COMMITTED, out) == []


def test_a_real_change_of_eq21s_solution_is_drift_and_named(monkeypatch, tmp_path):
    out = _generate_with_perturbed_riccati(monkeypatch, tmp_path, 1e-6, 4)
    diffs = drift.compare_folders(COMMITTED, out)
    assert diffs and all(d.startswith("manifest.json: p_layouts.") for d in diffs), diffs
    assert any(re.search(r"paper_ffc\.values\[P\[\d+\]\] \(computed by eq\. 21\).*relative difference .* > 1e-10", d)
               for d in diffs), diffs


def test_an_edited_manifest_fails_its_own_checksum(tmp_path):
    copy = tmp_path / "paper"
    shutil.copytree(COMMITTED, copy)
    path = copy / codegen.MANIFEST
    m = json.loads(path.read_text())
    m["p_layouts"]["paper_ctrl"]["values"][0] += 1.0
    path.write_text(json.dumps(m))
    diffs = drift.compare_folders(COMMITTED, copy)
    assert any("its own checksum does not match" in d for d in diffs)
    assert any("p_layouts.paper_ctrl.values[model.link1.a]" in d for d in diffs)  # not computed: exact
