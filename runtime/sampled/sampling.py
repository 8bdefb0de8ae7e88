"""How a run samples (:class:`SamplingChoice`) and the rule that picks it (:func:`sampling_choice`).

Light on purpose (it imports only the study's schema): the CLI, the Python API and ``study_run`` need it on
every run, also continuous ones, which then never import the sampled loop (:mod:`armgen.runtime.sampled.loop`,
CasADi graphs and the derivation behind them).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

from armgen.derive.errors import InputError, shown
from armgen.derive.study import PLANT_INTEGRATORS, PRECISIONS, Study, check_sample_time, frequency_problems


@dataclass(frozen=True)
class SamplingChoice:
    """How a run samples: ``sample_time`` (s; None = continuous), the controller's precision, the plant
    integrator and whether the exported C runs (always for float)."""

    sample_time: float | None
    precision: str = "double"
    integrator: str = "radau"
    exported: bool = False

    @property
    def continuous(self) -> bool:
        return self.sample_time is None

    def as_settings(self) -> dict:
        """The ``settings`` entries of table1.json: sample_time (null when continuous), precision, integrator."""
        return {"sample_time": self.sample_time, "precision": self.precision,
                "plant_integrator": None if self.continuous else self.integrator,
                "controller_code": None if self.continuous else ("exported C" if self.exported else "CasADi")}


def sampling_choice(study: Study, *, sample_time: float | None = None, continuous: bool = False,
                    precision: str | None = None, integrator: str | None = None,
                    default_sample_time: float | None = None, strict: bool = False) -> SamplingChoice:
    """Resolve a run's sampling: each setting from the command line (the arguments), else the study's
    ``[sampling]``, else continuous (``default_sample_time`` for export, 0.001 s) and double.

    Raises :class:`InputError` naming ``sample_time`` / ``precision`` / ``plant_integrator`` (the command line
    shows ``--sample-time`` …) for a bad value (H ≤ 0, NaN, inf, H > period/10, H not dividing the output step) or
    for a sample time together with ``continuous``.

    A trajectory or disturbance frequency above 1/(10 H) for the run's sample time H, or above 1/(2 dt) of the output
    grid (:func:`armgen.derive.study.frequency_problems`), is a warning on the ``armgen`` logger; under ``strict``
    an InputError (naming ``sample_time`` when it is the argument's H)."""
    if continuous and sample_time is not None:
        raise InputError("give either a sample time or continuous, not both", field="sample_time")
    if precision is not None and precision not in PRECISIONS:
        raise InputError(f"must be one of {', '.join(PRECISIONS)} (got {shown(precision)})", field="precision")
    if integrator is not None and integrator not in PLANT_INTEGRATORS:
        raise InputError(f"must be one of {', '.join(PLANT_INTEGRATORS)} (got {shown(integrator)})",
                         field="plant_integrator")
    sm = study.sampling
    prec = precision or sm.precision
    if continuous:
        h = None
    elif sample_time is not None:
        h = check_sample_time(study, sample_time, "sample_time")
    else:
        h = sm.sample_time if sm.sample_time is not None else default_sample_time
    if h is None and precision == "float":
        raise InputError("float precision runs the exported C, which is sampled: give a sample time",
                         field="precision")
    problems = frequency_problems(study, h)
    if strict and problems:   # the study's own dt and [sampling] H were refused when it was loaded strictly
        fld, msg = problems[0]
        raise InputError(f"{msg} (a warning, an error under strict checking)",
                         field="sample_time" if sample_time is not None else fld)
    for fld, msg in problems:
        logging.getLogger("armgen").warning("field '%s': %s", fld, msg)
    return SamplingChoice(h, prec if h is not None else "double", integrator or sm.integrator,
                          h is not None and prec == "float")
