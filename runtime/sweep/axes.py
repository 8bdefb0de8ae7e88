"""Sweep axes: the quantities a sweep file may vary, the values of a grid axis and the ranges and
samples of random axes (the schema is documented in :mod:`armgen.runtime.sweep.file`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from armgen.derive import exactmath
from armgen.derive.errors import InputError, shown
from armgen.derive.fields import MAX_MAGNITUDE, check_number
from armgen.derive.study import SAFEGUARDS, field_error, table_field
from armgen.runtime.sweep.schema import MEASUREMENT_AXES, SWEEP_FIELDS

DESIGN_AXES = ("Q", "Q_scale", "Q_e", "Q_de", "R", "epsilon", "epsilon_tanh", "lambda", "L", "theta0", "Kp", "Kv",
               "smoothing", "max_steps", "sample_time", "theta_max", "rate_limit")
#: the measurement model's axes (:data:`armgen.runtime.sweep.schema.MEASUREMENT_AXES`): each sets the study's
#: ``[sampling]`` field of its name at a point
SENSING_AXES = tuple(MEASUREMENT_AXES.fields)
#: axes without a meaningful continuous range (each sensing value also builds its own sampled loop)
GRID_ONLY = ("max_steps", "sample_time", *SENSING_AXES)
#: the most points a sweep may have (grid product × random samples); checked before anything is allocated.
#: 1e5 runs of the paper's one-period points take about 7 hours on two cores.
MAX_POINTS = 100_000
PLANT_FIELDS = {"mass": ("mass",), "length": ("a",), "a": ("a",), "viscous": ("viscous",),
                "coulomb": ("coulomb",), "friction": ("viscous", "coulomb")}
LENGTH_FIELDS = ("length", "a")   # plant axes that scale DH lengths (none on a URDF plant)


@dataclass(frozen=True)
class Axis:
    """One swept quantity: its column name and its values (grid) or sampling range (random)."""

    name: str
    values: tuple[float, ...] = ()
    low: float = math.nan
    high: float = math.nan
    log: bool = False


def number_field(v, file, fld, *, positive=False, nonneg=False):
    """A finite number (optionally > 0 or ≥ 0) from a sweep file, else an InputError naming ``fld``."""
    try:
        finite = not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(float(v))
    except OverflowError:  # an integer too large for a float
        finite = False
    if not finite:
        raise field_error(f"must be a finite number (got {str(v)[:40]})", file, fld)
    v = float(v)
    if positive and v <= 0:
        raise field_error(f"must be > 0 (got {v:g})", file, fld)
    if nonneg and v < 0:
        raise field_error(f"must be >= 0 (got {v:g})", file, fld)
    return v


def schema_number(name: str, v, file, fld):
    """:func:`number_field` with the range of the sweep file's field ``name`` (:data:`SWEEP_FIELDS`)."""
    f = SWEEP_FIELDS[name]
    return number_field(v, file, fld, positive=f.low == 0 and f.strict_low, nonneg=f.low == 0 and not f.strict_low)


def count_field(v, file, fld, *, limit: int | None = None):
    """A positive integer (at most ``limit``) from a sweep file, else an InputError naming ``fld``."""
    if isinstance(v, bool) or not isinstance(v, int):
        raise field_error(f"must be a positive integer (got {shown(v)})", file, fld)
    if v < 1:
        raise field_error(f"must be a positive integer (got {v})", file, fld)
    if limit is not None and v > limit:
        raise field_error(f"must be at most {limit} (got {v})", file, fld)
    return v


def _check_table(d, fld, allowed, file, required=()):
    """:func:`armgen.derive.study.table_field` with the sweep file's wording for an unknown key."""
    return table_field(d, fld, allowed, file, required, unknown_msg="unknown key {key}")


def _axis_kind(name: str, n: int, file: str, fld: str) -> str:
    """'design', 'plant' (all links), 'link' (one link) or 'disturbance'; InputError for unknown names."""
    if not isinstance(name, str):
        raise field_error(f"must be a string (got {shown(name)})", file, fld)
    if name in DESIGN_AXES:
        return "design"
    if name in SENSING_AXES:
        return "measurement"
    if name == "disturbance":
        return "disturbance"
    parts = name.split(".")
    if len(parts) == 2 and parts[0] == "plant" and parts[1] in PLANT_FIELDS:
        return "plant"
    if len(parts) == 3 and parts[0] == "plant" and parts[1].startswith("link") and parts[2] in PLANT_FIELDS:
        idx = parts[1][4:]
        if not idx.isdigit() or not 1 <= int(idx) <= n:
            raise field_error(f"unknown axis {shown(name)}: links are numbered 1..{n}", file, fld)
        return "link"
    allowed = (list(DESIGN_AXES) + list(SENSING_AXES) + ["disturbance"] + [f"plant.{f}" for f in PLANT_FIELDS]
               + ["plant.link<i>.<field>"])
    raise field_error(f"unknown axis {shown(name)}; allowed: {', '.join(allowed)}", file, fld)


