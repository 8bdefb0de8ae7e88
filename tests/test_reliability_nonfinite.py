"""Reliability matrix, part 3: NaN and inf into every public numeric function and the CLI's numbers.

Documented behaviour:

- The CasADi dynamics Functions (``build_functions(robot)[kind]``, with and without ``_p``) do not raise
  on NaN: every output entry that depends on a NaN input entry (the Jacobian's sparsity says which) is NaN,
  every other entry is what it is without the NaN. With ±inf the call does not raise either.
- ``solve_riccati`` rejects NaN or inf in A, B, Q, R or ε with an InputError (field ``design``) naming the
  matrix, ε, R and Q; ``compute_metrics`` propagates a NaN sample into exactly the metrics whose samples hold it.
- ``armgen`` exits 2 with a message naming the option or field for NaN/inf/negative numbers, before
  simulating anything.
"""

import casadi as ca
import numpy as np
import pytest

from armgen.derive.mechanics.dynamics import KINDS
from armgen.derive.errors import InputError
from armgen.derive.control.hinf import solve_riccati
from armgen.runtime.cli import main
from armgen.runtime.metrics import compute_metrics
from armgen.runtime.trajectory import Trajectory
from robot_texts import BAD_ROBOT

FUNCTION_NAMES = list(KINDS) + [f"{k}_p" for k in KINDS]


def nominal_inputs(f, p_value, rng):
    args = [rng.uniform(-1.0, 1.0, f.size1_in(k)) for k in range(f.n_in())]
    if f.name_in()[-1] == "p":
        args[-1] = p_value.copy()
    return args


@pytest.mark.parametrize("robot", ["two_link_paper", "three_link_planar"])
@pytest.mark.parametrize("kind", FUNCTION_NAMES)
def test_dynamics_functions_propagate_nan(functions_of, robot, kind, rng):
    rf = functions_of(robot)
    f = rf[kind]
    base = nominal_inputs(f, rf.p_value, rng)
    assert f.n_out() == 1
    ref = np.array(ca.DM(f(*base)).nonzeros())
    assert np.all(np.isfinite(ref))
    checked_nan = 0
    for i in range(f.n_in()):
        dep = np.array(f.sparsity_jac(i, 0)).astype(bool)  # rows: output nonzeros, columns: input entries
        for j in range(f.size1_in(i)):
            args = [a.copy() for a in base]
            args[i][j] = np.nan
            out = np.array(ca.DM(f(*args)).nonzeros())
            assert np.all(np.isnan(out[dep[:, j]])), f"{f.name()}: {f.name_in(i)}[{j}] = NaN not propagated"
            assert np.array_equal(out[~dep[:, j]], ref[~dep[:, j]]), f"{f.name()}: NaN leaked"
            checked_nan += int(dep[:, j].any())
            for big in (np.inf, -np.inf):
                args[i][j] = big
                f(*args)  # no exception; the value is documented only for friction (below)
    assert checked_nan > 0


def test_friction_at_infinite_velocity_is_infinite(paper_functions):
    F = np.array(paper_functions["friction"](np.array([np.inf, -np.inf]))).ravel()
    assert F[0] == np.inf and F[1] == -np.inf  # viscous·dq + coulomb·tanh(dq/smoothing)


def test_fdyn_with_a_nan_mass_parameter_is_all_nan(paper_functions):
    """A NaN in p reaches D, so the linear solve with D gives NaN for every joint (no exception)."""
    f = paper_functions["fdyn_p"]
    p = paper_functions.p_value.copy()
    p[0] = np.nan
    out = np.array(f(np.zeros(2), np.zeros(2), np.zeros(2), p)).ravel()
    assert np.all(np.isnan(out))


KP, KV = np.diag([100.0, 100.0]), np.diag([50.0, 50.0])
A = np.block([[np.zeros((2, 2)), np.eye(2)], [-KP, -KV]])
B = np.vstack([np.zeros((2, 2)), np.eye(2)])
Q, R = 1000.0 * np.eye(4), 0.05 * np.eye(2)


def poison(M, value, where=(0, 0)):
    M = M.copy()
    M[where] = value
    return M


@pytest.mark.parametrize("args,bad", [
    ((A, B, poison(Q, np.nan), R, 20.0), "Q"),
    ((A, B, poison(Q, np.inf, (1, 2)), R, 20.0), "Q"),
    ((A, B, Q, poison(R, np.nan), 20.0), "R"),
    ((A, B, Q, poison(R, -np.inf, (1, 1)), 20.0), "R"),
    ((A, B, Q, R, np.nan), "epsilon"),
    ((A, B, Q, R, np.inf), "epsilon"),
    ((poison(A, np.nan, (2, 0)), B, Q, R, 20.0), "A"),
    ((A, poison(B, np.nan, (3, 1)), Q, R, 20.0), "B"),
    ((A, B, Q, R, 1e-320), "overflows"),
    ((A, B, Q, R, -1.0), "epsilon > 0"),
], ids=["Q-nan", "Q-inf", "R-nan", "R-minus-inf", "eps-nan", "eps-inf", "A-nan", "B-nan", "eps-denormal",
        "eps-negative"])
