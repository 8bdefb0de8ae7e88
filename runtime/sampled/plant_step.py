"""One controller sample of the continuous plant: x = [q; dq] from t_k to t_k + h under a held torque τ_k.

The plant of a sampled run is the continuous one of the study (docs/conventions.md §3):

    D(q) ddq + C(q, dq) dq + G(q) + F(dq) + s_d·d(t) = τ_k      for t in [t_k, t_k + h),

F the robot file's friction (Coulomb smoothed as coulomb·tanh(dq/smoothing)), d(t) the study's disturbance,
s_d the ``disturbance_scale`` entry of the loop's parameter vector (0 for the nominal scheme; the steps' ``s_d``
input is [s_d; the disturbance's data], :func:`disturbance_inputs`). Two ways to
cross a sample, with one signature

    step(q, dq, tau, t_k, h, p_plant, s_d, tol) → (x_next = [q; dq](t_k + h), residual)

so that a sampled loop (:mod:`armgen.runtime.sampled.loop`) can use either:

- :class:`CvodesStep` — the reference: CVODES (BDF, the study's rtol and atol, order ≤ 4 as the continuous
  runs) started afresh at every sample, i.e. restarted at each torque jump; ``residual`` is 0.
- :func:`radau_step` — the fast path: the 3-stage Radau IIA collocation method (order 5, L-stable and
  stiffly accurate: the smoothed Coulomb friction makes the plant stiff, D⁻¹∂F/∂dq ≈ 5.5e4 1/s on the paper's
  arm, far outside an explicit method's stability region at h = 1 ms), ``n_sub`` equal sub-steps per sample,
  each solved by ``NEWTON_ITERATIONS`` full Newton iterations on the stage velocities (the stage positions
  follow from them linearly) from the constant guess V_i = dq. Written as MX on the robot's kernels and compiled: no Python and no
  CVODES between samples. ``residual`` is the largest stage-equation residual after the last iteration in
  units of the tolerance ``tol`` = [rtol, atol]: ‖R‖∞ / (atol + rtol·‖dq‖∞) (≤ 1: converged); the loop falls
  back to CVODES where it is not.

Times are in s, q in rad, dq in rad/s, τ in N m.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from armgen.derive.control.closed_loop import cvodes_jacobian, plant_robot, with_newton_matrix
from armgen.derive.mechanics.kernels import robot_kernels
from armgen.derive.study import Study
from armgen.runtime.kernel_library import KernelProvider
from armgen.runtime.simulate import cvodes_options

NEWTON_ITERATIONS = 4   # measured on the paper's arm at h = 1 ms: ‖R‖∞ ≤ 5e-8 after 3, ≤ 5e-15 after 4
MAX_SUBSTEP = 1e-3      # s: longest Radau sub-step; a sample of h > MAX_SUBSTEP takes ceil(h / MAX_SUBSTEP)

_S6 = math.sqrt(6.0)
#: Butcher tableau of Radau IIA, 3 stages (Hairer & Wanner, Solving ODEs II, table IV.5.6)
RADAU_A = np.array([[(88 - 7 * _S6) / 360, (296 - 169 * _S6) / 1800, (-2 + 3 * _S6) / 225],
                    [(296 + 169 * _S6) / 1800, (88 + 7 * _S6) / 360, (-2 - 3 * _S6) / 225],
                    [(16 - _S6) / 36, (16 + _S6) / 36, 1 / 9]])
RADAU_C = np.array([(4 - _S6) / 10, (4 + _S6) / 10, 1.0])


def substeps(h: float) -> int:
    """Radau sub-steps per sample of ``h`` s: the fewest of length ≤ MAX_SUBSTEP."""
    return max(1, math.ceil(h / MAX_SUBSTEP - 1e-9))


def disturbance_inputs(study: Study) -> int:
    """The length of the steps' ``s_d`` input: the disturbance scale, then the disturbance's data (its block of the
    loop's p, :data:`armgen.derive.control.layouts.MOTION_BLOCKS`; none for a disturbance of sinusoids)."""
    return 1 + study.disturbance.data.size


def plant_dynamics(study: Study, scheme: str, kernels=robot_kernels) -> tuple[ca.Function, ca.Function]:
    """``fplant(t, q, dq, tau, p_plant, s_d)`` → ddq of the scheme's plant (friction included, the disturbance
    s_d·d(t) subtracted from τ) and ``fplant_jac(t, q, dq, tau, p_plant, s_d)`` → (∂ddq/∂q, ∂ddq/∂dq) at a held τ:
    MX on the plant's kernels (:mod:`armgen.derive.mechanics.kernels`; ``kernels`` maps a robot to them: in memory,
    or compiled, :class:`armgen.runtime.kernel_library.KernelProvider`)."""
    robot = plant_robot(study, scheme)
    k = kernels(robot)
    n = study.n
    t, q, dq, tau = ca.MX.sym("t"), ca.MX.sym("q", n), ca.MX.sym("dq", n), ca.MX.sym("tau", n)
    sd = ca.MX.sym("s_d", disturbance_inputs(study))
    pp = ca.MX.sym("p_plant", k.n_params)
    ddq = k.forward(q, dq, tau - sd[0] * study.disturbance.expressions(t, sd[1:])[0], pp)
    args, names = [t, q, dq, tau, pp, sd], ["t", "q", "dq", "tau", "p_plant", "s_d"]
    f = ca.Function(f"{robot.name}_plant", args, [ddq], names, ["ddq"])
    J = k.forward_jacobian(q, dq, ddq, pp)
    jac = ca.Function(f"{robot.name}_plant_jac", args, [J[:, :n], J[:, n:]], names, ["ddq_q", "ddq_dq"])
    return f, jac


def radau_step(study: Study, scheme: str, n_sub: int, kernels=robot_kernels) -> ca.Function:
    """``<robot>_radau<n_sub>(q, dq, tau, t_k, h, p_plant, s_d, tol)`` → (x_next, residual): ``n_sub``
    Radau IIA sub-steps of h/n_sub over one sample (module docstring), as a Function to compile.

    Each sub-step solves the stage equations R_i(V) = V_i − v0 − hs Σ_j a_ij f(Q_j, V_j) = 0 (Q_i = q0 + hs Σ_j
    a_ij V_j) by ``NEWTON_ITERATIONS`` Newton iterations from V_i = v0. The Newton matrix is assembled by blocks
    from the plant's Jacobians F_q = ∂ddq/∂q and F_v = ∂ddq/∂dq at the three stages (:func:`plant_dynamics`, on the
    robot's kernels) and factorised numerically (CasADi's ``qr`` linear solver, code-generated) — not solved
    symbolically, whose C grows with the cube of the 3n stage unknowns."""
    f, jacobians = plant_dynamics(study, scheme, kernels)
    n = study.n
    A, c = RADAU_A, RADAU_C
    q0, v0, t0, hs = ca.MX.sym("q0", n), ca.MX.sym("v0", n), ca.MX.sym("t0"), ca.MX.sym("hs")
    tau, pp, tol = ca.MX.sym("tau", n), ca.MX.sym("p_plant", f.numel_in(4)), ca.MX.sym("tol", 2)
    sd = ca.MX.sym("s_d", f.numel_in(5))

    def residual(V):
        Q = [q0 + hs * sum(A[i, j] * V[j] for j in range(3)) for i in range(3)]   # stage positions
        a = [f(t0 + c[i] * hs, Q[i], V[i], tau, pp, sd) for i in range(3)]
        return ca.vertcat(*[V[i] - v0 - hs * sum(A[i, j] * a[j] for j in range(3)) for i in range(3)]), Q

    eye = ca.MX.eye(n)

    def newton_matrix(V, Q):
        # ∂R_i/∂V_k = δ_ik I − hs a_ik F_v(stage k) − hs² Σ_j a_ij a_jk F_q(stage j)
        J = [jacobians(t0 + c[j] * hs, Q[j], V[j], tau, pp, sd) for j in range(3)]
        return ca.vertcat(*[ca.horzcat(*[(eye if i == k else ca.MX(n, n)) - hs * A[i, k] * J[k][1]
                                         - hs * hs * sum(A[i, j] * A[j, k] * J[j][0] for j in range(3))
                                         for k in range(3)]) for i in range(3)])

    V = [v0, v0, v0]
    for _ in range(NEWTON_ITERATIONS):
        R, Q = residual(V)
        d = ca.solve(newton_matrix(V, Q), R, "qr")
        V = [V[i] - d[i * n:(i + 1) * n] for i in range(3)]
    Rf, Qf = residual(V)
    scale = tol[1] + tol[0] * ca.norm_inf(v0)
    sub = ca.Function("radau_sub", [q0, v0, t0, hs, tau, pp, sd, tol], [Qf[2], V[2], ca.norm_inf(Rf) / scale])

    q, dq, tk, h = ca.MX.sym("q", n), ca.MX.sym("dq", n), ca.MX.sym("t_k"), ca.MX.sym("h")
    qk, vk, worst = q, dq, ca.MX(0)
    for i in range(n_sub):
        qk, vk, r = sub(qk, vk, tk + i * (h / n_sub), h / n_sub, tau, pp, sd, tol)
        worst = ca.fmax(worst, r)
    robot = plant_robot(study, scheme)
    return ca.Function(f"{robot.name}_radau{n_sub}", [q, dq, tau, tk, h, pp, sd, tol], [ca.vertcat(qk, vk), worst],
                       ["q", "dq", "tau", "t_k", "h", "p_plant", "s_d", "tol"], ["x_next", "residual"])


def compiled_radau_step(study: Study, scheme: str, n_sub: int, *, compiled: bool = True, quiet: bool = True
                        ) -> ca.Function:
    """:func:`radau_step` compiled through the build cache (:func:`armgen.runtime.compiled.load_compiled`), or the
    SX Function itself when ``compiled`` is false."""
    if not compiled:
        return radau_step(study, scheme, n_sub)
    from armgen.runtime.compiled import load_compiled
    kernels = KernelProvider(verbose=not quiet)
    fn = radau_step(study, scheme, n_sub, kernels)
    return load_compiled([fn], fn.name(), verbose=not quiet, link=kernels.objects)[fn.name()]


class CvodesStep:
    """The reference step: CVODES on the plant over one sample, restarted at every call (module docstring).

    Callable on MX (or DM) arguments with the common signature; the ODE is integrated in the normalised
    time s = (t − t_k)/h ∈ [0, 1], dx/ds = h·f(t_k + s h, x), so one integrator serves every h. The plant's
    right-hand side and its Jacobian are compiled (build cache) unless ``compiled`` is false.
    """

    def __init__(self, study: Study, scheme: str, *, compiled: bool = True, max_steps: int = 100000,
                 quiet: bool = True):
        n = study.n
        kernels = KernelProvider(verbose=not quiet) if compiled else robot_kernels
        f, fjac = plant_dynamics(study, scheme, kernels)
        s, x = ca.MX.sym("s"), ca.MX.sym("x", 2 * n)
        npp = f.numel_in(4)
        p = ca.MX.sym("p", n + 2 + npp + f.numel_in(5))        # [tau, t_k, h, p_plant, s_d]
        tau, tk, h, pp, sd = p[:n], p[n], p[n + 1], p[n + 2:n + 2 + npp], p[n + 2 + npp:]
        args = (tk + s * h, x[:n], x[n:], tau, pp, sd)
        ode = ca.Function(f"{f.name()}_ode", [s, x, p], [h * ca.vertcat(x[n:], f(*args))], ["t", "x", "p"], ["ode"])
        Fq, Fv = fjac(*args)   # the exact ∂/∂x: [[0, h I], [h F_q, h F_v]]
        jac = ca.Function(f"{f.name()}_ode_jac", [s, x, p],
                          [h * ca.vertcat(ca.horzcat(ca.MX(n, n), ca.MX.eye(n)), ca.horzcat(Fq, Fv))],
                          ["t", "x", "p"], ["jac_ode_x"])
        if compiled:
            from armgen.runtime.compiled import load_compiled
            ode = load_compiled([ode, cvodes_jacobian(ode, jac)], ode.name(), verbose=not quiet,
                                link=kernels.objects)[ode.name()]
        else:
            ode = with_newton_matrix(ode, jac)
        xs, ps, ts = ca.MX.sym("x", 2 * n), ca.MX.sym("p", p.numel()), ca.MX.sym("t")
        opts = cvodes_options(study.rtol, study.atol, max_steps)
        self.n, self.max_steps = n, max_steps
        self.integrator = ca.integrator(f"{f.name()}_cvodes", "cvodes", {"x": xs, "p": ps, "t": ts,
                                                                         "ode": ode(ts, xs, ps)}, 0.0, 1.0, opts)

    def __call__(self, q, dq, tau, tk, h, pp, sd, tol):
        xf = self.integrator(x0=ca.vertcat(q, dq), p=ca.vertcat(tau, tk, h, pp, sd))["xf"]
        return xf, 0 * tk
