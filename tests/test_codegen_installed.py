"""Generation and the build cache work from an installed copy outside the repository (wheel layout:
pyproject's package-dir mapping with only the package data it declares), never writing into the cwd."""

import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = r"""
import sys, armgen.templates
from armgen.derive.codegen.manifest import verify_generated
assert armgen.templates.__file__.startswith(sys.argv[1]), armgen.templates.__file__
from armgen.runtime.cli import main
assert main(["generate", "two_link_paper", "--out", sys.argv[2]]) == 0
verify_generated(sys.argv[2])
from armgen.derive.mechanics.dynamics import build_functions
from armgen.derive.mechanics.robot import load_robot
from armgen.runtime.compiled import load_compiled
rf = build_functions(load_robot("two_link_paper"))
c = load_compiled([rf["gravity"]], "gravity_only")
print(float(c["two_link_paper_gravity"]([0.0, 0.0])[1]))
"""


def install_like_a_wheel(dest: Path) -> None:
    """Copy each package as pyproject maps it: *.py plus the declared package data, nothing else."""
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    for pkg, src in cfg["package-dir"].items():
        target = dest / Path(*pkg.split("."))
        target.mkdir(parents=True)
        patterns = ["*.py", *cfg.get("package-data", {}).get(pkg, [])]
        for pat in patterns:
            for f in (ROOT / src).glob(pat):
                shutil.copy2(f, target / f.name)


def test_generate_and_compile_from_an_installed_copy(tmp_path):
    site = tmp_path / "site"
    install_like_a_wheel(site)
    cwd, home = tmp_path / "cwd", tmp_path / "home"
    cwd.mkdir(), home.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("ARMGEN_CACHE", "XDG_CACHE_HOME", "CC")}
    env.update(HOME=str(home), PYTHONPATH=str(site))
    out = tmp_path / "gen"
    r = subprocess.run([sys.executable, "-c", SCRIPT, str(site), str(out)], cwd=cwd, env=env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert abs(float(r.stdout.strip().splitlines()[-1]) - 1.5 * 0.8 * 9.81) < 1e-12  # G2 at q = 0
    assert list(cwd.iterdir()) == []  # nothing written into the current folder
    assert any((home / ".cache" / "armgen").glob("gravity_only-*/libgravity_only.so"))
    assert (out / "two_link_paper.c").is_file()
