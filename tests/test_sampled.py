"""Sampled-data runs (runtime/sampled/loop.py): the discrete law against the exported C, the exported C in the loop,
the Radau plant step against CVODES, float against double, convergence to the continuous loop as H -> 0, and a
diverging loop that keeps its samples."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from armgen.derive.control.closed_loop import parameter_layout
from armgen.derive.study import load_study
from armgen.runtime.metrics import compute_metrics
from armgen.runtime.sampled.loop import SampledLoop, run_sampled
from armgen.runtime.sampled.sampling import SamplingChoice
from armgen.runtime.sampled.law import casadi_law, exported_law, law_coefficients
from armgen.runtime.study_run import horizon_window, run_scheme

from export_support import random_states, rel_err

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="module")
def paper():
    return load_study("paper")


@pytest.fixture(scope="module")
def nominal_plant():
    """A smooth design the 1 kHz law tracks (export tests): the nominal model as the plant, L = 1e3."""
    return load_study(DATA / "export_nominal_plant.toml")


@pytest.fixture(scope="module")
def convergence():
    """A plant a little off the model, q(0) = q_d(0), a design smooth at 1 kHz, one period."""
    return load_study(DATA / "sampled_convergence.toml")


@pytest.fixture(scope="module")
def chattering():
    """The paper's arm without Coulomb friction, q(0) = q_d(0), L = 5e4, epsilon = 0.5: chatters at 1 kHz."""
    return load_study(DATA / "sampled_chattering.toml")


def controller_parameters(study, scheme):
    """The ``pc`` block of the loop's parameter vector (between the plant's parameters and disturbance_scale)."""
    layout, p = parameter_layout(study, scheme)
    names = [b for b, _ in layout.blocks]
    first = next(i for i, b in enumerate(names) if not b.startswith("plant."))
    start = sum(k for _, k in layout.blocks[:first])
    return p[start:-1]


