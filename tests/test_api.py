"""The Python API (``import armgen``): its public surface, results equal to the CLI's, what-ifs, bad input."""

import json
import subprocess
import sys

import numpy as np
import pytest

import armgen
from armgen.runtime.cli import main

# the public surface: a name may be added, none may disappear
SURFACE = {"__version__", "load_robot", "load_study", "Robot", "Study", "Simulation", "Metrics", "table1", "Table1",
           "generate", "check", "sweep", "SweepReport",
           "SCHEMES", "CONTROLLERS", "ArmgenError", "InputError", "IntegrationError", "BuildError"}


def test_public_surface_keeps_every_name():
    assert SURFACE <= set(armgen.__all__), SURFACE - set(armgen.__all__)
    for name in armgen.__all__:
        assert getattr(armgen, name) is not None, name
    with pytest.raises(AttributeError):
        armgen.not_a_name  # noqa: B018


def test_import_loads_no_heavy_package():
    code = ("import sys, armgen; print([m for m in ('casadi', 'sympy', 'scipy', 'matplotlib', 'distributed', "
            "'pandas') if m in sys.modules])")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "[]"


def test_command_line_parser_loads_no_heavy_package():
    # every command builds the whole parser before it runs: a subcommand's options (identify's default cut-off)
    # must not import its machinery (SciPy: half a second of every warm `armgen table1`)
    code = ("import sys; from armgen.runtime import cli; cli.build_parser(); "
            "print([m for m in ('sympy', 'scipy', 'matplotlib', 'distributed', 'pandas') if m in sys.modules])")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "[]"


# ------------------------------------------------------------------------------------------------ robots
def eq31(q, dq, m1=1.0, r1=1.0, m2=1.5, r2=0.8, g=9.81):
    """Paper eq. 31 (gravity erratum applied), written out here independently."""
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    D = np.array([[(m1 + m2) * r1**2 + m2 * r2**2 + 2 * m2 * r1 * r2 * c2, m2 * r2**2 + m2 * r1 * r2 * c2],
                  [m2 * r2**2 + m2 * r1 * r2 * c2, m2 * r2**2]])
    h = m2 * r1 * r2 * s2
    C = np.array([[-h * dq[1], -h * (dq[0] + dq[1])], [h * dq[0], 0.0]])
    G = np.array([((m1 + m2) * r1 * np.cos(q[0]) + m2 * r2 * np.cos(q[0] + q[1])) * g, m2 * r2 * np.cos(q[0] + q[1]) * g])
    return D, C, G


@pytest.mark.parametrize("compiled", [False, True])
def test_robot_dynamics_on_numpy_arrays_equal_eq31(compiled, rng, tmp_path, monkeypatch):
    monkeypatch.setenv("ARMGEN_CACHE", str(tmp_path))
    robot = armgen.load_robot("two_link_paper", compiled=compiled)
    assert (robot.name, robot.n, robot.compiled) == ("two_link_paper", 2, compiled)
    for _ in range(20):
        q, dq, ddq = rng.uniform(-3, 3, 2), rng.uniform(-2, 2, 2), rng.uniform(-5, 5, 2)
        D, C, G = eq31(q, dq)
        F = 10 * dq + 80 * np.tanh(dq / 0.01)
        assert np.allclose(robot.mass(q), D, rtol=1e-12, atol=1e-12)
        assert np.allclose(robot.coriolis(q, dq), C, rtol=1e-12, atol=1e-12)
        assert np.allclose(robot.gravity(q), G, rtol=1e-12, atol=1e-12)
        assert np.allclose(robot.friction(dq), F, rtol=1e-12, atol=1e-12)
        tau = D @ ddq + C @ dq + G + F
        assert np.allclose(robot.idyn(q, dq, ddq), tau, rtol=1e-12, atol=1e-9)
        assert np.allclose(robot.fdyn(q, dq, tau), ddq, rtol=1e-9, atol=1e-9)
    Q = rng.uniform(-3, 3, (5, 2))
    assert robot.mass(Q).shape == (5, 2, 2) and np.allclose(robot.mass(Q)[3], eq31(Q[3], Q[3])[0])
    assert set(robot.functions) >= {"two_link_paper_mass", "two_link_paper_fdyn_p"}
    assert robot.parameters["link2.mass"] == 1.5


