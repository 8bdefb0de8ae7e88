"""The controllers and schemes are defined once (derive/control/registry.py): no other source compares a scheme's or
a controller's name, and a scheme added there (hinf, the H-infinity-only ablation) works everywhere the others do."""

import re
from pathlib import Path

import numpy as np
import pytest

import armgen
from armgen.derive.control import registry

ROOT = Path(__file__).resolve().parents[1]
NAMES = "|".join(sorted(set(registry.SCHEMES) | set(registry.CONTROLLERS)))
#: a name compared with == / != or tested for membership in a literal tuple, list or set
COMPARISON = re.compile(rf"""([=!]=\s*["']({NAMES})["'])|(["']({NAMES})["']\s*[=!]=)|"""
                        rf"""(\bin\s*[\(\[\{{]\s*["']({NAMES})["'])""")


def sources():
    for folder in ("derive", "runtime", "templates"):
        for path in sorted((ROOT / folder).rglob("*")):
            if path.suffix in (".py", ".j2") and path.name != "registry.py":
                yield path


def test_no_source_outside_the_registry_compares_a_scheme_or_controller_name():
    hits = [f"{path.relative_to(ROOT)}:{k}: {line.strip()}" for path in sources()
            for k, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1) if COMPARISON.search(line)]
    assert hits == []


def test_the_pattern_catches_the_comparisons_it_is_meant_to():
    for line in ('if controller == "ctc":', "x if 'ffc' != c else y", 'if scheme in ("fbc", "ffc"):',
                 '{% if controller == "fuzzy" %}', "s in ['nominal']"):
        assert COMPARISON.search(line), line
    for line in ('PAPER = {"ffc": 1}', 'name = "ffc"', 'registry.controller(c).adaptive'):
        assert not COMPARISON.search(line), line


def test_every_scheme_runs_a_registered_controller_and_the_defaults_are_the_papers_five():
    assert all(s.controller in registry.CONTROLLERS and s.plant in ("plant", "model")
               for s in registry.SCHEMES.values())
    assert registry.DEFAULT_SCHEMES == ("nominal", "uncompensated", "fuzzy", "fbc", "ffc")
    assert set(armgen.SCHEMES) == set(registry.SCHEMES) and "hinf" in armgen.CONTROLLERS
    assert registry.scheme_of("ctc") == "uncompensated" and registry.scheme_of("hinf") == "hinf"
    hinf = registry.controller("hinf")
    assert hinf.compensated and not hinf.adaptive and hinf.uses == {"design"}
    assert registry.controller("ctc").uses == frozenset()


def test_the_shipped_paper_study_is_unchanged_and_the_ablation_adds_only_hinf():
    paper, ablation = armgen.load_study("paper"), armgen.load_study("paper_ablation")
    assert list(paper.schemes) == list(registry.DEFAULT_SCHEMES)
    assert [s for s in ablation.schemes if s not in paper.schemes] == ["hinf"]
    assert paper.spec.trajectory == ablation.spec.trajectory and paper.spec.L.tolist() == ablation.spec.L.tolist()


def test_a_sweep_axis_of_the_adaptation_does_not_rerun_hinf_but_one_of_the_design_does():
    from armgen.runtime.sweep.file import affects
    assert not affects("hinf", "lambda") and not affects("hinf", "L") and affects("hinf", "R")
    assert affects("hinf", "Kp") and not affects("uncompensated", "epsilon") and affects("ffc", "lambda")


@pytest.mark.slow
def test_the_ablation_table_has_the_hinf_row_and_the_fuzzy_term_does_the_work(tmp_path):
    """Table 1 of paper_ablation: the five cases as in the paper's study (the same numbers), and hinf between
    uncompensated and fbc: the H-infinity term alone barely moves E_p; fbc's reduction is the fuzzy term's."""
    horizon = 4 * np.pi   # two periods: the comparison needs no more
    table = armgen.table1("paper_ablation", out=tmp_path, horizon=horizon)
    paper = armgen.table1("paper", horizon=horizon)
    assert table.failed == {} and list(table.simulations) == ["nominal", "uncompensated", "hinf", "fuzzy", "fbc",
                                                              "ffc"]
    for s in paper.simulations:
        assert np.allclose(table.Ep[s], paper.Ep[s], rtol=1e-9, atol=0)
    red = table.reductions
    assert np.all(red["hinf"] > 0.5) and np.all(red["hinf"] < 2.0)
    assert np.all(red["fbc"] > 100 * red["hinf"])
    assert (tmp_path / "hinf.csv").is_file() and (tmp_path / "hinf.png").is_file()
