"""Shared fixtures: robots and their CasADi functions are derived once per test session."""

import numpy as np
import pytest

from armgen.derive.mechanics.dynamics import build_functions
from armgen.derive.mechanics.robot import load_robot


@pytest.fixture(scope="session")
def paper_functions():
    """CasADi functions of the paper's actual arm (`two_link_paper`)."""
    return build_functions(load_robot("two_link_paper"))


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


_FUNCTIONS = {}


@pytest.fixture(scope="session")
def functions_of():
    """``functions_of(name_or_robot)``: CasADi functions of a shipped robot (by name) or a Robot, cached."""
    def get(ref):
        key = ref if isinstance(ref, str) else ref.name
        if key not in _FUNCTIONS:
            _FUNCTIONS[key] = build_functions(load_robot(ref) if isinstance(ref, str) else ref)
        return _FUNCTIONS[key]
    return get


@pytest.fixture(scope="session")
def paper_generated(tmp_path_factory):
    """The paper's study generated once per session into a temporary folder (derive/codegen/folder.py)."""
    from armgen.runtime.api.generation import study_folder
    return study_folder("paper", tmp_path_factory.mktemp("generated") / "paper")


@pytest.fixture(scope="session")
def paper_cache(tmp_path_factory):
    """A build cache of this session, empty when the session starts (the user's cache plays no part): the tests
    that build the paper's study in a cache of their own share it, so its loops are compiled once a session.
    Tests of the cache itself (cold builds, warm runs, records) keep caches of their own."""
    return tmp_path_factory.mktemp("paper-cache")


@pytest.fixture(scope="session")
def paper_table1(tmp_path_factory, paper_cache):
    """``armgen table1 --out OUT --json OUT/t1.json --quiet`` of the paper's study (the CLI, the whole horizon,
    CSVs and figures) run once a session in :func:`paper_cache`: (OUT, the JSON as a dict)."""
    import json
    from armgen.runtime.cli import main
    out = tmp_path_factory.mktemp("table1")
    mp = pytest.MonkeyPatch()
    mp.setenv("ARMGEN_CACHE", str(paper_cache))
    try:
        assert main(["table1", "--out", str(out), "--json", str(out / "t1.json"), "--quiet"]) == 0
    finally:
        mp.undo()
    return out, json.loads((out / "t1.json").read_text())
