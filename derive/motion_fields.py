"""A study's ``[trajectory]`` and ``[disturbance]`` tables → motions (:mod:`armgen.derive.motions`).

``[trajectory]`` is one of three kinds (docs/motions.md):

- ``joints`` (+ ``offset``, ``period``): a sum of sinusoids per joint;
- ``file``: a table of samples t, q_d<j> (+ optional dq_d<j>, ddq_d<j>). With both derivative columns: the quintic
  Hermite spline through q, dq, ddq; without: a cubic smoothing spline of q_d with the cut-off ``cutoff`` (Hz)
  (differencing data twice amplifies its rounding by 1/h²). ``period``, if given, says the data repeat with it;
- ``waypoints`` (+ ``times``, or ``velocity``/``acceleration`` limits, default the plant's; ``profile``):
  quintic segments with zero velocity and acceleration at each waypoint, or synchronised trapezoidal-velocity
  segments.

``[disturbance]`` sums what it has: sinusoids (``joints``, ``offset``), ``steps``, band-limited ``noise`` and a
torque ``file`` (t, d<j>, linear between samples).

The table schema is the study's (:data:`armgen.derive.study.STUDY_FIELDS`), passed in as ``S``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from armgen.derive import motions as mo
from armgen.derive.errors import shown
from armgen.derive.fields import FieldTable, check_number, check_numbers, check_table, field_error
from armgen.derive.motion_data import read_samples

#: a desired acceleration above this (rad/s²) is no arm's: data whose spline reaches it carry noise in their
#: derivatives (``armgen check`` warns)
PLAUSIBLE_ACCELERATION = 1000.0


@dataclass(frozen=True)
class TrajectorySpec:
    """What ``[trajectory]`` gives: the motion, its period (s; its duration when it does not repeat), whether it
    repeats, a waypoint motion's shortest segment (s) and the warnings about it."""

    motion: mo.Motion
    period: float
    periodic: bool
    shortest_segment: float | None
    warnings: tuple[tuple[str, str], ...] = ()


def sinusoids(d, n, file, name, S: FieldTable, terms: FieldTable) -> mo.SinusoidSum:
    """The sinusoid sum of the table ``name`` (its ``joints`` and ``offset``; each term's fields: ``terms``)."""
    joints = d.get("joints")
    if joints is None:
        joints = [[] for _ in range(n)]
    if not isinstance(joints, list) or len(joints) != n:
        raise field_error(f"must be a list of {n} lists of terms, one per joint", file, f"{name}.joints")
    out = []
    for j, ts_in in enumerate(joints):
        if not isinstance(ts_in, list):
            raise field_error("must be a list of terms {amplitude, omega, phase, kind}", file, f"{name}.joints[{j}]")
        ts = []
        for k, t in enumerate(ts_in):
            tn = f"{name}.joints[{j}][{k}]"
            t = check_table(t, tn, terms.keys(""), file, terms.required(""))
            kind = terms.value("kind", t)
            if kind not in terms["kind"].choices:
                raise field_error(f"must be sin or cos (got {shown(kind)})", file, f"{tn}.kind")
            ts.append(mo.Sinusoid(*(check_number(terms.value(key, t), file, f"{tn}.{key}", terms[key].low)
                                    for key in ("amplitude", "omega", "phase")), kind))
        out.append(tuple(ts))
    offsets = S.numbers(f"{name}.offset", d, n, file)
    return mo.SinusoidSum(tuple(float(o) for o in offsets), tuple(out))


def trajectory(tr: dict, n: int, file, base: Path | None, plant, S: FieldTable, terms: FieldTable) -> TrajectorySpec:
    """The ``[trajectory]`` table ``tr`` (already checked for its keys) of a study of ``n`` joints."""
    kinds = [k for k in ("joints", "file", "waypoints") if tr.get(k) is not None]
    if len(kinds) != 1:
        raise field_error("must give exactly one of joints (sinusoids), file (samples) or waypoints (got "
                          f"{', '.join(kinds) if kinds else 'none'})", file, "trajectory")
    kind = kinds[0]
    extra = {"joints": ("offset", "period"), "file": ("period", "cutoff"),
             "waypoints": ("times", "velocity", "acceleration", "profile")}[kind]
    for key in tr:
        if key != kind and key not in extra:
            raise field_error(f"does not apply to a trajectory given by {kind} (its fields: {kind}, "
                              f"{', '.join(extra)})", file, f"trajectory.{key}")
    period = tr.get("period")
    if period is not None:
        period = S.number("trajectory.period", tr, file)
    if kind == "joints":
        if period is None:
            raise field_error("missing (required for a trajectory of sinusoids)", file, "trajectory.period")
        return TrajectorySpec(sinusoids(tr, n, file, "trajectory", S, terms), period, True, None)
    if kind == "file":
        return _from_samples(tr, n, file, base, period, S)
    return _from_waypoints(tr, n, file, plant, S)