def test_robot_rejects_bad_input_by_name():
    robot = armgen.load_robot("two_link_paper")
    with pytest.raises(armgen.InputError, match="field 'q'.*shape"):
        robot.mass([0.0, 0.0, 0.0])
    with pytest.raises(armgen.InputError, match="field 'dq'"):
        robot.coriolis([0.0, 0.0], np.zeros((2, 3)))
    with pytest.raises(armgen.InputError, match="same number N"):
        robot.coriolis(np.zeros((3, 2)), np.zeros((4, 2)))
    with pytest.raises(armgen.InputError, match="not found"):
        armgen.load_robot("no_such_robot")
    with pytest.raises(armgen.InputError, match="field 'name_or_path'"):
        armgen.load_robot(42)


# ------------------------------------------------------------------------------------------------ studies
def test_replace_makes_a_changed_copy_and_leaves_the_original():
    study = armgen.load_study("paper")
    other = study.replace({"design.L": 1e6, "plant.link2.mass": 2.0, "gains.Kp": [90.0, 80.0],
                           "simulation.horizon": 20.0, "model.link1.mass": np.float64(0.6)})
    assert other.spec.L[0] == 1e6 and other.spec.plant.links[1].mass == 2.0
    assert list(other.spec.Kp) == [90.0, 80.0] and other.horizon == 20.0 and other.spec.model.links[0].mass == 0.6
    assert other.window == (20.0 - study.period, 20.0)
    # the changed plant really is another arm: D22 = m2 r2^2
    assert other.plant.mass([0.1, 0.2])[1, 1] == pytest.approx(2.0 * 0.8**2)
    assert study.spec.L[0] == 1e7 and study.spec.plant.links[1].mass == 1.5 and study.horizon == pytest.approx(40 * np.pi)
    assert list(study.spec.Kp) == [100.0, 100.0]
    # a second replace keeps the first one's robot change
    assert other.replace({"design.lambda": 0.5}).spec.plant.links[1].mass == 2.0


def test_replace_merges_a_table_key_by_key_and_records_every_dotted_key():
    study = armgen.load_study("paper")
    other = study.replace({"design": {"L": 1.0}, "gains": {"Kp": [90.0, 80.0]}})
    assert other.spec.L[0] == 1.0
    # the keys not given keep the file's values (Q 100, R 0.5, ε 80, Kv 50), not the schema's defaults
    assert other.spec.Q[0, 0] == 100.0 and other.spec.R[0, 0] == 0.5 and other.spec.epsilon == 80.0
    assert list(other.spec.Kp) == [90.0, 80.0] and list(other.spec.Kv) == [50.0, 50.0]
    assert other.changes == {"design.L": 1.0, "gains.Kp": [90.0, 80.0]}
    # nested tables flatten the same way, and later changes add to (or override) the recorded ones
    third = other.replace({"simulation": {"horizon": 20.0}, "design.L": 2.0})
    assert third.changes == {"gains.Kp": [90.0, 80.0], "simulation.horizon": 20.0, "design.L": 2.0}
    assert third.horizon == 20.0 and third.spec.dt == study.spec.dt and third.spec.rtol == study.spec.rtol
    # a list replaces the whole list
    assert list(study.replace({"fuzzy": {"centres": [-1.0, 1.0]}}).spec.fuzzy.centres) == [-1.0, 1.0]
    with pytest.raises(armgen.InputError, match="field 'design.L': is given twice"):
        study.replace({"design.L": 1.0, "design": {"L": 2.0}})
    with pytest.raises(armgen.InputError, match="field 'design.Q.x'.*not a table"):
        study.replace({"design": {"Q": {"x": 1.0}}})
    # robot parameters inside a table are robot parameters, and a new robot file drops them
    heavier = study.replace({"plant": {"link2": {"mass": 2.0}}})
    assert heavier.spec.plant.links[1].mass == 2.0 and heavier.changes == {"plant.link2.mass": 2.0}
    assert heavier.replace({"plant": "two_link_paper"}).changes == {"plant": "two_link_paper"}


def test_a_kind_key_replaces_its_whole_table(monkeypatch):
    from armgen.derive import study as schema
    data = {"trajectory": {"period": 2.0, "joints": [[]]}, "design": {"Q": 1.0, "R": 2.0}}
    merged = schema.merge_changes(data, {"trajectory": {"period": 3.0}, "design.R": 5.0})
    assert merged.data["trajectory"] == {"period": 3.0, "joints": [[]]} and merged.data["design"] == {"Q": 1.0, "R": 5.0}
    assert merged.dropped == () and data["trajectory"]["period"] == 2.0   # the input is left alone
    monkeypatch.setitem(schema.KIND_KEYS, "trajectory", frozenset({"file"}))  # e.g. a trajectory read from a file
    merged = schema.merge_changes(data, {"trajectory": {"file": "q.csv", "period": 3.0}})
    assert merged.data["trajectory"] == {"file": "q.csv", "period": 3.0}
    assert merged.dropped == ("trajectory.period", "trajectory.joints") and merged.data["design"] == data["design"]
    # exclusive keys: one quantity stated two ways
    merged = schema.merge_changes({"simulation": {"periods": 20, "dt": 0.01}}, {"simulation.horizon": 5.0})
    assert merged.data == {"simulation": {"horizon": 5.0, "dt": 0.01}} and merged.dropped == ("simulation.periods",)


