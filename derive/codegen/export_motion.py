"""The desired motion and disturbance of an export's example (``main.c``, :mod:`armgen.derive.codegen.export`): a
motion that is a sum of sinusoids (:func:`armgen.derive.motions.closed_form_sum`) is compiled in as its terms
(:func:`sinusoid_terms`, C literals), any other (waypoints, data) is read from the motion table
:data:`TABLE_FILE`, sampled at every t_k = k h (:func:`motion_table`, :func:`table_text`).
"""

from __future__ import annotations

import math

import numpy as np

from armgen.derive.codegen.cemit import c_literal
from armgen.derive.motions import closed_form_sum
from armgen.derive.study import Study

#: the file of an export whose study's motion has data: q_d, dq_d, ddq_d and d at every sample, read by main.c
TABLE_FILE = "trajectory.csv"


def motion_table(study: Study) -> bool:
    """Whether the example reads its motion from :data:`TABLE_FILE`: the trajectory or the disturbance is not a
    sum of sinusoids (:func:`armgen.derive.motions.closed_form_sum`)."""
    return closed_form_sum(study.trajectory) is None or closed_form_sum(study.disturbance) is None


def table_samples(study: Study, sample_time: float) -> int:
    """The rows of the example's motion table: every t_k = k h up to the study's horizon (and the data's end)."""
    end = min(x for x in (study.horizon, study.trajectory.end, study.disturbance.end) if x is not None)
    return int(math.floor(end / sample_time + 1e-9)) + 1


def table_text(study: Study, sample_time: float) -> tuple[str, str]:
    """(header, CSV text) of :data:`TABLE_FILE`: t, q_d<j>, dq_d<j>, ddq_d<j>, d<j> at t_k = k h (17 significant
    digits: the doubles armgen's sampled loop evaluates)."""
    n = study.n
    t = np.arange(table_samples(study, sample_time)) * sample_time
    des, d = study.trajectory.values(t), study.disturbance.values(t)[0]
    header = ",".join(["t"] + [f"{c}{j}" for c in ("q_d", "dq_d", "ddq_d", "d") for j in range(1, n + 1)])
    rows = np.column_stack([t, des[0].T, des[1].T, des[2].T, d.T])
    body = "\n".join(",".join(repr(float(v)) for v in r) for r in rows)
    return header, f"{header}\n{body}\n"


def sinusoid_terms(motion, precision: str) -> list[dict]:
    """Per joint: offset and terms as C literals (for the example's trajectory and disturbance; none for a motion
    the example reads from its table)."""
    ss = closed_form_sum(motion)
    if ss is None:
        return []
    lit = lambda x: c_literal(x, precision)  # noqa: E731
    out = []
    for j, terms in enumerate(ss.joints):
        out.append({"offset": lit(ss.offsets[j]),
                    "terms": [{"a": lit(t.amplitude), "w": lit(t.omega), "phase": lit(t.phase),
                               "aw": lit(t.amplitude * t.omega), "aww": lit(t.amplitude * t.omega**2),
                               "kind": t.kind} for t in terms]})
    return out