def _from_samples(tr, n, file, base, period, S) -> TrajectorySpec:
    q_names = [f"q_d{j}" for j in range(1, n + 1)]
    dq_names, ddq_names = [f"dq_d{j}" for j in range(1, n + 1)], [f"ddq_d{j}" for j in range(1, n + 1)]
    data = read_samples(tr["file"], q_names, dq_names + ddq_names, base=base, field="trajectory.file",
                        positional=[["t"] + q_names, ["t"] + q_names + dq_names + ddq_names])
    given = [all(data.has(c) for c in names) for names in (dq_names, ddq_names)]
    partial = [c for c in dq_names + ddq_names if data.has(c)]
    warnings = []
    if all(given):
        motion = mo.hermite_quintic(data.t, data.stack(q_names), data.stack(dq_names), data.stack(ddq_names),
                                    source=f"{data.origin}: quintic Hermite spline through q_d, dq_d, ddq_d",
                                    path=data.path)
    else:
        cutoff = S.number("trajectory.cutoff", tr, file)
        h = float(np.min(np.diff(data.t)))
        if cutoff >= 1 / (2 * h):
            raise field_error(f"must be below the data's Nyquist frequency 1/(2 h) = {1 / (2 * h):.4g} Hz (h = "
                              f"{h:g} s, the shortest sample spacing; got {cutoff:g})", file, "trajectory.cutoff")
        motion = mo.smoothing_cubic(data.t, data.stack(q_names), cutoff,
                                    source=f"{data.origin}: cubic smoothing spline of q_d, cut-off {cutoff:g} Hz",
                                    path=data.path)
        if partial:
            warnings.append(("trajectory.file", f"{data.origin} has {', '.join(partial[:3])}… but not every dq_d<j> "
                             "and ddq_d<j>: they are not used (the motion is the smoothing spline of q_d)"))
    end = float(data.t[-1])
    if period is not None and period > end:
        raise field_error(f"is longer than the data ({end:g} s)", file, "trajectory.period")
    peak = np.abs(motion.values(data.t)[2]).max(axis=1)
    j = int(np.argmax(peak))
    if peak[j] > PLAUSIBLE_ACCELERATION:
        warnings.append(("trajectory.file", f"joint {j + 1}: |ddq_d| reaches {peak[j]:.4g} rad/s², above "
                         f"{PLAUSIBLE_ACCELERATION:g} rad/s² (no arm's joint accelerates so): the data's derivatives "
                         "are probably noise; give dq_d, ddq_d columns or a lower trajectory.cutoff"))
    return TrajectorySpec(motion, period if period is not None else end, period is not None, None, tuple(warnings))


def _limit_vector(tr, key, n, file, plant, S) -> np.ndarray | None:
    if tr.get(key) is not None:
        return S.numbers(f"trajectory.{key}", tr, n, file)
    vals = [getattr(link.limits, key) for link in plant.links]
    return None if any(v is None for v in vals) else np.array(vals, dtype=float)


