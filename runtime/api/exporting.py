"""Exporting one controller of a study as self-contained C99 for a board, verified in the sampled loop first
(``armgen.export`` and ``armgen export``; the law and the generated API: :mod:`armgen.derive.codegen.export`; the
verification: :mod:`armgen.runtime.sampled.verify_export`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from typing import TYPE_CHECKING

from armgen.derive.errors import InputError, shown

if TYPE_CHECKING:  # pragma: no cover
    from armgen.runtime.api.study_model import Study
    from armgen.runtime.sampled.verify_export import ExportOutcome


def _seconds(value, name: str) -> float | None:
    """A number of seconds (None stays None), else an InputError naming ``name``; its range is checked later."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"must be a number of seconds (got {shown(value)})", field=name)
    return float(value)


def export(controller: str, out: str | Path, *, study: "Study | str | Path" = "paper", precision: str | None = None,
           sample_time: float | None = None, verify: bool = True, verify_horizon: float | None = None,
           force: bool = False, strict: bool = False, progress: bool = False, target: str = "c",
           fmi: int | None = None) -> "ExportOutcome":
    """Write a self-contained C99 folder with one controller of a study, after running that C as a sampled loop.

    Parameters
    ----------
    controller : str
        ctc, fuzzy, fbc or ffc.
    out : str or Path
        The folder; armgen writes only its own files there (atomically, ``manifest.json`` last).
    study : Study, str or Path
        A loaded study, a study file or a shipped study's name (default the paper's).
    precision : str, optional
        "double" or "float" (default: the study's ``[sampling]`` precision, else double).
    sample_time : float, optional
        Controller sample time h in s, compiled in (default: the study's ``[sampling]``, else 0.001 s).
    verify : bool
        Run the exported C every h on the study's plant beside the uncompensated loop first (default).
    verify_horizon : float, optional
        Simulated time of the verification in s (default the study's horizon).
    force : bool
        Overwrite files of yours that have the exported files' names, and let an export that is not verified
        replace a verified one (else nothing is written and ``refused`` says why).
    strict : bool
        With a file or name: robot warnings are errors.
    progress : bool
        Progress lines on stderr.
    target : str
        "c" (the C99 folder, default) or "fmu": ``<study>_<controller>.fmu`` (an FMI co-simulation FMU wrapping the
        same C step, with the host's binary), README.md and manifest.json.
    fmi : int, optional
        With target "fmu": the FMI version, 2 or 3 (default 3).

    Returns the :class:`armgen.runtime.sampled.verify_export.ExportOutcome`: ``status`` ("verified", "failed",
    "unknown"), ``verification`` (reason, time, the comparison table), ``result`` (folder, files, library size;
    None when not written), ``refused``, ``summary()``. A failed verification still writes the folder, with
    ``verified: false`` and the reason in its README.md and manifest.json.
    """
    from armgen.derive.study import CONTROLLERS

    from armgen.runtime.api.study_model import Study, load_study
    from armgen.runtime.sampled.verify_export import export_sampling, export_verified
    from armgen.derive.codegen.fmu import export_kind, fmi_version
    if controller not in CONTROLLERS:
        raise InputError(f"must be one of {', '.join(CONTROLLERS)} (got {shown(controller)})", field="controller")
    target = export_kind(target)
    fmi = fmi_version(fmi, target)
    h, horizon = _seconds(sample_time, "sample_time"), _seconds(verify_horizon, "verify_horizon")
    if isinstance(study, (str, Path)):
        study = load_study(study, strict=strict)
    elif not isinstance(study, Study):
        raise InputError(f"must be an armgen.Study, a study file or a shipped study's name (got {shown(study)})",
                         field="study")
    h, precision = export_sampling(study.spec, h, precision, strict=strict)  # render_export checks h
    if verify and h > 0:  # the verification's horizon, before anything is rendered or built
        horizon = study.check_horizon(horizon, field="verify_horizon", sample_time=h)
    return export_verified(study.spec, controller, out, precision=precision, sample_time=h, verify=verify,
                           horizon=horizon, force=force, progress=progress, quiet=not progress, target=target,
                           fmi=fmi)
