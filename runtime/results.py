"""Result files: trajectories as CSV, metrics as JSON, each written atomically (temp file + rename)."""

from __future__ import annotations

import contextlib
import json
import os
import stat
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from armgen.derive import atomic
from armgen.derive.errors import InputError

from armgen.runtime.trajectory import Trajectory

if TYPE_CHECKING:  # pragma: no cover
    from armgen.runtime.loops import SchemeResult


def _check_replaceable(path: Path) -> None:
    """``path`` must be a regular file or not exist: a symbolic link, a folder or a special file (a device, a
    FIFO) in its place is refused with :class:`InputError` (the rename would replace it)."""
    if os.path.lexists(path) and not stat.S_ISREG(os.lstat(path).st_mode):
        raise InputError(f"{path} exists and is not a regular file (a symbolic link, folder, device or FIFO); "
                         "armgen does not replace it")


@contextlib.contextmanager
def atomic_path(path: Path):
    """Yield a temporary path beside ``path``; rename it onto ``path`` when the block succeeds
    (:func:`armgen.derive.atomic.atomic_path`: fsynced, the temporary file removed whatever happens).

    ``path`` must be a regular file or not exist: a symbolic link, a folder or a special file (a device,
    a FIFO) in its place is refused with :class:`InputError` (the rename would replace it)."""
    path = Path(path)
    _check_replaceable(path)
    with atomic.atomic_path(path) as tmp:
        yield tmp


def write_bytes(path: Path, data: bytes) -> Path:
    """Write a file atomically (:func:`armgen.derive.atomic.write_bytes`); a symbolic link, folder or special
    file in its place is refused (:func:`atomic_path`)."""
    _check_replaceable(Path(path))
    return atomic.write_bytes(path, data)


def write_text(path: Path, text: str) -> Path:
    """Write a UTF-8 text file atomically, as :func:`write_bytes`."""
    return write_bytes(path, text.encode("utf-8"))


def write_json(path: Path | None, obj) -> Path | None:
    """Write JSON atomically (sorted keys, indented); ``path`` None or ``-``: to standard output."""
    text = json.dumps(obj, indent=2, sort_keys=True) + "\n"
    if path is None or str(path) == "-":
        sys.stdout.write(text)
        sys.stdout.flush()
        return None
    return write_text(path, text)


def trajectory_csv(tr: Trajectory) -> str:
    """CSV text: t (s), then per joint q_d, q (rad), dq_d, dq (rad/s), e (rad), tau, u, then ‖Θ̂‖; with a
    measurement model (a sampled run) then per joint q_meas (rad) and dq_meas (rad/s), what the controller read
    (e is q_d − q of the plant all the same)."""
    n = tr.q.shape[1]
    cols, names = [tr.t], ["t"]
    for j in range(n):
        k = j + 1
        cols += [tr.q_d[:, j], tr.q[:, j], tr.dq_d[:, j], tr.dq[:, j], tr.q_d[:, j] - tr.q[:, j], tr.tau[:, j], tr.u[:, j]]
        names += [f"q_d{k}", f"q{k}", f"dq_d{k}", f"dq{k}", f"e{k}", f"tau{k}", f"u{k}"]
    cols.append(tr.theta_norm)
    names.append("theta_norm")
    if tr.q_meas is not None:
        for j in range(n):
            cols += [tr.q_meas[:, j], tr.dq_meas[:, j]]
            names += [f"q_meas{j + 1}", f"dq_meas{j + 1}"]
    data = np.column_stack(cols)
    row_format = ",".join(["%.10g"] * data.shape[1])   # one format per row: the same text as f"{v:.10g}" per value
    lines = [",".join(names)] + [row_format % tuple(row) for row in data.tolist()]
    return "\n".join(lines) + "\n"


def write_trajectory_csv(tr: Trajectory, path: Path) -> Path:
    """Write a trajectory's CSV atomically."""
    return write_text(path, trajectory_csv(tr))


def result_files(scheme: str, out_dir: Path, failed: bool) -> tuple[Path, Path]:
    """The CSV and figure of a run: ``<scheme>.csv``/``.png``, or for a failed run ``<scheme>.partial.csv``/
    ``.partial.png``, so that a failure never replaces a good earlier result."""
    stem = f"{scheme}.partial" if failed else scheme
    return Path(out_dir) / f"{stem}.csv", Path(out_dir) / f"{stem}.png"


def results_folder(out: str | Path, schemes) -> Path:
    """The results folder of ``schemes``, checked before anything is computed (an existing file, a read-only
    folder, an uncreatable path or a name too long: :class:`InputError` naming ``out``)."""
    from armgen.derive.codegen.outpaths import check_out_file, check_out_folder
    names = [p.name for s in schemes for failed in (False, True) for p in result_files(s, Path("."), failed)]
    names += ["table1.json", "table1.partial.json", "compare.png", "compare.partial.png"]
    folder = check_out_folder(out, option="out", names=names)
    if folder.is_dir():  # a symbolic link, a device or a folder in a result's place: refused now, not after the run
        for name in names:
            check_out_file(folder / name, option="out")
    return folder


def write_scheme_files(res: "SchemeResult", out_dir: Path, painter=None, *, window: tuple | None = None,
                       last_period: bool = True) -> tuple[Path, Path]:
    """Write the run's CSV and figure atomically (:func:`result_files`: a failed run's partial trajectory
    goes to ``<scheme>.partial.csv``/``.png``); returns their paths. A sampled run's figure draws every τ_k; the
    figure zooms on the evaluation ``window`` (s; ``last_period``: the motion's last period).
    With a ``painter`` (:class:`armgen.runtime.figure_process.Painter`) the figure is drawn by its child process
    and is written once the painter is closed."""
    csv, png = result_files(res.scheme, out_dir, res.error is not None)
    title = None if res.error is None else f"{res.scheme}: FAILED at t = {res.t_fail:.3f} s"
    write_trajectory_csv(res.trajectory, csv)  # first: a figure never exists without its data
    if painter is not None:
        painter.draw(res.trajectory, png, title, samples=res.samples, window=window, last_period=last_period)
    else:
        from armgen.runtime.figures import plot_trajectory  # matplotlib: ~0.5 s to import; not for sweep workers
        plot_trajectory(res.trajectory, png, title, samples=res.samples, window=window, last_period=last_period)
    return csv, png