def _from_waypoints(tr, n, file, plant, S) -> TrajectorySpec:
    pts = tr["waypoints"]
    if not isinstance(pts, list) or len(pts) < 2:
        raise field_error("must be a list of at least 2 waypoints, each a list of n positions", file,
                          "trajectory.waypoints")
    for i, p in enumerate(pts):
        if not isinstance(p, list):
            raise field_error(f"must be a list of {n} positions (got {shown(p)})", file, f"trajectory.waypoints[{i}]")
    points = np.array([S.numbers("trajectory.waypoints", {"waypoints": p}, n, file) for p in pts])
    profile = S.choice("trajectory.profile", tr, file)
    times = tr.get("times")
    if times is not None:
        if tr.get("velocity") is not None or tr.get("acceleration") is not None:
            raise field_error("give either times or velocity/acceleration limits, not both", file, "trajectory.times")
        if not isinstance(times, list) or len(times) != len(points):
            raise field_error(f"must be a list of {len(points)} times, one per waypoint", file, "trajectory.times")
        times = np.array([check_number(x, file, f"trajectory.times[{i}]") for i, x in enumerate(times)])
        if times[0] != 0.0:
            raise field_error(f"must start at 0 s (got {times[0]:g})", file, "trajectory.times[0]")
        bad = np.flatnonzero(~(np.diff(times) > 0))
        if bad.size:
            k = int(bad[0]) + 1
            raise field_error(f"must increase strictly (got {times[k]:g} after {times[k - 1]:g})", file,
                              f"trajectory.times[{k}]")
        blends = np.diff(times) / 3
    else:
        vel = _limit_vector(tr, "velocity", n, file, plant, S)
        acc = _limit_vector(tr, "acceleration", n, file, plant, S)
        if vel is None and acc is None:
            raise field_error("needs times, or velocity and/or acceleration limits (trajectory.velocity, "
                              "trajectory.acceleration, or the plant's joint limits)", file, "trajectory.times")
        if profile == "trapezoidal" and acc is None:
            raise field_error("a trapezoidal profile without times needs acceleration limits", file,
                              "trajectory.acceleration")
        if profile == "quintic":
            durations = mo.quintic_durations(points, vel, acc)
            blends = None
        else:
            durations, blends = mo.trapezoidal_durations(points, vel, acc)
        if np.any(durations <= 0):
            k = int(np.argmin(durations > 0))
            raise field_error(f"waypoints {k} and {k + 1} are the same point: give times for a hold", file,
                              "trajectory.waypoints")
        times = np.concatenate([[0.0], np.cumsum(durations)])
    src = f"{len(points)} waypoints, {profile}"
    motion = (mo.quintic_waypoints(times, points, source=src) if profile == "quintic"
              else mo.trapezoidal_waypoints(times, points, blends, source=src))
    end = float(times[-1])
    return TrajectorySpec(motion, end, False, float(np.min(np.diff(times))))


def disturbance(dist: dict, n: int, file, base: Path | None, S: FieldTable,
                terms: FieldTable) -> mo.Motion:
    """The ``[disturbance]`` table (already checked for its keys): the sum of its parts (module docstring); a
    sinusoid sum alone when it has nothing else (as every study without steps, noise or a file)."""
    parts: list[mo.Motion] = [sinusoids(dist, n, file, "disturbance", S, terms)]
    if dist.get("noise") is not None:
        nz = S.table("disturbance.noise", dist["noise"], file)
        std = S.numbers("disturbance.noise.std", nz, n, file)
        cutoff = S.number("disturbance.noise.cutoff", nz, file)
        seed, comps = (S.integer(f"disturbance.noise.{k}", nz, file) for k in ("seed", "components"))
        parts.append(mo.band_limited_noise(std, cutoff, seed, n, comps))
    st = dist.get("steps")
    if st is not None:
        if not isinstance(st, list) or not st:
            raise field_error("must be a non-empty list of {time (s), size (N m per joint)}", file,
                              "disturbance.steps")
        times, sizes = [], []
        for i, step in enumerate(st):
            name = f"disturbance.steps[{i}]"
            step = check_table(step, name, {"time", "size"}, file, ("time", "size"))
            times.append(check_number(step["time"], file, f"{name}.time", 0.0))
            sizes.append(check_numbers(step["size"], n, file, f"{name}.size"))
        parts.append(mo.steps(times, sizes, n, source=f"{len(times)} torque steps"))
    if dist.get("file") is not None:
        names = [f"d{j}" for j in range(1, n + 1)]
        data = read_samples(dist["file"], names, [], base=base, field="disturbance.file",
                            positional=[["t"] + names])
        parts.append(mo.linear(data.t, data.stack(names), source=f"{data.origin}: torque, linear between samples",
                               path=data.path))
    return parts[0] if len(parts) == 1 else mo.MotionSum(tuple(parts))


def horizon_problem(motion: mo.Motion, horizon: float, what: str) -> str | None:
    """Why ``horizon`` (s) runs past the data of ``motion`` (a table's or the waypoints' end), or None."""
    end = motion.end
    if end is not None and horizon > end * (1 + 1e-12) + 1e-12:
        return f"{horizon:g} s runs past the end of the {what} at {end:g} s"
    return None


__all__ = ["TrajectorySpec", "trajectory", "disturbance", "sinusoids", "horizon_problem"]
