"""Motions beyond sinusoids (derive/motions.py, motion_fields.py, motion_data.py; docs/motions.md): trajectories
from tables of samples and from waypoints, torque steps, band-limited noise and torque tables, and the checks on
them. References are independent: closed forms of the splines' end conditions, the paper's sinusoid study run in
the same test, the plant's own statics."""

import copy
import math
import subprocess
import sys
import tomllib

import casadi as ca
import numpy as np
import pytest

import armgen
from armgen.derive import motions as mo
from armgen.derive.errors import InputError
from armgen.derive.study import shipped_study_path, study_from_dict

PAPER = tomllib.loads(shipped_study_path("paper").read_text())
PERIOD = 2 * math.pi


def write_csv(path, names, rows):
    with open(path, "w") as f:
        f.write(",".join(names) + "\n")
        for r in rows:
            f.write(",".join(repr(float(x)) for x in r) + "\n")
    return path


def paper_table(path, study, T, h=1e-3):
    """The paper study's desired motion sampled every h s to T, 17 significant digits, with dq_d and ddq_d."""
    t = np.round(np.arange(0.0, T + h / 2, h), 12)
    v = study.trajectory.values(t)
    names = ["t"] + [f"{c}{j}" for c in ("q_d", "dq_d", "ddq_d") for j in (1, 2)]
    return write_csv(path, names, np.column_stack([t, v[0].T, v[1].T, v[2].T]))


def with_trajectory(data, trajectory, **tables):
    d = copy.deepcopy(data)
    d["trajectory"] = trajectory
    d.update(tables)
    return d


# ------------------------------------------------------------------------------------------- the spline forms
def test_quintic_hermite_meets_its_end_conditions_and_is_exact_for_a_quintic():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.01, 0.1, 40)) - 0.01
    t[0] = 0.0
    c = rng.normal(size=(6, 2))                               # one quintic per joint over the whole range
    P = np.array([sum(c[i] * t[k] ** i for i in range(6)) for k in range(len(t))])
    dP = np.array([sum(i * c[i] * t[k] ** (i - 1) for i in range(1, 6)) for k in range(len(t))])
    ddP = np.array([sum(i * (i - 1) * c[i] * t[k] ** (i - 2) for i in range(2, 6)) for k in range(len(t))])
    pw = mo.hermite_quintic(t, P, dP, ddP)
    at = pw.values(t)
    assert np.allclose(at[0].T, P, rtol=0, atol=1e-12) and np.allclose(at[1].T, dP, rtol=0, atol=1e-10)
    assert np.allclose(at[2].T, ddP, rtol=0, atol=1e-8)
    mid = (t[:-1] + t[1:]) / 2                                  # between the knots too: a quintic is reproduced
    exact = sum(np.outer(mid ** i, c[i]) for i in range(6))
    assert np.allclose(pw.values(mid)[0].T, exact, rtol=0, atol=1e-9)


def test_casadi_and_numpy_evaluations_agree_on_every_block_of_a_windowed_table():
    t = np.linspace(0.0, 10.0, 3001)
    q = np.c_[np.sin(t), np.cos(2 * t), t ** 2 / 50]
    pw = mo.hermite_quintic(t, q, np.c_[np.cos(t), -2 * np.sin(2 * t), t / 25],
                            np.c_[-np.sin(t), -4 * np.cos(2 * t), np.full_like(t, 1 / 25)])
    assert pw.windowed and pw.data.size <= mo.MAX_BLOCK
    T, D = ca.MX.sym("t"), ca.MX.sym("d", pw.data.size)
    f = ca.Function("f", [T, D], [ca.horzcat(*pw.expressions(T, D))])
    edges = (0.0,) + pw.window_edges(10.0) + (10.0,)
    for a, b in zip(edges[:-1], edges[1:]):
        block = pw.window(a, b)
        for x in np.linspace(a, b, 7):
            assert np.allclose(np.array(f(x, block)).T, pw.values(x)[:, :, 0], rtol=1e-13, atol=1e-13)