@pytest.mark.parametrize("changes, words", [
    ({"design.LL": 1.0}, "field 'design.LL': unknown field"),
    ({"design.L": -1.0}, "field 'design.L': must be ≥ 0"),
    ({"design.epsilon": float("nan")}, "field 'design.epsilon': must be finite"),
    ({"gains.Kp": [1.0]}, "field 'gains.Kp': must be a number or a list of 2"),
    ({"plant.link3.mass": 1.0}, "field 'plant.link3.mass'.*numbered 1..2"),
    ({"plant.link1.colour": 1.0}, "field 'plant.link1.colour': unknown robot parameter"),
    ({"plant.link2.mass": -2.0}, "field 'plant.link2.mass': must be ≥ 0"),
    ({"schemes": ["ffc", "best"]}, "field 'schemes': unknown scheme 'best'"),
    ({"design.L.x": 1.0}, "field 'design.L.x'"),
    ({"": 1.0}, "field 'changes'"),
])
def test_replace_rejects_unknown_keys_and_bad_values_by_name(changes, words):
    study = armgen.load_study("paper")
    with pytest.raises(armgen.InputError, match=words):
        study.replace(changes)
    assert study.spec.L[0] == 1e7


def test_simulate_rejects_bad_arguments_by_name():
    study = armgen.load_study("paper")
    with pytest.raises(armgen.InputError, match="field 'scheme'"):
        study.simulate("best")
    with pytest.raises(armgen.InputError, match="field 'scheme'.*not one of the study's schemes"):
        study.replace({"schemes": ["ffc"]}).simulate("fbc")
    for bad in (float("nan"), 1.0, float("inf"), "40"):
        with pytest.raises(armgen.InputError, match="field 'horizon'"):
            study.simulate("ffc", horizon=bad)
    with pytest.raises(armgen.InputError, match="field 'jobs'"):
        armgen.table1(study, jobs=0)
    with pytest.raises(armgen.InputError, match="field 'study'"):
        armgen.table1(3.0)


# ------------------------------------------------------------------------------------------------ equal to the CLI
@pytest.fixture(scope="module")
def one_period(tmp_path_factory, paper_cache):
    """The CLI's table1 over one period, and the API's, sharing one build cache (the session's:
    tests/conftest.py)."""
    cache, out = paper_cache, tmp_path_factory.mktemp("cli")
    mp = pytest.MonkeyPatch()
    mp.setenv("ARMGEN_CACHE", str(cache))
    try:
        T = 2 * np.pi
        assert main(["table1", "--horizon", repr(T), "--out", str(out), "--quiet"]) == 0
        table = armgen.table1("paper", horizon=T)
        sim = armgen.load_study("paper").simulate("ffc", horizon=T)
    finally:
        mp.undo()
    return out, table, sim


def test_api_results_equal_the_clis(one_period):
    out, table, sim = one_period
    cli = json.loads((out / "table1.json").read_text())
    assert json.loads(table.to_json()) == cli
    for s in table.simulations:
        assert table.simulations[s].csv_text() == (out / f"{s}.csv").read_text(), s
    assert sim.csv_text() == (out / "ffc.csv").read_text()
    assert {**sim.metrics.as_dict(), "effort_share": [None, None]} == cli["schemes"]["ffc"]   # no effort limits


def test_table1_writes_the_comparison_of_its_schemes(one_period, tmp_path):
    """compare.png beside the CSVs (the CLI's: drawn by its figure child), and the API's into out= as well,
    the same bytes from the same runs; an API table without out= writes nothing."""
    out, table, _ = one_period
    assert table.compare_file is None
    again = armgen.table1("paper", horizon=2 * np.pi, out=tmp_path)
    assert again.compare_file == tmp_path / "compare.png" and again.compare_file in again.files
    assert (tmp_path / "compare.png").read_bytes() == (out / "compare.png").read_bytes()
    fig = armgen.compare(again)
    assert [t.get_text() for t in fig.legends[0].get_texts()] == list(again.simulations)


