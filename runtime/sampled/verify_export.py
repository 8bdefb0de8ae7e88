"""Export verification: run the controller an export writes as a sampled loop on the study's plant.

``armgen export`` renders the folder, builds its C for the host and runs it (:func:`verify_export`) every h
seconds on the study's continuous plant (:mod:`armgen.runtime.sampled.loop`: friction and disturbance, the plant
integrated from sample to sample), beside the uncompensated loop (computed torque alone, the CasADi law) at the
same sample time. The export is

- "verified" (README: ``verified: true``) when its loop runs the whole horizon and stays within the torque
  bounds: peak |τ_j| over every sample and the total variation of τ_j over the window at most
  ``torque_bound_ratio`` (the study's ``[sampling]``, default 3) times the uncompensated loop's, every joint; for a
  joint with an effort limit, peak |τ_j| within it, and the ratio bounds only where the uncompensated loop's peak is
  at least ``torque_floor`` (default 0.01) of it;
- "failed" (``verified: false``) when the loop diverges (a state or torque not finite, the exported step
  returning an error, the plant not integrable under the held torque) or breaks a torque bound: the reason names
  the time;
- "unknown" (``verified: unknown``) when the check was skipped (``--no-verify``).

The window is the last period of the verification horizon (default the study's horizon), the window the
folder's ``./example T`` reports its rms error over. :func:`export_verified` writes the folder with the outcome
in its README.md and manifest.json; an export that is not verified never replaces a verified folder without
``force`` (:func:`export_status` reads a folder's status from its manifest).
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from armgen.derive.control import registry
from armgen.derive.errors import InputError
from armgen.derive.files import TEXT_LIMIT, read_bounded
from armgen.derive.codegen.export import (DEFAULT_SAMPLE_TIME, EXPORT_GENERATOR, UNVERIFIED, ExportResult,
                                          export_file_names, render_export, write_export)
from armgen.derive.codegen.export_motion import motion_table
from armgen.derive.codegen.fmu import FmuSources, fmu_file_names, render_fmu, write_fmu_export
from armgen.derive.codegen.outfolder import MANIFEST, check_writable, manifest_intact
from armgen.derive.study import Study

from armgen.runtime.sampled.loop import SampledLoop, integrate_sampled
from armgen.runtime.sampled.sampling import SamplingChoice
from armgen.runtime.sampled.law import exported_law
from armgen.runtime.loops import SchemeResult, horizon_window


@dataclass
class Verification:
    """The outcome of :func:`verify_export`. ``status``: "verified", "failed" or "unknown" (the manifest's
    words; :data:`armgen.derive.codegen.export.README_VERIFIED` the README's); ``reason`` says why it is not "verified";
    ``t`` (s) the time the reason names; ``result`` and ``reference`` are the exported controller's and the
    uncompensated sampled runs."""

    status: str
    reason: str | None = None
    t: float | None = None
    sample_time: float | None = None
    precision: str = "double"
    horizon: float | None = None
    window: tuple[float, float] | None = None
    ratio: float | None = None
    result: SchemeResult | None = None
    reference: SchemeResult | None = None
    lines: list[str] = field(default_factory=list)

    def as_dict(self) -> dict:
        """What the export's README and manifest state (``verification`` of
        :func:`armgen.derive.codegen.export.render_export`): status, reason, the time named, the settings, the table."""
        if self.status == "unknown":
            return {**UNVERIFIED, "reason": self.reason or UNVERIFIED["reason"]}
        return {"status": self.status, "reason": self.reason, "t": self.t, "sample_time": self.sample_time,
                "precision": self.precision, "horizon": self.horizon, "torque_bound_ratio": self.ratio,
                "lines": self.lines}


def verify_export(study: Study, controller: str, files: dict[str, str], precision: str, sample_time: float, *,
                  horizon: float | None = None, progress: bool = False, quiet: bool = True) -> Verification:
    """Run the export ``files`` (name → text; its C is what runs) of ``controller`` as a sampled loop on the
    study's plant for ``horizon`` s (default the study's), and the uncompensated loop beside it; judge it
    (module docstring). Raises :class:`InputError` for a horizon shorter than one period (``verify_horizon``)."""
    T = study.horizon if horizon is None else float(horizon)
    if not (np.isfinite(T) and (study.period <= T or not study.periodic) and T > 0):
        raise InputError(f"must be a finite number of seconds, at least one period of the trajectory "
                         f"({study.period:g} s; got {T:g})", field="verify_horizon")
    from armgen.derive.motion_fields import horizon_problem
    past = horizon_problem(study.trajectory, T, "desired motion's data")
    if past:
        raise InputError(past, field="verify_horizon")
    _, window = horizon_window(study, T)   # the last period: the window of the folder's ./example T
    scheme, reference = registry.scheme_of(controller), registry.REFERENCE_SCHEME
    law = exported_law(study, scheme, precision, sample_time, files=files, quiet=quiet)
    runs = {}
    for name, lw in ((scheme, law), (reference, None)):
        # the export's law where given; the reference's the CasADi law in double
        loop = SampledLoop(study, name, SamplingChoice(sample_time, integrator=study.sampling.integrator), law=lw,
                           quiet=quiet)
        runs[name] = integrate_sampled(study, loop, horizon=T, progress=progress)
    v = Verification("verified", None, None, sample_time, precision, T, window, study.sampling.torque_bound_ratio,
                     runs[scheme], runs[reference])
    res, ref = v.result, v.reference
    if res.error is not None:
        v.status, v.t = "failed", res.t_fail
        v.reason = res.error
    elif ref.error is not None:
        v.status, v.t = "failed", ref.t_fail
        v.reason = f"the uncompensated reference loop failed at t = {ref.t_fail:.6g} s ({ref.error}): no torque bound"
    else:
        broken = torque_bound_violation(res, ref, v.ratio, window, study.plant.efforts, study.sampling.torque_floor)
        if broken is not None:
            v.status, (v.reason, v.t) = "failed", broken
    v.lines = comparison_lines(v, controller)
    return v


def torque_bound_violation(res: SchemeResult, ref: SchemeResult, ratio: float, window: tuple[float, float],
                           efforts=None, floor: float = 0.0) -> tuple[str, float] | None:
    """(reason, time) of the first torque bound ``res`` breaks, or None: peak |τ_j| over every sample above
    ``ratio`` × the reference's (time: the first sample above), or the total variation of τ_j over ``window``
    above ``ratio`` × the reference's (time: where the running variation passes it). For a joint with an effort
    limit (``efforts``, N m; None where unknown): |τ_j| above the limit, and the two ratio bounds only when the
    reference's peak |τ_j| is at least ``floor`` × the limit."""
    s = res.samples
    H = res.sample_time
    found = []
    efforts = list(efforts) if efforts is not None else [None] * s.tau.shape[1]
    for j in range(s.tau.shape[1]):
        effort = efforts[j]
        if effort is not None:
            over = np.flatnonzero(np.abs(s.tau[:, j]) > effort)
            if over.size:
                found.append((float(s.t[over[0]]), f"peak |tau{j + 1}| = {res.metrics.peak_tau[j]:.4g} N m exceeds "
                                                    f"joint {j + 1}'s effort limit {effort:g} N m"))
            if ref.metrics.peak_tau[j] < floor * effort:
                continue   # a torque this small against the limit says nothing of chattering, whatever its ratio
        bound = ratio * ref.metrics.peak_tau[j]
        over = np.flatnonzero(np.abs(s.tau[:, j]) > bound)
        if over.size:
            found.append((float(s.t[over[0]]), f"peak |tau{j + 1}| = {res.metrics.peak_tau[j]:.4g} N m exceeds "
                                                f"{ratio:g} x the uncompensated loop's {ref.metrics.peak_tau[j]:.4g} N m"))
        w = (s.t >= window[0] - 0.5 * H) & (s.t <= window[1] + 0.5 * H)
        tv = np.cumsum(np.abs(np.diff(s.tau[w, j])))
        bound = ratio * ref.metrics.tv_tau[j]
        over = np.flatnonzero(tv > bound)
        if over.size:
            found.append((float(s.t[w][over[0] + 1]),
                          f"the total variation of tau{j + 1} over [{window[0]:.4g}, {window[1]:.4g}] s = "
                          f"{res.metrics.tv_tau[j]:.4g} N m exceeds {ratio:g} x the uncompensated loop's "
                          f"{ref.metrics.tv_tau[j]:.4g} N m"))
    if not found:
        return None
    t, text = min(found)
    return f"{text} (first at t = {t:.6g} s)", t


