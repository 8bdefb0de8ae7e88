"""The controllers and the schemes, each defined once (docs/conventions.md §4).

A **controller** is a control law: computed torque on the controller's model,

    τ = D̂(q) a + Ĉ(q, dq) dq + Ĝ(q),   a = ddq_d + Kv de + Kp e + u,   e = q_d − q,  x = [e; de],

with its compensation u made of the parts it lists: the nonlinear H∞ term R⁻¹s (``hinf``) and the adaptive fuzzy
term ρ tanh(ρ s / ε), ρ = Θ̂ᵀξ(z), whose rule weights Θ̂ follow the adaptation law dΘ̂/dt = −λΘ̂ + L ξ(z) ‖s‖₂
(``fuzzy``: the fuzzy inputs z read from the measured state (q, dq) or from the desired trajectory (q_d, dq_d)),
s = BᵀPx with P from eq. 21. The formulas of those parts are written here once (:meth:`Controller.compensation`,
:meth:`Controller.fuzzy_source`) on any CasADi symbol type: the continuous closed loop and the sampled law build
them on MX (:mod:`armgen.derive.control.controllers`), the export on SX with the study's numbers
(:mod:`armgen.derive.codegen.export`), whose templates read the same flags.

A **scheme** is what a study runs: a controller on a plant — the actual robot (``plant``), or the controller's
own model without friction or disturbance (``model``: the nominal case) — with a title for figures.

Adding a scheme is one :class:`Scheme` entry here; a controller made of the existing parts is one
:class:`Controller` entry. Code elsewhere asks these records (``controller(name).adaptive``, ``scheme(name).plant``)
and never compares names.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Controller:
    """A control law made of computed torque plus the compensation parts it names (module docstring)."""

    name: str
    #: adds the nonlinear H∞ term R⁻¹s to u
    hinf: bool
    #: the adaptive fuzzy term's inputs: None (no fuzzy term), "measured" (q, dq) or "desired" (q_d, dq_d)
    fuzzy: str | None
    #: one line for help texts and documents
    summary: str
    #: the computed-torque term adds the model's friction F̂(dq) (where the model has any: a model without friction
    #: keeps the term D̂ a + Ĉ dq + Ĝ exactly as it was, graph for graph)
    model_friction: bool = True

    @property
    def adaptive(self) -> bool:
        """Whether the law has rule weights Θ̂ and an adaptation law (the fuzzy term)."""
        return self.fuzzy is not None

    @property
    def compensated(self) -> bool:
        """Whether u ≠ 0: the law reads s = BᵀPx (P from eq. 21), i.e. the study's [design]."""
        return self.hinf or self.adaptive

    @property
    def uses(self) -> frozenset[str]:
        """The groups of study settings the law reads beyond the gains: "design" (Q, R, ε: P and R⁻¹) and
        "adaptation" (ε of tanh, λ, L, Θ̂(0), the fuzzy system, the discrete-time safeguards)."""
        return frozenset(({"design"} if self.compensated else set()) | ({"adaptation"} if self.adaptive else set()))

    def fuzzy_source(self, q, dq, q_d, dq_d) -> dict:
        """Where the fuzzy inputs come from: ``{"q": …, "dq": …}`` of the measured state or the desired
        trajectory (:attr:`fuzzy`)."""
        return {"q": q_d, "dq": dq_d} if self.fuzzy == "desired" else {"q": q, "dq": dq}

    def compensation(self, s, rho, Rinv, epsilon_tanh):
        """u = ρ tanh(ρ s / ε) + R⁻¹s, each part when the law has it (``rho`` is unused without the fuzzy term and
        may be None), for CasADi SX or MX (``Rinv`` the diagonal of R⁻¹); only for a :attr:`compensated` law."""
        if not self.compensated:
            raise ValueError(f"controller {self.name!r} has no compensation term")
        u = rho * _tanh(rho * s / epsilon_tanh) if self.adaptive else None
        if self.hinf:
            u = Rinv * s if u is None else u + Rinv * s
        return u


def _tanh(x):
    import casadi as ca
    return ca.tanh(x)


@dataclass(frozen=True)
class Scheme:
    """A controller on a plant, as a study runs it (module docstring)."""

    name: str
    controller: str
    #: "plant": the study's actual robot with its disturbance; "model": the controller's model, friction and
    #: disturbance zeroed (the nominal case)
    plant: str
    #: the figures' title
    title: str


CONTROLLERS: dict[str, Controller] = {c.name: c for c in (
    Controller("ctc", hinf=False, fuzzy=None, summary="computed torque on the model, u = 0"),
    Controller("fuzzy", hinf=False, fuzzy="measured", summary="computed torque + adaptive fuzzy term on (q, dq)"),
    Controller("fbc", hinf=True, fuzzy="measured", summary="computed torque + H-infinity term + adaptive fuzzy "
                                                           "term on (q, dq)"),
    Controller("ffc", hinf=True, fuzzy="desired", summary="computed torque + H-infinity term + adaptive fuzzy "
                                                          "term on (q_d, dq_d)"),
    Controller("hinf", hinf=True, fuzzy=None, summary="computed torque + H-infinity term R^-1 s, no fuzzy term"),
)}

SCHEMES: dict[str, Scheme] = {s.name: s for s in (
    Scheme("nominal", "ctc", "model", "Case 1: computed torque, exact model"),
    Scheme("uncompensated", "ctc", "plant", "Case 2: computed torque, uncertain robot"),
    Scheme("fuzzy", "fuzzy", "plant", "Case 3: computed torque + adaptive fuzzy"),
    Scheme("fbc", "fbc", "plant", "Case 4: FBC (fuzzy on q, dq + H-infinity)"),
    Scheme("ffc", "ffc", "plant", "Case 4: FFC (fuzzy on q_d, dq_d + H-infinity)"),
    Scheme("hinf", "hinf", "plant", "Computed torque + H-infinity term (no fuzzy system)"),
)}

#: the schemes of a study that lists none: the paper's five cases
DEFAULT_SCHEMES = ("nominal", "uncompensated", "fuzzy", "fbc", "ffc")
#: the baseline of reduction ratios and torque bounds: computed torque on the uncertain robot
REFERENCE_SCHEME = "uncompensated"


def scheme(name: str) -> Scheme:
    """The registered scheme ``name`` (KeyError for another name: callers validate names first)."""
    return SCHEMES[name]


def controller(name: str) -> Controller:
    """The registered controller ``name``."""
    return CONTROLLERS[name]


def law_of(scheme_name: str) -> Controller:
    """The :class:`Controller` record a scheme runs (its name alone:
    :func:`armgen.derive.control.controllers.controller_of`)."""
    return CONTROLLERS[SCHEMES[scheme_name].controller]


def scheme_of(controller_name: str) -> str:
    """The scheme that runs ``controller_name`` on the actual plant (how an exported controller is judged)."""
    return next(s.name for s in SCHEMES.values() if s.controller == controller_name and s.plant == "plant")


def adaptive_schemes() -> tuple[str, ...]:
    """The schemes whose controller adapts (in registry order)."""
    return tuple(s for s in SCHEMES if law_of(s).adaptive)