def test_table1_object_holds_arrays_ratios_and_the_papers_values(one_period):
    _, table, sim = one_period
    assert table.failed == {} and list(table.simulations) == ["nominal", "uncompensated", "fuzzy", "fbc", "ffc"]
    ep = table.Ep["ffc"]
    assert isinstance(ep, np.ndarray) and ep.shape == (2,)
    assert np.allclose(table.reductions["ffc"], table.Ep["uncompensated"] / ep)
    assert table.paper_reductions["ffc"] == pytest.approx([0.024389 / 0.00099324, 0.30657 / 0.0029166])
    assert "Table 1 (paper)" in table.format() and "E_p per period" in table.format()
    e = sim.q_d - sim.q
    assert np.array_equal(sim.e, e) and sim.t[1] - sim.t[0] == pytest.approx(0.01)
    w = (sim.t >= sim.window[0] - 0.005) & (sim.t <= sim.window[1] + 0.005)
    assert np.allclose(sim.metrics.Ep, np.mean(e[w] ** 2, axis=0), rtol=1e-14)


def test_to_pandas_is_indexed_by_time_with_quantity_joint_columns_and_units(one_period):
    pd = pytest.importorskip("pandas")
    out, _, sim = one_period
    df = sim.to_pandas()
    assert df.index.name == "t" and np.array_equal(df.index.to_numpy(), sim.t)
    assert df.columns.names == ["quantity", "joint"]
    assert list(df.columns.get_level_values(0).unique()) == ["q_d", "q", "dq_d", "dq", "e", "tau", "u", "theta_norm"]
    assert np.array_equal(df["q"][2].to_numpy(), sim.q[:, 1]) and np.array_equal(df[("tau", 1)].to_numpy(), sim.tau[:, 0])
    assert np.array_equal(df[("theta_norm", "")].to_numpy(), sim.theta_norm)
    csv = pd.read_csv(out / "ffc.csv")
    assert np.allclose(df["e"][2].to_numpy(), csv["e2"].to_numpy(), rtol=1e-9, atol=1e-12)
    units = df.attrs["units"]
    assert (units["t"], units["q"], units["dq"], units["tau"], units["u"]) == ("s", "rad", "rad/s", "N m", "rad/s^2")
    assert set(units) == {"t"} | set(df.columns.get_level_values(0)) and df.attrs["scheme"] == "ffc"


def test_to_pandas_flat_has_the_csvs_columns(one_period):
    pd = pytest.importorskip("pandas")
    out, table, sim = one_period
    df = sim.to_pandas(flat=True)
    csv = pd.read_csv(out / "ffc.csv")
    assert list(df.columns) == list(csv.columns)
    assert np.allclose(df.to_numpy(), csv.to_numpy(), rtol=1e-9, atol=1e-12)
    t1 = table.to_pandas()
    assert t1.loc["ffc", "Ep2"] == table.Ep["ffc"][1] and t1.loc["ffc", "reduction1"] == table.reductions["ffc"][0]


def test_plot_returns_the_figure_and_writes_it(one_period, tmp_path):
    _, _, sim = one_period
    fig = sim.plot(tmp_path / "ffc.png")
    panels = {ax.get_label(): ax for ax in fig.axes}   # per joint q, e, tau, u; theta: ffc adapts
    assert sorted(panels) == sorted([f"{x}{j}" for x in ("q", "e", "tau", "u") for j in (1, 2)] + ["theta"])
    assert (tmp_path / "ffc.png").read_bytes()[:4] == b"\x89PNG"
    assert np.array_equal(panels["q1"].get_lines()[1].get_xdata(), sim.t)  # one period: every sample drawn


def test_a_sampled_runs_plot_draws_every_controller_sample(tmp_path):
    """As the command line's figure: the torque row of a sampled run holds the controller's samples (1 kHz), not
    the 0.01 s output grid, which would hide a torque flipping every sample."""
    sim = armgen.load_study("paper").simulate("uncompensated", horizon=2 * np.pi, sample_time=1e-3)
    fig = sim.plot()
    panels = {ax.get_label(): ax for ax in fig.axes}
    torque = panels["tau1"].get_lines()[0].get_xdata()
    off_grid = np.abs(torque / 0.01 - np.round(torque / 0.01)) > 1e-6   # t_k between two output samples
    assert off_grid.sum() > len(sim.t) and "every controller sample" in panels["tau1"].get_title(loc="left")