def comparison_lines(v: Verification, controller: str) -> list[str]:
    """E_p, E_v, peak |τ| and TV of τ per joint, the export beside the uncompensated loop (3 significant
    digits), with the settings of the check: the table ``armgen export`` prints and the README keeps."""
    lines = [f"sampled every {v.sample_time:g} s ({v.precision}), {v.horizon:.4g} s, window [{v.window[0]:.4g}, "
             f"{v.window[1]:.4g}] s, torque bounds {v.ratio:g} x uncompensated",
             f"{'loop':<22}{'joint':>6}{'E_p (rad^2)':>13}{'E_v ((rad/s)^2)':>17}{'peak |tau| (N m)':>18}"
             f"{'TV of tau (N m)':>17}"]
    for name, r in ((f"{controller} (exported C)", v.result), ("uncompensated", v.reference)):
        if r.metrics is None:
            lines.append(f"{name:<22}  failed at t = {r.t_fail:.6g} s")
            continue
        m = r.metrics
        for j in range(len(m.Ep)):
            lines.append(f"{name if j == 0 else '':<22}{j + 1:>6}{m.Ep[j]:>13.3g}{m.Ev[j]:>17.3g}{m.peak_tau[j]:>18.3g}"
                         f"{m.tv_tau[j]:>17.3g}")
    return lines


