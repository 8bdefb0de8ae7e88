"""The README's first Python API block and the examples run as a user would: a script in an empty folder."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def readme_api_block() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("\n## Python API\n", 1)[1].split("\n## ", 1)[0]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def run_script(path: Path, cwd: Path, cache: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLBACKEND="Agg", ARMGEN_CACHE=str(cache))
    return subprocess.run([sys.executable, str(path)], cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def cache(paper_cache):
    """A build cache apart from the user's: the session's (tests/conftest.py), the paper's loops built once."""
    return paper_cache


def test_readme_block_is_plain_statements_of_at_most_ten_lines():
    block = readme_api_block()
    lines = [l for l in block.splitlines() if l.strip()]
    assert len(lines) <= 10 and not any(l.lstrip().startswith(">>>") for l in lines)


@pytest.mark.slow
def test_readme_block_reproduces_table1_and_a_figure(tmp_path, cache):
    script = tmp_path / "readme_block.py"
    script.write_text(readme_api_block())
    work = tmp_path / "empty"
    work.mkdir()
    r = run_script(script, work, cache)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "Table 1 (this run)" in r.stdout and "Table 1 (paper)" in r.stdout
    for scheme in ("nominal", "uncompensated", "fuzzy", "fbc", "ffc"):
        assert re.search(rf"^{scheme}\s+\d", r.stdout, re.M), scheme
    assert (work / "ffc.png").read_bytes()[:4] == b"\x89PNG"
    assert sorted(p.name for p in work.iterdir()) == ["ffc.png"]  # nothing else written into the user's folder


def test_example_adaptation_gain_runs_and_shows_the_gain_helping(tmp_path, cache):
    r = run_script(ROOT / "examples" / "adaptation_gain.py", tmp_path, cache)
    assert r.returncode == 0, r.stderr[-2000:]
    ep2 = [float(m) for m in re.findall(r"ffc, L = \S+: E_p = \S+, (\S+) rad\^2", r.stdout)]
    assert len(ep2) == 3 and ep2[0] > ep2[1] > ep2[2]  # a larger adaptation gain tracks joint 2 better
    assert (tmp_path / "adaptation_gain.png").read_bytes()[:4] == b"\x89PNG"
