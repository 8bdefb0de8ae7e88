"""The discrete controller of a sampled loop: the exported law, as a CasADi Function or as the exported C itself.

At t_k the law reads q(t_k), dq(t_k) and the desired trajectory, and returns τ_k and Θ̂_{k+1}
(:mod:`armgen.derive.codegen.export`, docs/conventions.md §4):

    τ_k = D̂(q)(ddq_d + Kv de + Kp e + u) + Ĉ(q, dq) dq + Ĝ(q),   u = R⁻¹s + ρ tanh(ρ s/ε),  ρ = Θ̂_kᵀ ξ(z_k)
    Θ̂_{k+1} = e^{−λh} Θ̂_k + φ · ξ(z_k) min(L ‖s_k‖, r),   φ = (1 − e^{−λh})/λ  (the exact zero-order-hold update),
    then every entry of Θ̂_{k+1} projected onto [−θ_max, θ_max]

(r = ``rate_limit`` and θ_max = ``theta_max``, the study's discrete-time safeguards; infinite when absent: the plain
law).

Two implementations with one calling convention, :class:`Law`:

- :func:`casadi_law` — MX on the controller expressions of :mod:`armgen.derive.control.controllers` (the same τ as the
  continuous loop), parameters (gains, P, ε, λ, L) as the input ``pc`` and (e^{−λh}, φ, θ_max, r) as ``coef``,
  so one compiled Function serves every design point of a sweep; double precision.
- :func:`exported_law` — the export's C (``render_export``, or the files of a written folder) built for the host
  with a CasADi external-function adapter (``templates/sampled_adapter.c.j2``); its constants are compiled in,
  and ``precision = "float"`` runs the single-precision build.

``tests/test_sampled.py`` checks the two equal per step to 1e-12 (double) on random states.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import casadi as ca

from armgen.derive.control import estimators, registry

from armgen.derive.control.closed_loop import robot_functions
from armgen.derive.control.controllers import (controller_expressions, controller_layout, controller_of,
                                               controller_symbols)
from armgen.derive.errors import InputError
from armgen.derive.mechanics.kernels import robot_kernels
from armgen.derive.codegen.export import render_export, render_sampled_adapter
from armgen.derive.codegen.export_parts import adaptation_coefficients
from armgen.derive.study import DEFAULT_SAMPLE_TIME, Study


@dataclass
class Law:
    """A discrete controller: ``law(t, q, dq, q_d, dq_d, ddq_d, theta, pc, coef, z)`` → (τ_k, Θ̂_{k+1}, rc,
    z_{k+1}, dq̂_k) on MX.

    ``rc`` is the exported step's return code (0: OK; 1: a non-finite input; 2: a non-finite output — τ is
    then 0 and Θ̂ unchanged), 0 for the CasADi law (the loop checks its outputs for finiteness).
    ``pc`` and ``coef`` = (e^{−λh}, φ, θ_max, rate limit) are read by the CasADi law only; the exported C has
    them compiled in. With a velocity estimator (``n_est`` > 0; :mod:`armgen.derive.control.estimators`) the law
    reads q alone: dq̂_k, the estimator's memory z_{k+1} and the position the law reads (q, or with
    ``position_estimate`` the estimate q̂_k) come from q and z_k (the exported C's q-only step), and ``dq`` is not
    read (an estimator that reads the torque, the observer, then takes z_{k+1} from τ_k:
    ``record``); without one z is empty and dq̂_k = dq.
    """

    kind: str            # "casadi" or "exported"
    precision: str       # "double" or "float"
    fn: ca.Function
    n_theta: int
    sample_time: float | None = None   # the exported C's compiled-in h (s); None for the CasADi law
    n_est: int = 0                     # entries of the velocity estimator's memory z (0: none)
    est: ca.Function | None = None     # the CasADi law's estimator (q, z) → (dq_hat, z_next)
    record: ca.Function | None = None  # the CasADi law's estimator's torque step (z, tau) → z_next, or None

    def __call__(self, t, q, dq, q_d, dq_d, ddq_d, theta, pc, coef, z=None):
        if self.kind == "casadi":
            z_next = ca.MX(0, 1)
            if self.est is not None:
                dq, z_next, q = self.est(q, z)
            tau, theta_next = self.fn(q, dq, q_d, dq_d, ddq_d, theta, pc, coef)
            if self.record is not None:
                z_next = self.record(z_next, tau)
            return tau, theta_next, ca.MX(0), z_next, dq
        if self.n_est:
            return tuple(self.fn(t, q, dq, q_d, dq_d, ddq_d, theta, z))
        return (*self.fn(t, q, dq, q_d, dq_d, ddq_d, theta), ca.MX(0, 1), dq)

    @property
    def label(self) -> str:
        """What runs, for messages: 'CasADi law (double)' or 'exported C (float)'."""
        return f"{'CasADi law' if self.kind == 'casadi' else 'exported C'} ({self.precision})"


def discrete_law(study: Study, scheme: str, kernels=robot_kernels) -> ca.Function:
    """``<study>_<controller>_discrete(q, dq, q_d, dq_d, ddq_d, theta, pc, coef)`` → (tau, theta_next): the
    exported discrete law as an MX Function (module docstring); ``pc`` has the layout of
    :func:`armgen.derive.control.controllers.controller_layout`, ``coef`` = (e^{−λh}, φ, θ_max, r) from
    :func:`law_coefficients` (θ_max, r infinite: no safeguard). Θ̂ is empty for a law that does not adapt.
    ``kernels`` maps the model robot to its kernels (in memory, or compiled)."""
    controller = controller_of(scheme)
    lay = controller_layout(study, robot_functions(study.model))
    sy = controller_symbols(study, lay, controller)
    ex = controller_expressions(study, kernels(study.model), controller, sy, lay)
    coef = ca.MX.sym("coef", COEFFICIENTS)
    if not registry.controller(controller).adaptive:
        theta_next = ca.MX(0, 1)
    else:  # the forcing L ξ ‖s‖ held over the sample, the exact ZOH solution of dΘ̂/dt = −λΘ̂ + L ξ ‖s‖
        forcing = ca.fmin(sy.pc[lay.slice("L")] * ex["snorm"], coef[3])     # the rate limit (inf: none)
        theta_next = coef[0] * sy.theta + coef[1] * (ex["xi"] * forcing)
        theta_next = ca.fmax(ca.fmin(theta_next, coef[2]), -coef[2])      # the projection (inf: none)
    return ca.Function(f"{study.name}_{controller}_discrete", [sy.q, sy.dq, sy.q_d, sy.dq_d, sy.ddq_d, sy.theta, sy.pc,
                                                               coef],
                       [ca.densify(ex["tau"]), theta_next],
                       ["q", "dq", "q_d", "dq_d", "ddq_d", "theta", "pc", "coef"], ["tau", "theta_next"])


def casadi_law(study: Study, scheme: str, *, compiled: bool = True, quiet: bool = True,
               sample_time: float | None = None) -> Law:
    """The CasADi law of ``scheme`` (compiled through the build cache unless ``compiled`` is false); with the
    study's velocity estimator (its constants for ``sample_time``, s, default the study's) in front of it."""
    if sample_time is None:
        sample_time = DEFAULT_SAMPLE_TIME if study.sampling.sample_time is None else study.sampling.sample_time
    if compiled:
        from armgen.runtime.compiled import load_compiled
        from armgen.runtime.kernel_library import KernelProvider
        kernels = KernelProvider(verbose=not quiet)
        fn = discrete_law(study, scheme, kernels)
        fn = load_compiled([fn], fn.name(), verbose=not quiet, link=kernels.objects)[fn.name()]
    else:
        fn = discrete_law(study, scheme)
    est = estimator_function(study, sample_time)
    record = estimators.record_function(study.sampling, float(sample_time), study.model) if est is not None else None
    return Law("casadi", "double", fn, fn.numel_in(5), n_est=0 if est is None else est.numel_in(1), est=est,
               record=record)


def estimator_function(study: Study, sample_time: float | None) -> ca.Function | None:
    """The study's velocity estimator (q, z) → (dq_hat, z_next, q_hat) at ``sample_time`` (s) as SX (the definition the
    export emits its C from), None without one; raises :class:`InputError` for a cut-off at or above Nyquist."""
    if not estimators.active(study.sampling):
        return None
    return estimators.estimator_functions(study.sampling, float(sample_time), study.n)[1]


def exported_law(study: Study, scheme: str, precision: str, sample_time: float, *,
                 files: dict[str, str] | None = None, quiet: bool = True) -> Law:
    """The exported C of ``scheme``'s controller built for the host (build cache) behind a CasADi adapter.

    ``files`` are an export folder's files (name → text, e.g. read back from the folder ``armgen export`` just
    wrote); by default the export is rendered here for ``precision`` and ``sample_time``. Raises
    :class:`InputError` when the files were exported for another sample time or precision."""
    controller = controller_of(scheme)
    prefix = f"{study.name}_{controller}"
    if files is None:
        files, _ = render_export(study, controller, precision, sample_time)
    n_theta = study.fuzzy.rules if registry.controller(controller).adaptive else 0
    n_est = study.n * estimators.state_size(study.sampling)
    digest = hashlib.sha256((files[f"{prefix}.c"] + files[f"{prefix}.h"]).encode()).hexdigest()[:10]
    name = f"{prefix}_adapter_{digest}"   # the function name is the library's symbol: one per export
    sources = {f"{prefix}.h": files[f"{prefix}.h"], f"{prefix}.c": files[f"{prefix}.c"],
               f"{name}.c": render_sampled_adapter(prefix, study.n, n_theta, precision, name,
                                                                 n_est)}
    from armgen.runtime.compiled import load_c_sources
    fns = load_c_sources(sources, name, [name, f"{name}_info"], verbose=not quiet)
    h, n, m, is_float = (float(v) for v in fns[f"{name}_info"]()["o0"].full().ravel())
    if (n, m) != (study.n, n_theta) or is_float != (precision == "float"):
        raise InputError(f"the exported {prefix} has {int(n)} joints, {int(m)} rules and "
                         f"{'float' if is_float else 'double'} precision; the run needs {study.n}, {n_theta} and "
                         f"{precision}", field="precision")
    if abs(h - sample_time) > 1e-6 * sample_time:
        raise InputError(f"the exported {prefix} was compiled for h = {h:g} s, the run samples at {sample_time:g} s",
                         field="sample_time")
    return Law("exported", precision, fns[name], n_theta, h, n_est)


COEFFICIENTS = 4   # length of the CasADi law's coef: e^{−λh}, φ, θ_max, rate limit


def law_coefficients(study_lambda: float, sample_time: float, theta_max: float | None = None,
                     rate_limit: float | None = None) -> list[float]:
    """``coef`` = (e^{−λh}, φ, θ_max, r) of the CasADi law
    (:func:`armgen.derive.codegen.export_parts.adaptation_coefficients`; a safeguard that is None is infinite: off)."""
    return [*adaptation_coefficients(float(study_lambda), float(sample_time)),
            math.inf if theta_max is None else float(theta_max), math.inf if rate_limit is None else float(rate_limit)]