def test_smoothing_spline_halves_a_sinusoid_at_its_cut_off():
    t = np.arange(0.0, 20.0, 1e-3)
    for f in (1.0, 4.0):
        y = np.sin(2 * math.pi * f * t)[:, None]
        sm = mo.smoothing_cubic(t, y, cutoff=f)
        mid = slice(len(t) // 4, 3 * len(t) // 4)
        assert abs(np.std(sm.values(t)[0][0][mid]) / np.std(y[mid, 0]) - 0.5) < 1e-3


def test_waypoints_are_reached_at_rest_and_limits_give_the_shortest_times():
    P = np.array([[0.0, 0.0], [1.0, -0.5], [0.2, 0.3]])
    v, a = np.array([1.0, 2.0]), np.array([2.0, 3.0])
    T = mo.quintic_durations(P, v, a)
    times = np.r_[0.0, np.cumsum(T)]
    qw = mo.quintic_waypoints(times, P)
    at = qw.values(times)
    assert np.allclose(at[0].T, P, rtol=0, atol=1e-12) and np.abs(at[1:]).max() <= 1e-12
    fine = qw.values(np.linspace(0, times[-1], 200001))
    peak_v, peak_a = np.abs(fine[1]).max(axis=1), np.abs(fine[2]).max(axis=1)
    assert np.all(peak_v <= v * (1 + 1e-9)) and np.all(peak_a <= a * (1 + 1e-6))
    assert np.any(np.isclose(peak_v, v, rtol=1e-4)) or np.any(np.isclose(peak_a, a, rtol=1e-4))  # one is tight
    Tt, tb = mo.trapezoidal_durations(P, v, a)
    tr = mo.trapezoidal_waypoints(np.r_[0.0, np.cumsum(Tt)], P, tb)
    fine = tr.values(np.linspace(0, Tt.sum(), 200001))
    assert np.all(np.abs(fine[1]).max(axis=1) <= v * (1 + 1e-9)) and np.all(np.abs(fine[2]).max(axis=1) <= a * (1 + 1e-9))
    assert np.allclose(tr.values(np.r_[0.0, np.cumsum(Tt)])[0].T, P, atol=1e-12)
    assert len(tr.breakpoints) >= 4     # the acceleration jumps: CVODES restarts there


def test_noise_is_seeded_band_limited_and_has_its_rms():
    a = mo.band_limited_noise([1.0, 2.0], 5.0, 7, 2, 64)
    b = mo.band_limited_noise([1.0, 2.0], 5.0, 7, 2, 64)
    assert a == b and a != mo.band_limited_noise([1.0, 2.0], 5.0, 8, 2, 64)
    assert max(s.omega for s in a.joints[0]) == pytest.approx(2 * math.pi * 5.0)
    t = np.arange(0.0, 64 / 5.0 * 5, 1e-3)
    rms = np.sqrt((a.values(t)[0] ** 2).mean(axis=1))
    assert np.allclose(rms, [1.0, 2.0], rtol=0.02)


# ---------------------------------------------------------------------------------------------- study level
def test_waypoint_study_on_the_ur5_is_at_each_waypoint_at_rest():
    s = armgen.load_study("ur5_pick_place").spec
    data = tomllib.loads(shipped_study_path("ur5_pick_place").read_text())["trajectory"]
    v = s.trajectory.values(data["times"])
    assert np.allclose(v[0].T, data["waypoints"], rtol=0, atol=1e-12) and np.abs(v[1:]).max() <= 1e-12
    assert not s.periodic and s.horizon == data["times"][-1] and s.window == (0.0, data["times"][-1])
    assert np.allclose(s.q0, data["waypoints"][0]) and np.all(s.dq0 == 0.0)    # q(0), dq(0) on the motion


@pytest.fixture(scope="module")
def pick_place_ffc():
    """``armgen.load_study("ur5_pick_place").simulate("ffc")``, run once for the tests of this module."""
    return armgen.load_study("ur5_pick_place").simulate("ffc")


@pytest.mark.slow
def test_ffc_reaches_every_waypoint_of_the_pick_and_place_within_a_milliradian(pick_place_ffc):
    times = tomllib.loads(shipped_study_path("ur5_pick_place").read_text())["trajectory"]["times"]
    sim = pick_place_ffc
    idx = [int(np.argmin(np.abs(sim.t - t))) for t in times]
    assert np.allclose(sim.t[idx], times, atol=1e-9)
    assert np.abs(sim.q[idx] - sim.q_d[idx]).max() <= 1e-3


def test_a_torque_step_moves_the_uncompensated_torque_by_the_step(tmp_path):
    """An arm held at a pose (a waypoint motion that does not move), a step d0 on joint 1 of the UR5 (a vertical
    axis: gravity does not depend on q1; plant = model, without the payload's friction, which would hold part of
    the step while the joint creeps): the computed torque settles to its value before the step + d0."""
    base = armgen.load_study("ur5")
    pose = [0.0, -1.0, 1.2, -1.5, -1.5708, 0.0]
    d0 = 5.0
    st = base.replace({"trajectory": {"waypoints": [pose, pose], "times": [0.0, 4.0]}, "schemes": ["uncompensated"],
                       "disturbance": {"joints": [[] for _ in range(6)], "steps": [{"time": 1.0, "size": [d0, 0, 0, 0, 0, 0]}]},
                       "initial": {"q0": pose, "dq0": [0.0] * 6}, "simulation.horizon": 4.0, "plant": "ur5"})
    assert st.spec.disturbance.breakpoints == (1.0,)
    sim = st.simulate("uncompensated")
    before = sim.tau[np.argmin(np.abs(sim.t - 0.99)), 0]
    after = sim.tau[-1, 0]
    assert abs((after - before) - d0) <= 0.01 * d0


def test_a_waypoint_past_a_limit_warns_and_strict_refuses(tmp_path, capsys):
    from armgen.runtime.cli import main
    raw = tomllib.loads(shipped_study_path("ur5_pick_place").read_text())
    raw["trajectory"]["waypoints"][2][2] = 3.3            # the elbow is limited to ±π
    study_file = write_study(tmp_path, raw)
    moved = armgen.load_study(study_file)
    warning = [w for w in moved.spec.warnings if "upper limit" in w]
    assert len(warning) == 1 and "joint 3" in warning[0] and "t = 2.5" in warning[0] and "3.3" in warning[0]
    assert main(["check", str(study_file)]) == 0
    assert main(["check", "--strict", str(study_file)]) == 2
    assert "joint 3" in capsys.readouterr().err


def write_study(tmp_path, raw, name="study.toml"):
    """``raw`` as a study file in ``tmp_path``, its robots by absolute path (they are shipped beside the study)."""
    from armgen.derive.mechanics.locate import resolve_robot
    from armgen.runtime.sweep.study_writer import to_toml
    base = shipped_study_path("paper").parent
    raw = dict(raw, plant=str(resolve_robot(raw["plant"], base)), model=str(resolve_robot(raw["model"], base)))
    path = tmp_path / name
    path.write_text(to_toml(raw))
    return path


# --------------------------------------------------------------------------------------------- bad tables
BAD_TABLES = {
    "t goes back": ("t,q_d1,q_d2\n0,0,0\n0.1,0,0\n0.05,0,0\n0.2,0,0\n", "row 4", "'t'"),
    "a NaN": ("t,q_d1,q_d2\n0,0,0\n0.1,nan,0\n0.2,0,0\n0.3,0,0\n", "row 3", "'q_d1'"),
    "a missing column": ("t,q_d1\n0,0\n0.1,0\n0.2,0\n0.3,0\n", "", "'q_d2'"),
    "a short row": ("t,q_d1,q_d2\n0,0,0\n0.1,0\n0.2,0,0\n0.3,0,0\n", "row 3", ""),
    "three samples": ("t,q_d1,q_d2\n0,0,0\n0.1,0,0\n0.2,0,0\n", "3 samples", ""),
    "not a number": ("t,q_d1,q_d2\n0,0,0\n0.1,x,0\n0.2,0,0\n0.3,0,0\n", "row 3", "'q_d1'"),
    "t not from 0": ("t,q_d1,q_d2\n0.5,0,0\n0.6,0,0\n0.7,0,0\n0.8,0,0\n", "row 2", "'t'"),
}


@pytest.mark.parametrize("case", sorted(BAD_TABLES))
def test_a_bad_table_is_one_error_naming_the_file_the_row_and_the_column(tmp_path, case):
    text, row, column = BAD_TABLES[case]
    (tmp_path / "motion.csv").write_text(text)
    data = with_trajectory(PAPER, {"file": "motion.csv"})
    with pytest.raises(InputError) as err:
        study_from_dict(data, source=str(tmp_path / "s.toml"), base=tmp_path)
    msg = str(err.value)
    assert "motion.csv" in msg and row in msg and column in msg and "\n" not in msg


def test_a_table_over_the_size_limit_is_refused_before_it_is_read(tmp_path):
    from armgen.derive.files import DATA_LIMIT
    big = tmp_path / "motion.csv"
    with open(big, "wb") as f:
        f.truncate(DATA_LIMIT + 1)
    with pytest.raises(InputError) as err:
        study_from_dict(with_trajectory(PAPER, {"file": "motion.csv"}), source=str(tmp_path / "s.toml"),
                        base=tmp_path)
    assert "motion.csv" in str(err.value) and "MB" in str(err.value) or "bytes" in str(err.value)


def test_the_cli_says_one_line_and_exits_2_for_a_bad_table(tmp_path):
    raw = copy.deepcopy(PAPER)
    raw["trajectory"] = {"file": "motion.csv", "period": PERIOD}
    (tmp_path / "motion.csv").write_text("t,q_d1,q_d2\n0,0,0\n0.1,0,0\n0.05,0,0\n0.2,0,0\n")
    path = write_study(tmp_path, raw)
    r = subprocess.run([sys.executable, "-m", "armgen.runtime.cli", "check", str(path)], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "motion.csv" in r.stderr and "row 4" in r.stderr and "'t'" in r.stderr


def test_a_horizon_past_the_data_is_refused(tmp_path):
    paper = armgen.load_study("paper").spec
    paper_table(tmp_path / "m.csv", paper, 2 * PERIOD)
    data = with_trajectory(PAPER, {"file": "m.csv", "period": PERIOD})
    data["simulation"] = {"periods": 3}
    with pytest.raises(InputError) as err:
        study_from_dict(data, source=str(tmp_path / "s.toml"), base=tmp_path)
    assert err.value.field == "simulation.periods" and "past the end" in str(err.value)


def test_tables_through_the_api_as_arrays_and_dataframes_equal_the_file(tmp_path):
    import pandas as pd
    paper = armgen.load_study("paper")
    path = paper_table(tmp_path / "m.csv", paper.spec, 3.0, h=1e-2)
    rows = np.loadtxt(path, delimiter=",", skiprows=1)
    frame = pd.read_csv(path)
    data = with_trajectory(PAPER, {"file": "m.csv"})
    data["simulation"] = {"horizon": 3.0}
    from_file = study_from_dict(data, source=str(tmp_path / "s.toml"), base=tmp_path)
    for value in (rows, frame):
        st = paper.replace({"trajectory": {"file": value}, "simulation.horizon": 3.0})
        assert st.spec.trajectory == from_file.trajectory
    only_q = paper.replace({"trajectory": {"file": rows[:, :3]}, "simulation.horizon": 3.0})
    assert "smoothing" in only_q.describe()


def test_the_same_length_of_a_different_table_generates_the_same_c(tmp_path):
    """The data are not C literals: two tables of different numbers and lengths (both longer than one block) give
    byte-identical closed-loop C, so a new table rebuilds nothing."""
    from armgen.derive.control.closed_loop import build_closed_loop
    paper = armgen.load_study("paper")
    texts = []
    for k, (T, h) in enumerate(((PERIOD, 1e-3), (1.5 * PERIOD, 2e-3))):
        path = paper_table(tmp_path / f"m{k}.csv", paper.spec, T, h)
        st = paper.replace({"trajectory": {"file": str(path), "period": PERIOD / 4}, "simulation.periods": 2}).spec
        assert st.trajectory.windowed
        cl = build_closed_loop(st, "uncompensated")
        gen = ca.CodeGenerator("loop.c")
        gen.add(cl.rhs)
        texts.append(gen.dump())
    assert texts[0] == texts[1]
    assert len(texts[0]) < 300_000


# ------------------------------------------------------------------------------- the paper's study from a table
def paper_from_table(tmp_path, name):
    """The shipped study ``name`` with its sinusoids replaced by a table of them every 1 ms over its horizon."""
    st = armgen.load_study(name)
    raw = tomllib.loads(shipped_study_path(name).read_text())
    paper_table(tmp_path / "motion.csv", st.spec, st.spec.horizon)
    raw["trajectory"] = {"file": "motion.csv", "period": st.spec.period}
    return st, armgen.load_study(write_study(tmp_path, raw))


def metrics_of(table):
    """{scheme: {"Ep": [...], "Ev": [...]}} of an ``armgen.table1`` result."""
    return {s: {m: list(getattr(sim.metrics, m)) for m in ("Ep", "Ev")} for s, sim in table.simulations.items()}


def compare_tables(reference, from_table):
    """``reference`` ({scheme: {"Ep", "Ev"}}, as :func:`metrics_of` or table1.json's "schemes") against the
    table1 of the table: nominal to 1e-12 absolute, every other scheme to 1e-4 relative."""
    assert reference
    for s, ref in reference.items():
        got = from_table.simulations[s]
        for m in ("Ep", "Ev"):
            a, b = np.asarray(ref[m]), np.asarray(getattr(got.metrics, m))
            if s == "nominal":
                assert np.abs(a - b).max() <= 1e-12, (s, m, a, b)
            else:
                assert np.abs(b / a - 1).max() <= 1e-4, (s, m, a, b)


@pytest.mark.slow
def test_a_table_of_the_papers_sinusoids_gives_the_papers_table1(tmp_path, paper_table1):
    """The paper's Table 1 (``armgen table1`` of the shipped study, run once a session: tests/conftest.py) and
    the Table 1 of the same study whose sinusoids are a table of samples."""
    sines, table = paper_from_table(tmp_path, "paper")
    assert table.spec.trajectory.windowed and table.spec.window == sines.spec.window
    reference = paper_table1[1]["schemes"]
    assert sorted(reference) == sorted(sines.spec.schemes)
    compare_tables(reference, armgen.table1(table))


@pytest.mark.slow
def test_a_table_of_the_papers_sinusoids_gives_the_papers_sampled_table1(tmp_path):
    sines, table = paper_from_table(tmp_path, "paper_1khz")
    horizon = 2 * sines.spec.period
    compare_tables(metrics_of(armgen.table1(sines, horizon=horizon)), armgen.table1(table, horizon=horizon))


# ----------------------------------------------------------------------------------------- the export's table
@pytest.mark.slow
def test_the_exported_example_reads_its_motion_table_and_reproduces_armgens_run(tmp_path, pick_place_ffc):
    from export_support import run, tool
    out = tmp_path / "exp"
    outcome = armgen.export("ffc", out, study="ur5_pick_place")
    assert outcome.verification.status == "verified"
    rows = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    st = armgen.load_study("ur5_pick_place").spec
    assert rows.shape == (7001, 1 + 4 * 6) and np.allclose(rows[:, 0], np.arange(7001) * 1e-3, atol=1e-12)
    assert np.array_equal(rows[:, 1:7], st.trajectory.values(rows[:, 0])[0].T)     # armgen's own evaluation
    run([tool("make"), "-C", out, "-s", "example"])
    r = run([out / "example"], cwd=out)
    rms = np.array([float(line.split("rms e = ")[1].split(" ")[0]) for line in r.stdout.splitlines()
                    if "rms e" in line])
    sim = pick_place_ffc
    assert np.allclose(rms, np.sqrt(sim.metrics.Ep), rtol=0.02)
    past = subprocess.run([out / "example", "7.5"], cwd=out, capture_output=True, text=True)
    assert past.returncode == 2 and "past the end" in past.stderr
    lines = (out / "trajectory.csv").read_text().splitlines()
    lines[11] = lines[11].replace(",", ",x", 1)
    (out / "trajectory.csv").write_text("\n".join(lines) + "\n")
    bad = subprocess.run([out / "example"], cwd=out, capture_output=True, text=True)
    assert bad.returncode == 2 and "line 12" in bad.stderr and "column 2" in bad.stderr


@pytest.mark.slow
def test_a_long_table_on_seven_joints_keeps_the_generated_units_small_and_unchanged(tmp_path):
    """10⁵ samples × 7 joints (the Panda): the generated folder's C units stay within 300 KB each, and a table of
    10³ samples gives byte-identical units (the manifests differ: they hash the data)."""
    panda = armgen.load_study("panda")
    folders = []
    for k, count in enumerate((100_000, 1_000)):
        t = np.linspace(0.0, 10.0, count)
        q = panda.spec.trajectory.values(t)[0].T
        st = panda.replace({"trajectory": {"file": np.column_stack([t, q]), "cutoff": 2.0},
                            "schemes": ["uncompensated"], "simulation.horizon": 10.0})
        out = tmp_path / f"g{k}"
        armgen.generate(study=st, out=out)
        folders.append(out)
    units = sorted(p.name for p in folders[0].glob("*.c"))
    assert units and units == sorted(p.name for p in folders[1].glob("*.c"))
    for name in units:
        a, b = ((f / name).read_bytes() for f in folders)
        assert len(a) <= 300_000 and a == b, name
    import json
    motions = [json.loads((f / "manifest.json").read_text())["metadata"]["motions"]["trajectory"] for f in folders]
    assert motions[0]["sha256"] != motions[1]["sha256"] and motions[0]["segments"] == 99_999