def export_sampling(study: Study, sample_time: float | None = None, precision: str | None = None, *,
                    strict: bool = False) -> tuple[float, str]:
    """(h, precision) of an export: each from the argument (the command line), else the study's ``[sampling]``,
    else 0.001 s and double. A trajectory or disturbance frequency above 1/(10 h) is a warning on the ``armgen``
    logger, under ``strict`` an :class:`InputError` (:func:`armgen.derive.study.frequency_problems`)."""
    from armgen.derive.study import frequency_problems
    h = sample_time if sample_time is not None else study.sampling.sample_time
    h = DEFAULT_SAMPLE_TIME if h is None else float(h)
    if math.isfinite(h) and h > 0:   # a bad h is render_export's to refuse, by name
        for fld, msg in frequency_problems(study, h, grid=False):
            if strict:
                raise InputError(f"{msg} (a warning, an error under strict checking)",
                                 field="sample_time" if sample_time is not None else fld)
            logging.getLogger("armgen").warning("field '%s': %s", fld, msg)
    return h, (precision or study.sampling.precision)


def export_status(folder: str | Path) -> str | None:
    """The verification status ("verified", "failed", "unknown") of the armgen export in ``folder``, from its
    manifest.json (None when the folder holds none, or one that is not intact). The one place that reads it."""
    try:
        manifest = json.loads(read_bounded(Path(folder) / MANIFEST, TEXT_LIMIT, "manifest").decode("utf-8"))
    except (OSError, ValueError, RecursionError):  # InputError: a special or huge file
        return None
    if not manifest_intact(manifest) or manifest.get("generator") != EXPORT_GENERATOR:
        return None
    status = (manifest.get("verification") or {}).get("status")
    return status if isinstance(status, str) else None