def _sensing_value(name: str, v, file: str, fld: str) -> float:
    """A measurement axis's value as the float of its column (computation_delay: 1.0 true, 0.0 false; encoder_counts
    0: exact q), within :data:`MEASUREMENT_AXES`'s range, else an InputError naming ``fld`` and the range."""
    f = MEASUREMENT_AXES[name]
    if f.kind == "flag":
        if not isinstance(v, bool):
            raise field_error(f"{name} values must be true or false (got {shown(v)})", file, fld)
        return 1.0 if v else 0.0
    if f.kind == "integer":
        ok = not isinstance(v, bool) and isinstance(v, (int, float)) and (v == 0 or f.low <= v <= MAX_MAGNITUDE) \
            and float(v) == int(v)   # the range first: NaN, inf and a huge int fail it before int() or float()
        if not ok:
            raise field_error(f"{name} values must be integers in [{f.low:g}, {MAX_MAGNITUDE:g}], or 0 for exact q "
                              f"(got {shown(v)})", file, fld)
        return float(int(v))
    try:
        return check_number(v, file, fld, f.low, f.strict_low, f.high)
    except InputError as exc:
        raise field_error(f"{name} values {exc.reason}", file, fld) from None


def _check_value(name: str, v: float, file: str, fld: str) -> float:
    """Domain of an axis value."""
    if name in SENSING_AXES:   # a flag's true/false are 1.0/0.0 by now (:func:`_sensing_value`)
        return v if MEASUREMENT_AXES[name].kind == "flag" else _sensing_value(name, v, file, fld)
    if name in ("lambda", "L"):
        return number_field(v, file, fld, nonneg=True)
    if name == "theta0":
        return number_field(v, file, fld)
    if name in SAFEGUARDS and v == math.inf:   # inf (TOML ``inf``): the safeguard off, the plain law
        return v
    if name == "max_steps":
        if float(v) != int(v) or v < 1:
            raise field_error(f"max_steps values must be positive integers (got {shown(v)})", file, fld)
        return float(int(v))
    return number_field(v, file, fld, positive=True)


def parse_grid_axis(d, i, n, file) -> Axis:
    fld = f"grid[{i}]"
    d = _check_table(d, fld, SWEEP_FIELDS.keys("grid[]"), file, required=SWEEP_FIELDS.required("grid[]"))
    name = d["name"]
    _axis_kind(name, n, file, f"{fld}.name")
    if "values" in d:
        if any(k in d for k in ("grid", "from", "to", "count")):
            raise field_error("give either values or grid/from/to/count, not both", file, f"{fld}.values")
        vals = d["values"]
        if not isinstance(vals, list) or not vals:
            raise field_error("empty range: must be a non-empty list of numbers", file, f"{fld}.values")
        if len(vals) > MAX_POINTS:
            raise field_error(f"lists {len(vals)} values, above the limit of {MAX_POINTS} points", file,
                              f"{fld}.values")
        vals = [_sensing_value(name, v, file, f"{fld}.values") if name in SENSING_AXES
                else math.inf if name in SAFEGUARDS and isinstance(v, float) and v == math.inf  # a safeguard off
                else number_field(v, file, f"{fld}.values[{k}]") for k, v in enumerate(vals)]
    else:
        if name in SENSING_AXES and MEASUREMENT_AXES[name].kind == "flag":
            raise field_error(f"{name} takes values = [true, false] (or one of them), not a range", file,
                              f"{fld}.values")
        for r in ("from", "to", "count"):
            if r not in d:
                raise field_error("missing (required unless values is given)", file, f"{fld}.{r}")
        kind = d.get("grid", "linear")
        if kind not in ("linear", "log"):
            raise field_error(f"must be 'linear' or 'log' (got {shown(kind)})", file, f"{fld}.grid")
        lo, hi = number_field(d["from"], file, f"{fld}.from"), number_field(d["to"], file, f"{fld}.to")
        count = count_field(d["count"], file, f"{fld}.count", limit=MAX_POINTS)
        if count > 1 and lo == hi:
            raise field_error(f"empty range: from = to = {lo:g} with count = {count}", file, f"{fld}.to")
        if count == 1 and lo != hi:
            raise field_error("count = 1 needs from = to (or use values = [x])", file, f"{fld}.count")
        if kind == "log":
            if lo <= 0 or hi <= 0:
                raise field_error(f"a log grid needs from > 0 and to > 0 (got {lo:g}, {hi:g})", file, f"{fld}.from")
            vals = exactmath.geometric(lo, hi, count)  # correctly rounded: the same points on every CPU
        else:
            vals = list(np.linspace(lo, hi, count))
    vals = [_check_value(name, float(v), file, f"{fld}.values") for v in vals]
    if len(set(vals)) != len(vals):
        raise field_error("lists a value twice", file, f"{fld}.values")
    return Axis(name, tuple(float(v) for v in vals))


