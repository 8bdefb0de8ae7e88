"""Identifying a robot's parameters from a log (``armgen.identify`` and ``armgen identify``).

The pieces are :mod:`armgen.derive.identification`; this module reads the log, holds out data for validation, runs
the fits and writes what they found: a robot file armgen takes as it is (a DH robot TOML with the new values, or a
URDF wrapper with ``[links.X]`` overrides, ``[friction]`` and ``motor_inertia``), a report and a figure of measured
against predicted torque on the held-out samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from armgen.derive.errors import InputError, shown
from armgen.derive.identification import estimate as est
from armgen.derive.identification.consistent import consistent as consistent_set
from armgen.derive.identification.consistent import consistent_fit
from armgen.derive.identification.base import BaseParameters, base_parameters
from armgen.derive.identification.regressor import (body_name, body_physical, joint_name, regressor,
                                                    robot_pi)

HOLD_OUT = 0.2
MIN_PAYLOAD_MASS = 1e-6     # kg: the consistent payload's mass bound (a body needs a mass for its centre of mass)
HEADER = "Written by armgen identify"


def _as_robot(robot):
    """A derive-level Robot from a name, path, :class:`armgen.Robot` or derive Robot."""
    from armgen.derive.mechanics.robot import Robot as Core, load_robot
    if isinstance(robot, Core):
        return robot
    inner = getattr(robot, "spec", None)
    if isinstance(inner, Core):
        return inner
    if isinstance(robot, (str, Path)):
        return load_robot(robot)
    raise InputError(f"must be a robot name, file or armgen.Robot (got {shown(robot)})", field="robot")


@dataclass
class Identification:
    """What ``armgen.identify`` found.

    ``names`` the full parameter names (π, :mod:`armgen.derive.identification.regressor`), ``base`` the base
    parameters, ``beta``/``se`` their weighted least-squares estimates and standard errors, ``beta_prior`` the input
    robot's values; ``pi`` the physically consistent full set (with ``payload``: the payload's ten and the
    friction; None with ``consistent=False``), ``pi_prior`` the input robot's; ``validation``: held-out ``t``,
    measured ``tau`` and predicted ``tau_pred`` (N x n) and the per-joint RMS error ``rms``; ``how`` says how the
    samples were conditioned; ``files`` what was written."""

    robot: object
    names: tuple
    base: BaseParameters
    beta: np.ndarray
    se: np.ndarray
    beta_prior: np.ndarray
    pi: np.ndarray | None
    pi_prior: np.ndarray
    validation: dict
    how: str
    status: str = ""
    files: list = field(default_factory=list)
    payload: str | None = None      # the link a payload was identified on (``beta`` and ``pi``: its ten
    #                                 parameters, then viscous and Coulomb friction per joint)

    @property
    def relative_se(self) -> np.ndarray:
        return self.se / np.maximum(np.abs(self.beta), 1e-300)

    def report(self) -> str:
        """The report: base parameters (estimate, standard error, input robot's value, ratio), then the consistent
        full set against the input robot, then the held-out RMS torque error per joint."""
        r = self.robot
        lines = [f"armgen identify: {r.name} ({self.base.rank} base parameters of {len(self.names)})",
                 f"samples: {self.how}", "",
                 "base parameters (weighted least squares)",
                 f"{'#':>3}  {'estimate':>13}  {'std error':>11}  {'rel se':>8}  {'input robot':>13}  combination"]
        for k in range(self.base.rank):
            lines.append(f"{k + 1:>3}  {self.beta[k]:>13.6g}  {self.se[k]:>11.4g}  {self.relative_se[k]:>8.2%}  "
                         f"{self.beta_prior[k]:>13.6g}  {self.base.combination(k)}")
        if self.pi is not None and self.payload is not None:
            lines += ["", f"physically consistent payload and friction ({self.status}; the robot file's), beside the "
                      "least squares", f"{'parameter':<28}  {'estimate':>13}  {'least squares':>13}  "
                      f"{'input robot':>13}"]
            for name, v, b, p in zip(self.names, self.pi, self.beta, self.pi_prior):
                lines.append(f"{name:<28}  {v:>13.6g}  {b:>13.6g}  {p:>13.6g}")
        elif self.pi is not None:
            lines += ["", f"physically consistent full set ({self.status})",
                      f"{'parameter':<28}  {'estimate':>13}  {'input robot':>13}"]
            for name, v, p in zip(self.names, self.pi, self.pi_prior):
                lines.append(f"{name:<28}  {v:>13.6g}  {p:>13.6g}")
        v = self.validation
        lines += ["", f"held-out torque ({v['source']}, {len(v['t'])} samples): RMS error / RMS torque per joint"]
        for j in range(r.n):
            lines.append(f"  joint {j + 1}: {v['rms'][j]:.4g} / {v['rms_tau'][j]:.4g} N m")
        return "\n".join(lines) + "\n"

    def robot_data(self) -> dict:
        """The identified robot as the parsed TOML of a robot file (a DH robot file, or a URDF wrapper)."""
        if self.payload is not None:
            return _payload_data(self.robot, self.payload, self.beta if self.pi is None else self.pi)
        if self.pi is None:
            raise InputError("the robot file needs the physically consistent fit (consistent=True)", field="out")
        return _robot_data(self.robot, self.pi, self.names, self.base)

    def figure(self):
        """Measured against predicted torque per joint on the held-out samples."""
        from armgen.runtime.figures import new_figure
        v, n = self.validation, self.robot.n
        fig = new_figure(8.0, 1.6 * n + 0.6)
        axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
        for j, ax in enumerate(axes):
            ax.plot(v["t"], v["tau"][:, j], lw=0.8, label="measured")
            ax.plot(v["t"], v["tau_pred"][:, j], lw=0.8, ls="--", label="predicted")
            ax.set_ylabel(f"τ{j + 1} (N m)")
        axes[0].legend(loc="upper right", fontsize=7)
        axes[0].set_title(f"{self.robot.name}: held-out torque, measured and predicted by the identified model")
        axes[-1].set_xlabel("t (s)")
        fig.tight_layout()
        return fig


def _payload_data(robot, link: str, beta) -> dict:
    """The input robot with the identified payload on ``link`` and the identified friction."""
    from armgen.derive.identification.consistent import pseudo_inertia
    from armgen.derive.identification.regressor import link_placement, moved_matrix
    pl = np.asarray(beta[:10], float)
    if not (pl[0] > 0 and np.linalg.eigvalsh(pseudo_inertia(pl))[0] >= 0):
        raise InputError(f"the identified payload on {link} is not physical (mass {pl[0]:.4g} kg, pseudo-inertia not "
                         "positive semidefinite): no robot file written; excite the wrist more", field="out")
    m, c, I = body_physical(pl)
    n = robot.n
    fr = np.asarray(beta[10:], float).reshape(n, 2)
    if robot.is_urdf:
        data = _wrapper_base(robot)
        data["payload"] = {"link": link, "mass": m, "com": list(c), "inertia": list(I)}
        data["friction"] = {joint_name(robot, i): {"viscous": max(float(fv), 0.0), "coulomb": max(float(fc), 0.0),
                                                   "smoothing": robot.links[i].smoothing}
                            for i, (fv, fc) in enumerate(fr)}
        return data
    pi = robot_pi(robot)
    b, R, p = link_placement(robot, link)
    pi[10 * b:10 * b + 10] += moved_matrix(R, p) @ pl
    pi[10 * n:].reshape(n, 3)[:, :2] = np.maximum(fr, 0.0)
    return _robot_data(robot, pi, None, None)


def _wrapper_base(robot) -> dict:
    """The parsed wrapper TOML of a URDF robot (a bare URDF: a wrapper naming it), its URDF path made absolute."""
    from armgen.derive.files import read_toml
    wrapper = Path(robot.source).suffix.lower() == ".toml"
    data = dict(read_toml(Path(robot.source))) if wrapper else {}
    if not wrapper or isinstance(data.get("urdf"), str):
        data["urdf"] = str(Path(robot.urdf).resolve())
    data["name"] = f"{robot.name}_identified"
    return data


def _robot_data(robot, pi, names, base) -> dict:
    from armgen.derive.mechanics.robot_edit import robot_to_dict
    n = robot.n
    bodies = [body_physical(pi[10 * i:10 * i + 10]) for i in range(n)]
    joints = [pi[10 * n + 3 * i:10 * n + 3 * i + 3] if len(pi) > 10 * n else np.zeros(3) for i in range(n)]
    if not robot.is_urdf:
        data = robot_to_dict(robot)
        data["name"] = f"{robot.name}_identified"
        for l, link, (m, c, I), (fv, fc, ia) in zip(data["links"], robot.links, bodies, joints):
            l["mass"], l["com"], l["inertia"] = m, list(c), list(I)
            l["friction"] = {"viscous": float(fv), "coulomb": float(fc), "smoothing": link.smoothing}
            l["motor_inertia"] = float(ia)
            lim = {k: getattr(link.limits, k) for k in ("lower", "upper", "velocity", "effort", "acceleration")
                   if getattr(link.limits, k) is not None}
            if lim:
                l["limits"] = lim
        return data
    from armgen.derive.identification.regressor import body_barycentric
    from armgen.derive.mechanics.urdf import read_urdf
    data = _wrapper_base(robot)
    overrides = {str(k): dict(v) for k, v in (data.get("links") or {}).items()}
    uf = read_urdf(robot.urdf)
    for i, link in enumerate(robot.links):
        first = link.frame.links[0]
        own = uf.links.get(first)
        ov = overrides.get(first, {})
        mass = ov.get("mass", own.mass if own else 0.0)
        com = ov.get("com", own.com if own else [0.0] * 3)
        inertia = ov.get("inertia", own.inertia if own else [0.0] * 6)
        rest = body_barycentric(link.mass, link.com, link.inertia) - body_barycentric(mass, com, inertia)
        m, c, I = body_physical(pi[10 * i:10 * i + 10] - rest)
        if not m > 0:
            raise InputError(f"the identified body {body_name(robot, i)} ({pi[10 * i]:.4g} kg) is lighter than the "
                             f"URDF links lumped into it besides {first}: no [links.{first}] override gives it",
                             field="out")
        overrides[first] = {"mass": m, "com": list(c), "inertia": list(I)}
    data["links"] = overrides
    data["friction"] = {joint_name(robot, i): {"viscous": float(fv), "coulomb": float(fc),
                                               "smoothing": robot.links[i].smoothing}
                        for i, (fv, fc, _) in enumerate(joints)}
    data["motor_inertia"] = {joint_name(robot, i): float(ia) for i, (_, _, ia) in enumerate(joints)}
    return data


def identify(robot, data, *, validate=None, out: str | Path | None = None, cutoff: float = est.DEFAULT_CUTOFF,
             friction: bool = True, consistent: bool = True, payload: str | None = None,
             torque: str = "auto") -> Identification:
    """Identify ``robot``'s parameters from the log ``data`` (a CSV path, a DataFrame or rows: columns ``t``,
    ``q<j>``, ``tau<j>``, optional ``dq<j>``, ``ddq<j>``, ``q_meas<j>``; :mod:`armgen.derive.identification.estimate`
    says how they are used and filtered, by a zero-phase Butterworth low-pass at ``cutoff`` Hz where velocities or
    accelerations are missing). ``torque``: ``"held"`` where τ_k is held over [t_k, t_{k+1}) (a commanded torque,
    as in armgen's sampled simulate CSV), ``"sampled"`` where it is measured at t_k, ``"auto"`` (the default): held
    where the log has ``q_meas`` columns (the sampled CSV's), else sampled.

    The base parameters are fitted by weighted least squares with standard errors and, with ``consistent`` (the
    default), a physically consistent full set nearest the data; ``friction=False`` leaves the friction and motor
    columns out. The fit uses all of ``data`` when ``validate`` (another log) is given, else its first 80 %, and the
    held-out samples give the validation. With ``out`` (a ``.toml`` path), writes the identified robot file there,
    the report beside it (``<stem>.report.txt``) and the figure (``<stem>.validation.png``); a file at ``out`` that
    armgen identify did not write is never replaced.

    With ``payload`` (a link the chain moves, e.g. ``"tool0"``), the arm is taken as known (the input robot's
    bodies and motor inertia) and only a rigid payload's ten parameters on that link (in its frame) and each joint's
    viscous and Coulomb friction are fitted: least squares with standard errors and, with ``consistent``, the
    physically consistent estimate (the payload's pseudo-inertia positive semidefinite, its mass ≥ 1e-6 kg, friction
    ≥ 0; the full fit's :func:`~armgen.derive.identification.consistent.consistent_fit`); the robot file is then the
    input robot with that ``[payload]`` and ``[friction]`` (from the consistent estimate, or with
    ``consistent=False`` from the least squares when that is physical).

    Raises :class:`InputError` for bad data: missing columns, NaN, non-monotonic time, too few samples, a joint that
    does not move, or an excitation that leaves base parameters undetermined (named)."""
    core = _as_robot(robot)
    n = core.n
    est.check_torque(torque)
    if out is not None:
        out = _check_out(out)
        if not consistent and payload is None:
            raise InputError("a robot file needs the physically consistent fit: consistent=True, or no out",
                             field="out")
    if payload is not None:
        from armgen.derive.identification.regressor import link_placement
        if not isinstance(payload, str):
            raise InputError(f"must be a link's name (got {shown(payload)})", field="payload")
        placement = link_placement(core, payload)
    reg = regressor(core, bool(friction) or payload is not None)
    base = base_parameters(reg)
    smoothing = [l.smoothing for l in core.links]
    fit_log = est.condition(est.read_log(data, n), n, cutoff, smoothing, torque)
    if validate is not None:
        val_log = est.condition(est.read_log(validate, n, field_name="validate"), n, cutoff, smoothing, torque)
        source = f"validate {val_log.origin}"
    else:
        split = fit_log.t[0] + (1 - HOLD_OUT) * (fit_log.t[-1] - fit_log.t[0])
        val_log, fit_log = fit_log.part(fit_log.t > split), fit_log.part(fit_log.t <= split)
        source = f"the last {HOLD_OUT:.0%} of {fit_log.origin}"
    pi_prior = robot_pi(core, reg.friction)
    if payload is not None:
        base, pi_prior, stack = _payload_problem(core, reg, placement, pi_prior)
    else:
        def stack(log, every=False):
            return est.stacked_base(reg, base, log, every=every)
    W, y, joint, sample = stack(fit_log)
    if W.shape[0] < 2 * base.rank:
        raise InputError(f"too short: {len(fit_log.t)} samples after filtering and decimation; the fit of "
                         f"{base.rank} base parameters needs at least {math.ceil(2 * base.rank / n)}",
                         file=fit_log.origin)
    first, R0 = est.unweighted(W, y)
    missing = est.not_excited(R0)
    if missing:
        shown_names = ", ".join(base.combination(k) if len(base.combination(k)) < 60 else base.names[base.independent[k]]
                                for k in missing[:6])
        raise InputError(f"the motion does not excite {len(missing)} of the {base.rank} base parameters "
                         f"({shown_names}{', …' if len(missing) > 6 else ''}): use an excitation motion "
                         "(armgen excite)", file=fit_log.origin)
    ls = est.least_squares(W, y, joint, n, first, sample)
    pi = status = None
    if consistent and payload is None:
        pc = consistent_set(base, n, bool(friction), ls, pi_prior)
        pi, status = pc.pi, pc.status
    elif consistent:
        P = len(base.names)
        pc = consistent_fit(np.eye(P), ls, pi_prior, bodies=[0], nonnegative=range(10, P),
                                min_mass=MIN_PAYLOAD_MASS)
        pi, status = pc.pi, pc.status
    Wv, yv, jv, _ = stack(val_log, every=True)
    pred = Wv @ ls.beta
    offset = yv - (val_log.tau.reshape(-1))        # the known arm's share (payload mode), else 0
    rows = np.ones(len(yv), bool) if val_log.use is None else val_log.use.reshape(-1)
    tau_v, pred_v = yv - offset, pred - offset
    validation = {"t": val_log.t, "tau": tau_v.reshape(-1, n), "tau_pred": pred_v.reshape(-1, n),
                  "rms": est.joint_rms((pred - yv)[rows], jv[rows], n),
                  "rms_tau": est.joint_rms(tau_v[rows], jv[rows], n), "source": source, "origin": fit_log.origin}
    result = Identification(core, base.names, base, ls.beta, ls.se, base.beta(pi_prior), pi, pi_prior, validation,
                            fit_log.how, status or "", payload=payload)
    if out is not None:
        _write(result, out)
    return result


def _payload_problem(core, reg, placement, pi_prior):
    """(base parameters of the payload problem, its prior, the stacking function): unknowns the payload's ten
    parameters in its link's frame and each joint's viscous and Coulomb friction; the known arm's torques are
    taken off τ."""
    from armgen.derive.identification.base import BaseParameters
    from armgen.derive.identification.regressor import BODY_PARAMETERS, moved_matrix
    n = core.n
    b, R, p = placement
    M = moved_matrix(R, p)
    fric = [10 * n + 3 * i + k for i in range(n) for k in (0, 1)]
    known = np.array(pi_prior, float)
    known[fric] = 0.0
    names = tuple(f"payload.{x}" for x in BODY_PARAMETERS) + tuple(reg.names[k] for k in fric)
    base = BaseParameters(names, tuple(range(len(names))), (), np.zeros((len(names), 0)))
    prior = np.concatenate([np.zeros(10), np.asarray(pi_prior)[fric]])

    def stack(log, every=False):
        Y = reg.stacked(log.q, log.dq, log.ddq)
        X = np.column_stack([Y[:, 10 * b:10 * b + 10] @ M, Y[:, fric]])
        return est.fit_rows(log, X, log.tau.reshape(-1) - Y @ known, every=every)
    return base, prior, stack


def _check_out(out, header: str = HEADER, suffixes=(".report.txt", ".validation.png")) -> Path:
    """``out`` as a Path to write: a ``.toml`` path whose file (and the files beside it with ``suffixes``) is absent,
    or a regular file starting with ``# <header>``; anything else is refused, naming it."""
    if not isinstance(out, (str, Path)) or not str(out):
        raise InputError(f"must be a .toml path (got {shown(out)})", field="out")
    out = Path(out)
    if out.suffix != ".toml":
        raise InputError(f"must end in .toml (got {shown(str(out))})", field="out")
    command = header.removeprefix("Written by ")
    for p in (out, *(out.with_suffix(s) for s in suffixes)):
        if p.is_symlink() or (p.exists() and not p.is_file()):
            raise InputError(f"is not a regular file: {command} does not replace it", file=str(p))
    if out.exists():
        try:
            head = out.read_text(encoding="utf-8", errors="replace")[:200]
        except OSError as exc:
            raise InputError(f"cannot be read ({exc.strerror})", file=str(out)) from None
        if not head.startswith(f"# {header}"):
            raise InputError(f"exists and was not written by {command}: it is not replaced (choose another --out)",
                             file=str(out))
    return out


def _write(result: Identification, out: Path) -> None:
    from armgen.runtime.figures import save_png
    from armgen.runtime.results import write_text
    from armgen.runtime.sweep.study_writer import to_toml
    out.parent.mkdir(parents=True, exist_ok=True)
    data = result.robot_data()
    header = (f"{HEADER}: robot {result.robot.name} identified from {result.validation['origin']} "
              f"({result.base.rank} base parameters; report: {out.with_suffix('.report.txt').name})")
    report = out.with_suffix(".report.txt")
    write_text(report, result.report())
    fig_path = save_png(result.figure(), out.with_suffix(".validation.png"))
    write_text(out, to_toml(data, header))
    result.files = [out, report, fig_path]