def test_long_runs_are_drawn_decimated_keeping_every_extreme(rng):
    from armgen.runtime.figures import DRAWN_POINTS, decimate
    t = np.arange(12567) * 0.01
    y = np.sin(37.0 * t) + 1e-3 * rng.standard_normal(t.size)
    y[5003] = 4.0  # a one-sample spike
    td, yd = decimate(t, y)
    assert len(td) <= DRAWN_POINTS + 8 and np.all(np.diff(td) > 0)
    assert td[0] == t[0] and td[-1] == t[-1] and yd.max() == 4.0 and yd.min() == y.min()
    assert set(td) <= set(t)  # samples of the data, none invented
    short_t, short_y = decimate(t[:100], y[:100])
    assert np.array_equal(short_t, t[:100]) and np.array_equal(short_y, y[:100])


# ------------------------------------------------------------------------------------------------ generate, check, sweep
def test_check_loads_robots_studies_and_verifies_folders(tmp_path):
    assert isinstance(armgen.check("two_link_paper"), armgen.Robot)
    study = armgen.check("paper")  # a shipped study by name
    assert isinstance(study, armgen.Study) and study.name == "paper"
    assert "study paper" in study.describe() and "link 2" in armgen.check("two_link_paper").describe()
    gen = armgen.generate("two_link_paper", out=tmp_path / "g")
    assert "functions" in gen.summary() and str(tmp_path / "g") in gen.summary()
    assert "files match manifest.json" in armgen.check(tmp_path / "g").describe()
    (tmp_path / "g" / "two_link_paper.c").write_text("edited")
    with pytest.raises(armgen.InputError, match="two_link_paper.c"):
        armgen.check(tmp_path / "g")


def test_generate_a_replaced_study_records_its_changes(tmp_path):
    study = armgen.load_study("paper").replace({"design.L": 1e6})
    gen = armgen.generate(study=study, out=tmp_path / "p")
    assert gen.manifest["options"]["replaced"] == {"design.L": 1e6}
    values = dict(zip(gen.manifest["p_layouts"]["paper_ctrl"]["names"], gen.manifest["p_layouts"]["paper_ctrl"]["values"]))
    assert values["L[0]"] == 1e6


@pytest.mark.parametrize("call, words", [
    (lambda: armgen.generate(), "field 'robot'"),
    (lambda: armgen.generate("two_link_paper", study="paper"), "field 'robot'"),
    (lambda: armgen.check(3), "field 'name_or_path'"),
    (lambda: armgen.sweep("paper_design", workers=0), "field 'workers'"),
    (lambda: armgen.sweep("paper_design", timeout=float("nan")), "field 'timeout'"),
    (lambda: armgen.sweep("paper_design", scheduler="ucx://h:1"), "field 'scheduler'"),
    (lambda: armgen.export("pid", "x"), "field 'controller'"),
    (lambda: armgen.export("ffc", "x", sample_time="soon"), "field 'sample_time'"),
    (lambda: armgen.export("ffc", "x", sample_time=0.0, verify=False), "field 'sample_time'"),
    (lambda: armgen.export("ffc", "x", verify_horizon=-1.0), "field 'verify_horizon'"),
    (lambda: armgen.export("ffc", "x", study=3), "field 'study'"),
    (lambda: armgen.export("ffc", "x", precision="half", verify=False), "field 'precision'"),
    (lambda: armgen.table1("paper", sample_time=-1.0), "field 'sample_time'"),
    (lambda: armgen.table1("paper", sample_time=1e-3, continuous=True), "field 'sample_time'"),
    (lambda: armgen.table1("paper", plant_integrator="euler"), "field 'plant_integrator'"),
    (lambda: armgen.load_study("paper").simulate("ffc", precision="half"), "field 'precision'"),
    (lambda: armgen.load_study("paper").simulate("ffc", out=3), "field 'out'"),
    (lambda: armgen.table1("paper", out=3), "field 'out'"),
    (lambda: armgen.table1("paper", json=3), "field 'json'"),
    (lambda: armgen.export("ffc", None, verify=False), "field '--out'|field 'out'"),
    (lambda: armgen.export("ffc", "x", sample_time="0.001"), "field 'sample_time'"),
    (lambda: armgen.generate(3), "field 'robot'"),
    (lambda: armgen.generate(study=3.5), "field 'study'"),
    (lambda: armgen.sweep(3), "field 'sweep'"),
    (lambda: armgen.load_robot("two_link_paper").mass("abc"), "field 'q'"),
])
def test_task_functions_reject_bad_arguments_by_name(call, words):
    with pytest.raises(armgen.InputError, match=words):
        call()
