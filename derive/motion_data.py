"""Tables of samples a study reads: a desired trajectory (``[trajectory] file``) or a disturbance torque
(``[disturbance] file``), from a CSV file, an array or a pandas DataFrame.

A table has a column ``t`` (s, from 0, strictly increasing) and named columns (``q_d1`` … for a trajectory,
``d1`` … for a torque); other columns are ignored, so armgen's own result CSV qualifies as a trajectory. Every
problem is one :class:`~armgen.derive.errors.InputError` naming the file, the row (the line of the file; for an
array, the row index from 0) and the column. Files are regular files of at most
:data:`armgen.derive.files.DATA_LIMIT` bytes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from armgen.derive.errors import InputError, shown
from armgen.derive.files import DATA_LIMIT, check_not_special, read_bounded

#: the fewest samples a table may have (a spline through fewer says nothing about derivatives)
MIN_SAMPLES = 4


@dataclass(frozen=True)
class Samples:
    """A validated table: ``t`` (N,), ``columns`` {name: (N,)} and where it came from (for messages)."""

    t: np.ndarray
    columns: dict
    origin: str
    path: str = ""       # the file it was read from ("" for an array or a DataFrame)

    def has(self, name: str) -> bool:
        return name in self.columns

    def stack(self, names: list[str]) -> np.ndarray:
        """The named columns side by side: (N, len(names))."""
        return np.column_stack([self.columns[c] for c in names])


def _error(msg: str, origin: str, row: int | None = None, column: str | None = None) -> InputError:
    where = ", ".join(x for x in ((f"row {row}" if row is not None else None),
                                 (f"column {column!r}" if column is not None else None)) if x)
    return InputError(f"{where + ': ' if where else ''}{msg}", file=origin)


def read_samples(source, required: list[str], optional: list[str], *, base: Path | None, field: str,
                 positional: list[list[str]] | None = None) -> Samples:
    """The table ``source`` — a path (relative to ``base``, the study's folder), a pandas DataFrame, or rows of
    numbers (an array or list of lists, whose columns are the first of ``positional`` of matching width) — with
    columns t, every one of ``required`` and those of ``optional`` present. ``field`` names the study field for
    errors about the value itself."""
    if isinstance(source, (str, Path)):
        if not str(source):
            raise InputError("must be a CSV file's path (got an empty string)", field=field)
        path = Path(source)
        if not path.is_absolute() and base is not None:
            path = base / path
        check_not_special(path, f"{field} file")
        if not path.exists():
            raise InputError(f"file not found ({field})", file=str(path))
        text = read_bounded(path, DATA_LIMIT, f"{field} file").decode("utf-8", errors="replace")
        from dataclasses import replace
        return replace(_parse_csv(text, str(path), required, optional), path=str(path))
    if hasattr(source, "columns") and hasattr(source, "to_numpy"):     # a pandas DataFrame
        names = [str(c) for c in source.columns]
        try:
            values = np.asarray(source.to_numpy(dtype=float))
        except (TypeError, ValueError):
            raise InputError("must hold numbers only (a DataFrame with columns t, …)", field=field) from None
        return _check(names, values, f"<{field}: DataFrame>", required, optional)
    try:
        values = np.asarray(source, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"must be a CSV path, a DataFrame or rows of numbers (got {shown(source)})",
                         field=field) from None
    if values.ndim != 2:
        raise InputError(f"must be a 2-D table of rows (got an array of shape {values.shape})", field=field)
    for names in positional or []:
        if values.shape[1] == len(names):
            return _check(names, values, f"<{field}: array>", required, optional)
    widths = " or ".join(str(len(p)) for p in positional or [])
    raise InputError(f"must have {widths} columns ({'; '.join(', '.join(p) for p in positional or [])}); got "
                     f"{values.shape[1]}", field=field)


def _parse_csv(text: str, origin: str, required: list[str], optional: list[str]) -> Samples:
    lines = text.splitlines()
    if not lines or not lines[0].strip():
        raise _error("the first line must name the columns (t, …)", origin, 1)
    names = [c.strip() for c in lines[0].split(",")]
    rows, numbers = [], []
    for i, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        cells = line.split(",")
        if len(cells) != len(names):
            raise _error(f"has {len(cells)} values, the header names {len(names)} columns", origin, i)
        vals = []
        for name, cell in zip(names, cells):
            try:
                vals.append(float(cell))
            except ValueError:
                raise _error(f"is not a number ({shown(cell.strip())})", origin, i, name) from None
        rows.append(i)
        numbers.append(vals)
    values = np.array(numbers, dtype=float).reshape(len(numbers), len(names))
    return _check(names, values, origin, required, optional, row_numbers=rows)


def _check(names, values, origin, required, optional, *, row_numbers: list[int] | None = None) -> Samples:
    """The checked table; ``row_numbers``: each row's line in its file (None: rows are numbered from 0)."""
    row = (lambda k: row_numbers[k]) if row_numbers is not None else (lambda k: k)
    if len(set(names)) != len(names):
        dup = next(c for c in names if names.count(c) > 1)
        raise _error("is named twice in the header", origin, 1 if row_numbers is not None else None, dup)
    for c in ["t"] + required:
        if c not in names:
            raise _error(f"is missing (the table needs t, {', '.join(required)}; has {', '.join(names)})", origin,
                         None, c)
    if values.shape[0] < MIN_SAMPLES:
        raise _error(f"has {values.shape[0]} samples; at least {MIN_SAMPLES} are needed", origin)
    keep = ["t"] + required + [c for c in optional if c in names]
    idx = {c: names.index(c) for c in keep}
    for c in keep:
        col = values[:, idx[c]]
        bad = np.flatnonzero(~np.isfinite(col))
        if bad.size:
            raise _error(f"is not finite ({col[bad[0]]})", origin, row(int(bad[0])), c)
    t = values[:, idx["t"]]
    if t[0] != 0.0:
        raise _error(f"the time must start at 0 s (got {t[0]:g})", origin, row(0), "t")
    step = np.diff(t)
    bad = np.flatnonzero(~(step > 0))
    if bad.size:
        k = int(bad[0]) + 1
        raise _error(f"the time must increase strictly (t = {t[k]:.17g} s after {t[k - 1]:.17g} s)", origin, row(k),
                     "t")
    if not math.isfinite(float(t[-1])) or t[-1] > 1e12:
        raise _error("the time is out of range", origin, row(len(t) - 1), "t")
    return Samples(t.copy(), {c: values[:, idx[c]].copy() for c in keep if c != "t"}, origin)