def test_solve_riccati_rejects_non_finite_input(args, bad):
    with np.errstate(all="raise"):  # and no floating-point warning on the way
        with pytest.raises(InputError) as info:
            solve_riccati(*args)
    e = info.value
    assert e.field == "design" and bad in e.reason
    assert "epsilon = " in e.reason and "R = diag(" in e.reason and "Q = diag(" in e.reason


def trajectory(n=2, samples=101, dt=0.01):
    t = np.arange(samples) * dt
    q_d = np.column_stack([np.sin(t + j) for j in range(n)])
    q = 0.9 * q_d
    return Trajectory("ffc", t, q, 0.9 * q_d, q_d, q_d, np.ones((samples, n)), np.zeros((samples, n)),
                      np.zeros(samples))


def test_compute_metrics_with_nan_samples():
    tr = trajectory()
    clean = compute_metrics(tr, (0.5, 1.0), 0.01)
    tr.q[80, 1] = np.nan      # inside the window, joint 2 position
    tr.tau[10, 0] = np.nan    # outside the window, joint 1 torque: only the whole-run peak sees it
    m = compute_metrics(tr, (0.5, 1.0), 0.01)
    assert m.Ep[0] == clean.Ep[0] and np.isnan(m.Ep[1])
    assert m.Ev == clean.Ev
    assert np.isnan(m.peak_tau[0]) and m.peak_tau[1] == 1.0
    assert m.rms_tau == clean.rms_tau and m.tv_tau == clean.tv_tau


def test_compute_metrics_with_an_all_nan_trajectory():
    tr = trajectory()
    for a in (tr.q, tr.dq, tr.tau):
        a[:] = np.nan
    m = compute_metrics(tr, (0.5, 1.0), 0.01)
    assert all(np.isnan(v) for v in m.Ep + m.Ev + m.peak_tau + m.rms_tau + m.tv_tau)


# ---------------------------------------------------------------- the command line

@pytest.mark.parametrize("command", ["simulate", "table1"])
@pytest.mark.parametrize("value,words", [
    ("-1", ["at least one period", "got -1"]),
    ("3", ["at least one period", "6.28319 s"]),
    ("1e12", ["numbers, above 2e+08", "shorter horizon"]),
])
def test_cli_bad_horizon_exits_2_naming_the_option(command, value, words, capsys, tmp_path):
    argv = [command, "--horizon", value, "--interpreted", "--quiet", "--out", str(tmp_path)]
    if command == "simulate":
        argv += ["--scheme", "ffc"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("armgen: error: field '--horizon': ") and "Traceback" not in err
    for w in words:
        assert w in err, err
    assert list(tmp_path.iterdir()) == []  # nothing simulated, nothing written


@pytest.mark.parametrize("value", ["forever", "nan", "inf", "1_0", "\u0661\u0660"])
def test_cli_horizon_not_a_number_is_a_usage_error(value, capsys):
    with pytest.raises(SystemExit) as info:   # nan, inf, 1_0 and Arabic-Indic digits are no plain decimal numbers
        main(["simulate", "--scheme", "ffc", "--horizon", value])
    assert info.value.code == 2
    assert "argument --horizon: must be a plain decimal number" in capsys.readouterr().err

@pytest.mark.parametrize("content,words", [
    (BAD_ROBOT, ["link 1: field 'mass'", "finite"]),
    (BAD_ROBOT.replace("mass = nan", "mass = inf"), ["link 1: field 'mass'", "finite"]),
    (BAD_ROBOT.replace("mass = nan", "mass = 1.0").replace("a = 1.0", "a = -inf"), ["field 'dh.a'", "finite"]),
    ('name = "paper"\nplant = "two_link_paper"\nmodel = "two_link_paper"\n[trajectory]\nperiod = nan\n'
     'joints = [[], []]\n[gains]\nKp = 1.0\nKv = 1.0\n', ["field 'trajectory.period'", "finite"]),
    (b"\xff\xfe\x00\x01", ["cannot read"]),
    ("a = " + "[" * 3000, ["nested too deeply"]),
], ids=["robot-mass-nan", "robot-mass-inf", "robot-dh-minus-inf", "study-period-nan", "binary", "deep"])
def test_cli_check_non_finite_file_exits_2(content, words, tmp_path, capsys):
    path = tmp_path / "input.toml"
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    assert main(["check", str(path)]) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err.startswith(f"armgen: error: {path}") and "Traceback" not in cap.err
    for w in words:
        assert w in cap.err, cap.err


def test_cli_check_name_too_long_exits_2(capsys):
    assert main(["check", "x" * 300]) == 2  # was an OSError (ENAMETOOLONG) from Path.is_file
    assert "not found" in capsys.readouterr().err
