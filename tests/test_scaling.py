"""The generated C of 7-joint arms stays small: every translation unit of a closed loop (continuous: rhs, CVODES
Jacobian, Newton matrix, outputs; sampled: the Radau plant step, the CVODES plant fallback, the law) and of the
robots' kernels is at most 300 KB, no C function in it over 150 KB (derive/mechanics/kernels.py).

The loops are built on compiled kernels (externals: their C calls the robots' libraries), as armgen runs them; the
kernels are compiled at -O0 here (only their sizes are under test). Times are benchmarks/bench_scaling.py's.
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from urdf_chains import random_urdf

UNIT_LIMIT = 300_000      # bytes of C per translation unit
FUNCTION_LIMIT = 150_000  # bytes of C per C function
_START = re.compile(r"^(?:static |CASADI_SYMBOL_EXPORT )?(?:int|void|casadi_real|const casadi_int\*) \*?\w+\(",
                    re.M)


def unit_c(functions) -> str:
    """The C of one translation unit holding ``functions`` (the project's code generator options)."""
    from armgen.derive.codegen.folder import CODEGEN_OPTIONS
    with tempfile.TemporaryDirectory() as d:
        cg = ca.CodeGenerator("unit.c", {**CODEGEN_OPTIONS, "with_header": False})
        for f in functions:
            cg.add(f)
        cg.generate(d + os.sep)
        return (Path(d) / "unit.c").read_text()


def largest_function(c: str) -> int:
    """Bytes of the longest stretch of C from one function definition to the next."""
    starts = [m.start() for m in _START.finditer(c)] + [len(c)]
    return max(b - a for a, b in zip(starts, starts[1:]))


def assert_small(label: str, c: str) -> None:
    assert len(c) <= UNIT_LIMIT, f"{label}: {len(c)} bytes of C in one translation unit"
    assert largest_function(c) <= FUNCTION_LIMIT, f"{label}: a C function of {largest_function(c)} bytes"


STUDY = """
name = "{name}"
plant = "{plant}"
model = "{model}"
schemes = ["nominal", "uncompensated", "fbc", "ffc"]
[trajectory]
period = 6.283185307179586
offset = {offset}
joints = [{joints}]
[gains]
Kp = 100.0
Kv = 20.0
[design]
Q = 100.0
R = 0.5
epsilon = 80.0
lambda = 1.0
L = 1e7
[fuzzy]
inputs = [{inputs}]
centres = [-0.5, 0.0, 0.5]
sigma = 0.2124
[simulation]
periods = 1
dt = 0.01
"""


def write_study(folder: Path, name: str, plant: str, model: str, offset, rules_inputs: int) -> Path:
    n = len(offset)
    joints = ", ".join('[ { amplitude = 0.3, omega = 1.0, kind = "sin" } ]' for _ in range(n))
    inputs = ", ".join(f'"dq{j + 1}"' for j in range(rules_inputs))
    path = folder / f"{name}.toml"
    path.write_text(STUDY.format(name=name, plant=plant, model=model, offset=list(map(float, offset)), joints=joints,
                                 inputs=inputs), encoding="utf-8")
    return path


@pytest.fixture
def fast_kernels(monkeypatch, tmp_path):
    monkeypatch.setenv("ARMGEN_CFLAGS", "-O0")
    monkeypatch.setenv("ARMGEN_CACHE", str(tmp_path / "cache"))
    yield


def check_study(study, schemes=("uncompensated", "ffc"), sampled=True) -> dict:
    from armgen.derive.control.closed_loop import build_closed_loop
    from armgen.runtime.kernel_library import KernelProvider, kernel_sources
    from armgen.runtime.sampled.law import discrete_law
    from armgen.runtime.sampled.plant_step import plant_dynamics, radau_step
    from armgen.derive.mechanics.kernels import robot_kernels
    sizes = {}
    for robot in (study.plant, study.model):
        for name, data in kernel_sources(robot_kernels(robot)).items():
            assert_small(name, data.decode())
            sizes[name] = len(data)
    kernels = KernelProvider(verbose=False)
    for scheme in schemes:
        cl = build_closed_loop(study, scheme, kernels=kernels)
        c = unit_c(cl.functions())
        assert_small(cl.name, c)
        sizes[cl.name] = len(c)
        if sampled:
            law = discrete_law(study, scheme, kernels)
            assert_small(law.name(), unit_c([law]))
            sizes[law.name()] = len(unit_c([law]))
    if sampled:
        step = radau_step(study, "uncompensated", 1, kernels)
        sizes[step.name()] = len(unit_c([step]))
        assert_small(step.name(), unit_c([step]))
        f, jac = plant_dynamics(study, "uncompensated", kernels)
        assert_small(f.name(), unit_c([f, jac]))
    return sizes


def test_the_panda_loops_are_small(fast_kernels):
    from armgen.derive.study import load_study
    sizes = check_study(load_study("panda"))
    # the loops call the kernels instead of holding them: far below the 2.3 MB of the expanded plant
    assert max(v for k, v in sizes.items() if k.startswith("panda_") and "kernel" not in k and "_p.c" not in k) < 150_000


def test_a_7_joint_urdf_chain_with_729_rules_is_small(fast_kernels, tmp_path):
    from armgen.derive.study import load_study
    urdf = tmp_path / "chain7.urdf"
    urdf.write_text(random_urdf(7, 7), encoding="utf-8")
    from armgen.derive.mechanics.robot import load_robot
    robot = load_robot(str(urdf))
    assert robot.n == 7
    study = load_study(str(write_study(tmp_path, "chain", str(urdf), str(urdf), np.zeros(7), 6)))
    assert study.fuzzy.rules == 729
    sizes = check_study(study, schemes=("fbc",))
    assert {"chain_fbc", "chain_fbc_discrete", "urdf_chain_7_radau1"} <= set(sizes)


def test_the_xarm7_loops_are_small(fast_kernels, tmp_path):
    """The xArm7 of example-robot-data (a URDF armgen ships no wrapper for; benchmarks/robots/xarm7.toml), 81 rules:
    its kernels and every continuous and sampled unit."""
    from armgen.derive.study import load_study
    xarm7 = Path(__file__).resolve().parent.parent / "benchmarks" / "robots" / "xarm7.toml"
    offset = [0.0, 0.3, 0.0, 1.0, 0.0, 0.7, 0.0]   # inside the xArm7's joint limits by more than the 0.3 rad swing
    study = load_study(str(write_study(tmp_path, "xarm", str(xarm7), str(xarm7), offset, 4)))
    assert study.n == 7 and study.fuzzy.rules == 81
    sizes = check_study(study)
    assert {"xarm7_mass_p.c", "xarm7_idyn_p.c", "xarm7_idyn_d0_p.c", "xarm7_idyn_d1_p.c"} <= set(sizes)  # one file each


def test_largest_function_finds_the_longest_definition():
    c = "int a(void) {\n" + "x;\n" * 10 + "}\nstatic int casadi_f0(int y) {\n" + "y;\n" * 100 + "}\n"
    assert largest_function(c) == len("static int casadi_f0(int y) {\n") + 300 + len("}\n")


def test_a_build_of_over_100_kb_of_c_is_announced_at_info_even_when_quiet(caplog, tmp_path, monkeypatch):
    import logging
    from armgen.runtime.compiled import load_compiled
    monkeypatch.setenv("ARMGEN_CFLAGS", "-O0")
    monkeypatch.setenv("ARMGEN_CACHE", str(tmp_path / "cache"))
    x = ca.SX.sym("x")
    big = ca.Function("big_sum", [x], [sum(ca.sin(k * x + 1.0 / k) for k in range(1, 4001))])
    small = ca.Function("small_sum", [x], [ca.sin(x)])
    caplog.set_level(logging.INFO, logger="armgen")
    f = load_compiled([big], "big_sum", verbose=False)["big_sum"]
    load_compiled([small], "small_sum", verbose=False)
    said = [r for r in caplog.records if r.levelno == logging.INFO and r.name == "armgen"]
    assert len(said) == 1 and re.match(r"compiling big_sum: \d+ KB of C", said[0].getMessage()), said
    assert int(re.search(r"(\d+) KB", said[0].getMessage()).group(1)) > 100
    assert float(f(0.5)) == pytest.approx(float(big(0.5)))
    caplog.clear()
    load_compiled([big], "big_sum", verbose=False)      # cached: nothing to announce
    assert not [r for r in caplog.records if r.levelno == logging.INFO]


def test_one_kernel_library_per_robot_and_the_nominal_plant_is_the_model_without_friction(tmp_path, monkeypatch):
    """A study whose model has friction: nominal, uncompensated and ffc loops compile the robot's kernels once (the
    nominal plant is the model with viscous and Coulomb friction zeroed in p), and the nominal plant's dynamics are
    those of the friction-free robot (its own twelve functions, derived separately)."""
    import armgen
    from armgen.derive.control.closed_loop import build_closed_loop, parameter_layout
    from armgen.derive.mechanics.dynamics import build_functions
    from armgen.runtime.study_run import loop_functions
    monkeypatch.setenv("ARMGEN_CFLAGS", "-O0")
    monkeypatch.setenv("ARMGEN_CACHE", str(tmp_path / "cache"))
    study = armgen.load_study("paper").replace({"model": "two_link_paper"}).spec
    assert any(l.viscous for l in study.model.links)
    for scheme in ("nominal", "uncompensated", "ffc"):
        loop_functions(study, scheme, quiet=True)
    entries = sorted(p.name.split("-")[0] for p in (tmp_path / "cache").iterdir() if "_kernels-" in p.name)
    assert len(entries) == 1 and entries[0].startswith("two_link_paper_"), entries

    cl = build_closed_loop(study, "nominal")
    layout, p = parameter_layout(study, "nominal")
    free = build_functions(study.model.without_friction())["fdyn"]
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, dq = rng.uniform(-2, 2, 2), rng.uniform(-3, 3, 2)
        x = np.concatenate([q, dq])
        tau = np.array(cl.out(0.7, x, p)[0]).ravel()
        ddq = np.array(cl.rhs(0.7, x, p)).ravel()[2:]
        assert np.allclose(ddq, np.array(free(q, dq, tau)).ravel(), rtol=1e-10, atol=1e-10)


def test_an_edited_kernel_object_is_rebuilt_before_a_loop_links_it(tmp_path, monkeypatch, caplog):
    import logging
    from armgen.derive.mechanics.robot import load_robot
    from armgen.runtime.kernel_library import compiled_kernels
    monkeypatch.setenv("ARMGEN_CFLAGS", "-O0")
    monkeypatch.setenv("ARMGEN_CACHE", str(tmp_path / "cache"))
    robot = load_robot("two_link_paper")
    first = compiled_kernels(robot, verbose=False)
    good = first.objects[0].read_bytes()
    first.objects[0].write_bytes(good[:-16] + b"\0" * 16)      # a corrupted object in the cache
    caplog.set_level(logging.WARNING, logger="armgen")
    again = compiled_kernels(robot, verbose=False)
    assert again.objects[0].read_bytes() == good
    assert any("does not match its record" in r.getMessage() for r in caplog.records)


def test_a_kernel_object_others_may_write_is_refused_by_name(tmp_path, monkeypatch):
    from armgen.derive.errors import BuildError
    from armgen.derive.mechanics.robot import load_robot
    from armgen.runtime.kernel_library import compiled_kernels
    monkeypatch.setenv("ARMGEN_CFLAGS", "-O0")
    monkeypatch.setenv("ARMGEN_CACHE", str(tmp_path / "cache"))
    robot = load_robot("two_link_paper")
    obj = compiled_kernels(robot, verbose=False).objects[0]
    obj.chmod(0o666)
    with pytest.raises(BuildError, match=f"{obj.name} is writable by group and others .*chmod go-w"):
        compiled_kernels(robot, verbose=False)