@dataclass
class ExportOutcome:
    """What :func:`export_verified` did: the export (None when not written), its verification, and why it
    was not written (an unverified export over a verified folder without ``force``)."""

    result: ExportResult | None
    verification: Verification
    refused: str | None = None
    precision: str = "double"
    sample_time: float = DEFAULT_SAMPLE_TIME

    @property
    def status(self) -> str:
        """"verified", "failed" (the loop diverged or broke a torque bound) or "unknown" (not checked)."""
        return self.verification.status

    def summary(self) -> str:
        """What ``armgen export`` prints: the verification table, the folder and its files, the library's size
        and operation count, the verification's outcome (or why nothing was written)."""
        from armgen.derive.codegen.export import README_VERIFIED
        v, res = self.verification, self.result
        lines = list(v.lines)
        if res is None:  # refused: the caller says why (``refused``)
            return "\n".join(lines)
        lines.append(f"wrote {res.out}/: {', '.join(res.files)}")
        if res.overwritten:
            lines.append(f"overwrote your files (--force): {', '.join(res.overwritten)}")
        if res.removed:
            lines.append(f"removed armgen's files of the previous set (unchanged since): {', '.join(res.removed)}")
        lines.append(f"library {res.prefix}.c + {res.prefix}.h: {res.library_bytes / 1024:.1f} KB of C, "
                     f"{res.flops['total']} floating-point operations per step ({self.precision}, "
                     f"h = {self.sample_time:g} s)")
        lines.append(f"verified: {README_VERIFIED[v.status]}" + (f" ({v.reason})" if v.reason else ""))
        return "\n".join(lines)


def build_fmu_binary(fmu: FmuSources) -> bytes:
    """The host's shared library of an FMU's sources (:func:`armgen.runtime.compiled.build_library`, C99, the
    compiler flags of the build cache, the FMI headers of :func:`armgen.derive.codegen.fmu.fmi_headers`), built in
    a temporary folder; :class:`BuildError` naming the compiler when it fails."""
    import tempfile
    from armgen.derive.codegen.fmu import fmi_headers
    from armgen.runtime.compiled import build_library, compile_flags
    with tempfile.TemporaryDirectory(prefix="armgen-fmu-") as tmp:
        folder = Path(tmp)
        for name, text in {**fmi_headers(fmu.fmi), **fmu.sources}.items():
            (folder / name).write_text(text, encoding="utf-8")
        target = folder / Path(fmu.binary).name
        build_library([folder / n for n in sorted(fmu.sources) if n.endswith(".c")], target,
                      flags=[*compile_flags(), "-std=c99"], include=[folder])
        return target.read_bytes()


def export_verified(study: Study, controller: str, out: str | Path, *, precision: str, sample_time: float,
                    verify: bool = True, horizon: float | None = None, force: bool = False,
                    progress: bool = False, quiet: bool = True, target: str = "c",
                    fmi: int | None = None) -> ExportOutcome:
    """Render the export of ``controller``, verify it (unless ``verify`` is false) and write it into ``out``
    (:func:`armgen.derive.codegen.export.write_export`: only its own files, atomically; for ``target`` "fmu" the
    FMI ``fmi`` FMU of the same C, :mod:`armgen.derive.codegen.fmu`) with the outcome in README.md and
    manifest.json — unless ``out`` holds a verified export and this one is not verified and ``force`` is false (then
    nothing is written and ``refused`` says why). ``out`` is checked before anything is computed."""
    prefix = f"{study.name}_{controller}"
    names = fmu_file_names(prefix) if target == "fmu" else export_file_names(prefix, motion_table(study))
    out = check_writable(out, names, force=force)
    texts, info = render_export(study, controller, precision, sample_time)
    fmu = render_fmu(texts, info, fmi) if target == "fmu" else None   # the host's platform name, before the run
    v = verify_export(study, controller, texts, precision, sample_time, horizon=horizon, progress=progress,
                      quiet=quiet) if verify else Verification("unknown", "skipped (--no-verify)")
    if not force and v.status != "verified" and export_status(out) == "verified":
        return ExportOutcome(None, v, f"{out} holds a verified export and this one is {v.status}: it was not "
                                      "replaced (use --force to replace it)", precision, sample_time)
    if fmu is not None:
        fmu = render_fmu(texts, info, fmi, v.as_dict())   # its description states the verification
        res = write_fmu_export(out, fmu, build_fmu_binary(fmu), info, study, controller, precision, sample_time,
                               force=force, verification=v.as_dict())
    else:
        res = write_export(out, texts, info, study, controller, precision, sample_time, force=force,
                           verification=v.as_dict())
    return ExportOutcome(res, v, None, precision, sample_time)