def law_against_exported_c(study, scheme, count, coef):
    """(CasADi law, exported C) on ``count`` random states and Θ̂ (a tenth with fuzzy inputs far outside the
    centres): τ, Θ̂⁺ of each; the exported C returned OK at every step."""
    rows = random_states(study, count, seed=31)
    rows[: count // 10, 1:11] *= 20.0
    n = study.n
    cols = [rows[:, 1 + k * n:1 + (k + 1) * n].T for k in range(5)]
    theta = rows[:, 1 + 5 * n:].T if scheme not in ("uncompensated", "hinf") else np.zeros((0, count))
    a = casadi_law(study, scheme).fn.map(count)(*cols, theta, controller_parameters(study, scheme), coef)
    b = exported_law(study, scheme, "double", 1e-3).fn.map(count)(rows[:, :1].T, *cols, theta)
    assert np.all(np.asarray(b[2]) == 0)   # every step returned OK
    return theta, [np.asarray(v) for v in a[:2]], [np.asarray(v) for v in b[:2]]


@pytest.mark.parametrize("scheme, count", [("ffc", 1000), ("fbc", 300), ("fuzzy", 300), ("uncompensated", 300),
                                           ("hinf", 300)])
def test_casadi_law_equals_the_exported_c_per_step(paper, scheme, count):
    """The runtime's CasADi law (the continuous controller's expressions + the ZOH update) and the exported C
    built for the host, on random states and Θ̂."""
    coef = np.array(law_coefficients(paper.lam, 1e-3))
    theta, (tau_a, th_a), (tau_b, th_b) = law_against_exported_c(paper, scheme, count, coef)
    assert rel_err(tau_b, tau_a) <= 1e-12
    if scheme not in ("uncompensated", "hinf"):
        forcing = th_a - coef[0] * theta
        assert np.max(np.abs(forcing)) > 1e-3   # the update is exercised, not only the decay
        assert rel_err(th_b, th_a, np.abs(coef[0] * theta) + np.abs(forcing)) <= 1e-12


@pytest.mark.parametrize("per_rule_L", [False, True])
def test_safeguarded_law_equals_the_exported_c_and_keeps_its_bounds(paper, per_rule_L):
    """With the safeguards on (theta_max = 40, rate_limit = 2e5; the paper's L = 1e7 or a per-rule L table), the
    CasADi law and the exported C agree per step to 1e-12, every Θ̂⁺ entry is within ±theta_max (random Θ̂ in
    ±50: some clipped), and the rate limit is active: Θ̂⁺ − e^{−λh}Θ̂ ≤ φ ξ rate_limit, which the plain law
    exceeds."""
    L = np.geomspace(1e6, 1e7, paper.fuzzy.rules) if per_rule_L else paper.L
    study = dataclasses.replace(paper, theta_max=40.0, rate_limit=2e5, L=L)
    coef = np.array(law_coefficients(study.lam, 1e-3, study.theta_max, study.rate_limit))
    theta, (tau_a, th_a), (tau_b, th_b) = law_against_exported_c(study, "ffc", 400, coef)
    assert rel_err(tau_b, tau_a) <= 1e-12
    assert rel_err(th_b, th_a, np.abs(coef[0] * theta) + 1.0) <= 1e-12
    assert np.max(np.abs(th_a)) <= 40.0 and np.mean(np.abs(th_a) == 40.0) > 0.1
    free = np.abs(th_a) < 40.0                  # entries the projection left alone
    forcing = (th_a - coef[0] * theta)[free]
    plain = casadi_law(study, "ffc").fn.map(400)
    rows = random_states(study, 400, seed=31)
    rows[:40, 1:11] *= 20.0
    cols = [rows[:, 1 + k * 2:1 + (k + 1) * 2].T for k in range(5)]
    unlimited = np.asarray(plain(*cols, theta, controller_parameters(study, "ffc"),
                                 law_coefficients(study.lam, 1e-3))[1]) - coef[0] * theta
    assert np.all(forcing <= coef[1] * 2e5 * (1 + 1e-12))   # ξ ≤ 1
    assert np.max(unlimited) > 10 * coef[1] * 2e5             # the plain law's increments are larger


def test_exported_c_in_the_loop_equals_the_casadi_path(nominal_plant):
    """One period at 1 kHz: the exported C (double) and the CasADi law give the same samples."""
    T = nominal_plant.period
    runs = {exp: run_sampled(SampledLoop(nominal_plant, "ffc", SamplingChoice(1e-3, exported=exp)), T)
            for exp in (False, True)}
    a, b = runs[False], runs[True]
    assert a.complete and b.complete and len(a.t) == len(b.t) == 6284
    assert b.stats["law"] == "exported C (double)" and a.stats["law"] == "CasADi law (double)"
    assert np.max(np.abs(a.q - b.q)) <= 1e-11
    assert rel_err(b.tau, a.tau, np.max(np.abs(a.tau))) <= 1e-10
    assert np.max(np.abs(a.theta_norm - b.theta_norm)) <= 1e-9 * np.max(a.theta_norm)


def test_float_build_in_the_loop_is_within_one_percent_of_double(nominal_plant):
    T = nominal_plant.period
    _, window = horizon_window(nominal_plant, T)
    Ep = {}
    for precision in ("double", "float"):
        res = run_scheme(nominal_plant, "ffc", horizon=T, quiet=True, sampling=SamplingChoice(1e-3, precision))
        assert res.error is None and res.samples.stats["law"].endswith(f"({precision})")
        Ep[precision] = np.array(res.metrics.Ep)
    assert np.all(np.abs(Ep["float"] / Ep["double"] - 1) < 0.01), Ep
    assert np.any(Ep["float"] != Ep["double"])   # really another build


def test_radau_matches_the_cvodes_reference(paper):
    """The fast plant step against CVODES restarted every sample (the study's tolerances), 1 kHz, one period of
    the paper's arm (friction and disturbance): E_p within 0.1 % (measured: 2e-6), uncompensated and ffc with a
    gain the 1 kHz loop stands (L = 1e4)."""
    gentle = paper.with_design(L=np.full(paper.fuzzy.rules, 1e4))
    for study, scheme, H in ((paper, "uncompensated", 1e-3), (gentle, "ffc", 1e-3)):
        _, window = horizon_window(study, study.period)
        Ep = {}
        for integrator in ("radau", "cvodes"):
            res = run_scheme(study, scheme, horizon=study.period, quiet=True,
                             sampling=SamplingChoice(H, integrator=integrator))
            assert res.error is None and res.samples.stats["fallback_chunks"] == 0
            Ep[integrator] = np.array(res.metrics.Ep)
        assert np.all(np.abs(Ep["radau"] / Ep["cvodes"] - 1) < 1e-3), (study.name, Ep)


def test_radau_is_as_accurate_as_tight_cvodes_where_the_errors_are_tiny(nominal_plant):
    """rms e ~ 5e-6 rad: CVODES restarted every sample at rtol = atol = 1e-8 is off by ~15 % there (its error
    accumulates over ~20 steps per sample), at 1e-12 it agrees with Radau IIA at h = 1 ms to 1e-4."""
    import dataclasses
    T = nominal_plant.period
    _, window = horizon_window(nominal_plant, T)
    rms = {}
    for label, study, integrator in (("radau", nominal_plant, "radau"),
                                     ("cvodes 1e-12", dataclasses.replace(nominal_plant, rtol=1e-12, atol=1e-12), "cvodes")):
        res = run_scheme(study, "ffc", horizon=T, quiet=True, sampling=SamplingChoice(1e-3, integrator=integrator))
        rms[label] = np.sqrt(res.metrics.Ep)
    assert np.all(rms["radau"] < 2e-5)
    assert np.all(np.abs(rms["radau"] / rms["cvodes 1e-12"] - 1) < 1e-4), rms


def test_sampled_loop_converges_to_the_continuous_one(convergence):
    """The gap |E_p(sampled) − E_p(continuous)| / E_p(continuous) shrinks monotonically as H goes 1 → 0.5 → 0.25
    → 0.1 ms and is below 5 % at 0.1 ms, on a design whose continuous ffc E_p is ≥ 100x below uncompensated.
    Both on the output grid (dt = 0.01 s), so the gap is the sampling's, not the quadrature's."""
    st = convergence
    T = st.period
    _, window = horizon_window(st, T)
    cont = run_scheme(st, "ffc", horizon=T, quiet=True)
    unc = run_scheme(st, "uncompensated", horizon=T, quiet=True)
    assert np.all(np.array(unc.metrics.Ep) >= 100 * np.array(cont.metrics.Ep))
    gaps = []
    for H in (1e-3, 5e-4, 2.5e-4, 1e-4):
        res = run_scheme(st, "ffc", horizon=T, quiet=True, sampling=SamplingChoice(H))
        assert res.error is None, res.error
        Ep = np.array(compute_metrics(res.trajectory, window, st.dt).Ep)
        gaps.append(np.abs(Ep / np.array(cont.metrics.Ep) - 1))
    gaps = np.array(gaps)
    print("gaps (H = 1, 0.5, 0.25, 0.1 ms; joints 1, 2):", gaps.tolist())
    assert np.all(np.diff(gaps, axis=0) < 0), gaps
    assert np.all(gaps[-1] < 0.05), gaps
    assert np.all(gaps[-1] < 0.2 * gaps[0]), gaps   # like H: the gap is the sampling's, not a floor


def test_a_diverging_loop_keeps_every_sample_reached_and_names_the_time(paper):
    """The paper's design sampled at 1 kHz: the torque grows every sample until the plant cannot be integrated;
    the samples kept are the run's (a shorter run that completes has the same), the time is named."""
    loop = SampledLoop(paper, "ffc", SamplingChoice(1e-3))
    run = run_sampled(loop, paper.period)
    assert not run.complete and "diverged at t = " in run.error and f"t = {run.t_fail:.6g} s" in run.error
    assert 0.01 < run.t_fail < 0.05 and run.t[-1] == pytest.approx(run.t_fail)
    assert np.all(np.isfinite(run.q)) and np.all(np.isfinite(run.tau))
    assert np.max(np.abs(run.tau)) > 1e5   # it did diverge
    assert run.stats["fallback_chunks"] >= 1   # decided by the CVODES reference: the failing chunk is CVODES's
    k = len(run.t) - 2
    short = run_sampled(SampledLoop(paper, "ffc", SamplingChoice(1e-3, integrator="cvodes")), k * 1e-3)
    assert short.complete and len(short.t) == k + 1
    assert np.array_equal(short.q, run.q[:k + 1]) and np.array_equal(short.tau, run.tau[:k + 1])


def test_a_bad_chunk_is_recomputed_with_cvodes(chattering):
    """A Radau chunk with a sample whose Newton residual is above the tolerance (injected at t = 7 ms) is
    recomputed sample by sample with CVODES: its samples are the CVODES run's, the next chunks Radau's again."""
    loop = SampledLoop(chattering, "uncompensated", SamplingChoice(1e-3))
    radau = loop.step("radau")

    def failing_at_7ms(q, dq, tau, tk, h, pp, sd, tol):
        x, res = radau(q, dq, tau, tk, h, pp, sd, tol)
        return x, res + ca.if_else(ca.fabs(tk - 7e-3) < 1e-9, 10.0, 0.0)

    loop._steps["radau"] = failing_at_7ms
    a = run_sampled(loop, 0.05)
    b = run_sampled(SampledLoop(chattering, "uncompensated", SamplingChoice(1e-3, integrator="cvodes")), 0.05)
    c = run_sampled(SampledLoop(chattering, "uncompensated", SamplingChoice(1e-3)), 0.05)
    assert a.complete and a.stats["fallback_chunks"] == 1 and c.stats["fallback_chunks"] == 0
    assert np.array_equal(a.q[:11], b.q[:11])   # samples 0-9 by CVODES (and the state at 10 ms they reach)
    assert not np.array_equal(a.q[11:], b.q[11:])   # then Radau again
    assert np.max(np.abs(a.q - c.q)) < 1e-7