def parse_random_axis(d, i, n, file) -> list[Axis]:
    fld = f"random.axes[{i}]"
    d = _check_table(d, fld, SWEEP_FIELDS.keys("random.axes[]"), file,
                     required=SWEEP_FIELDS.required("random.axes[]"))
    name = d["name"]
    kind = _axis_kind(name, n, file, f"{fld}.name")
    if name in GRID_ONLY:
        raise field_error(f"{name} can only be a grid axis", file, f"{fld}.name")
    scale = d.get("scale", "linear")
    if scale not in ("linear", "log"):
        raise field_error(f"must be 'linear' or 'log' (got {shown(scale)})", file, f"{fld}.scale")
    if "spread" in d:
        if "from" in d or "to" in d:
            raise field_error("give either spread or from/to, not both", file, f"{fld}.spread")
        s = schema_number("random.axes[].spread", d["spread"], file, f"{fld}.spread")
        if s >= 1:
            raise field_error(f"must be < 1 (a factor 1 ± spread must stay positive; got {s:g})", file,
                              f"{fld}.spread")
        if kind == "design":
            raise field_error("spread (a relative factor) applies to plant.* and disturbance axes; give from/to for "
                              "design constants", file, f"{fld}.spread")
        lo, hi = 1.0 - s, 1.0 + s
    else:
        for r in ("from", "to"):
            if r not in d:
                raise field_error("missing (give spread, or from and to)", file, f"{fld}.{r}")
        lo, hi = number_field(d["from"], file, f"{fld}.from"), number_field(d["to"], file, f"{fld}.to")
        if not lo < hi:
            raise field_error(f"empty range: from = {lo:g} must be < to = {hi:g}", file, f"{fld}.to")
        _check_value(name, lo, file, f"{fld}.from")
        _check_value(name, hi, file, f"{fld}.to")
    names = [f"plant.link{j}.{name.split('.')[1]}" for j in range(1, n + 1)] if kind == "plant" else [name]
    return [Axis(nm, (), lo, hi, scale == "log") for nm in names]


def sample_points(axes: tuple[Axis, ...], method: str, count: int, seed: int) -> list[dict]:
    """``count`` random points over ``axes``: Latin hypercube (each axis cut in ``count`` equal strata,
    one sample per stratum, strata paired at random) or independent uniform."""
    rng = np.random.default_rng(seed)
    d = len(axes)
    if method == "lhs":
        u = np.empty((count, d))
        for k in range(d):
            u[:, k] = (rng.permutation(count) + rng.random(count)) / count
    else:
        u = rng.random((count, d))
    out = []
    for row in u:
        pt = {}
        for a, x in zip(axes, row):
            pt[a.name] = exactmath.exp(exactmath.log(a.low) + x * (exactmath.log(a.high) - exactmath.log(a.low))) if a.log \
                else float(a.low + x * (a.high - a.low))
        out.append(pt)
    return out


def plant_blocks(name: str, n: int) -> list[str]:
    """The ``p`` blocks a plant axis scales."""
    parts = name.split(".")
    if parts[0] != "plant":
        return []
    links = range(1, n + 1) if len(parts) == 2 else [int(parts[1][4:])]
    return [f"plant.link{i}.{f}" for i in links for f in PLANT_FIELDS[parts[-1]]]
