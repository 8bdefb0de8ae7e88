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
