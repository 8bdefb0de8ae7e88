"""Declarative field tables of armgen's TOML files: every field written once — its dotted name, kind, unit, allowed
range, default and one line of documentation — and the checks built from it.

A :class:`FieldTable` is what a file kind accepts. Its validator asks the table instead of restating it: the keys a
table allows and the ones it requires (:meth:`FieldTable.table`), a number's range and default
(:meth:`FieldTable.number`), a per-joint or per-rule list's (:meth:`FieldTable.numbers`). The messages are those of
:func:`check_number` and :func:`check_table`, the same for every file kind: the field's dotted name, what it must be,
what it got. :meth:`FieldTable.rows` lists the table for documents (the schema page of the file formats).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable

import numpy as np

from armgen.derive.errors import InputError, shown

#: the largest magnitude of a number in any of armgen's files: no robot or study quantity is this large in SI units,
#: and beyond it the mass-matrix check would overflow
MAX_MAGNITUDE = 1e12
#: the default of a field that has none: it must be given (or another field stands in, as the doc says)
REQUIRED = object()


def field_error(msg, file, field_, where=None) -> InputError:
    """The :class:`InputError` of a bad field ``field_`` of ``file``."""
    return InputError(msg, file=file, where=where, field=field_)


def check_number(v, file, name, low=-math.inf, strict_low=False, high=math.inf) -> float:
    """``v`` as a float if it is a finite number (not a bool) within [low, high] (``strict_low``: > low) and at most
    :data:`MAX_MAGNITUDE` in magnitude, else the :class:`InputError` naming ``name`` and the allowed range."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise field_error(f"must be a number (got {shown(v)})", file, name)
    try:
        v = float(v)
    except OverflowError:  # an int beyond the float range
        v = math.inf if v > 0 else -math.inf
    if not math.isfinite(v):
        raise field_error(f"must be finite (got {shown(v)})", file, name)
    if abs(v) > MAX_MAGNITUDE:
        raise field_error(f"must be at most {MAX_MAGNITUDE:g} in magnitude (got {v:g})", file, name)
    if v < low or (strict_low and v == low) or v > high:
        lo = f"> {low:g}" if strict_low else f"≥ {low:g}"
        rng = lo if high == math.inf else f"in {'(' if strict_low else '['}{low:g}, {high:g}]"
        raise field_error(f"must be {rng} (got {v:g})", file, name)
    return v


def check_table(d, name, allowed, file, required=(), *, unknown_msg="unknown field") -> dict:
    """``d`` if it is a table of keys from ``allowed`` holding every key of ``required``, else InputError.

    The first unknown key (sorted) is named as the field; ``unknown_msg`` begins the message and may name it too as
    ``{key}`` (the key as :func:`shown` echoes it)."""
    if not isinstance(d, dict):
        raise field_error(f"must be a table (got {shown(d)})", file, name)
    unknown = sorted(str(k) for k in d if k not in allowed)
    if unknown:
        raise field_error(f"{unknown_msg.format(key=shown(unknown[0]))}; allowed: {', '.join(sorted(allowed))}", file,
                          f"{name}.{unknown[0]}" if name else unknown[0])
    for r in required:
        if r not in d:
            raise field_error("missing (required)", file, f"{name}.{r}" if name else r)
    return d


def check_numbers(v, count, file, name, low=-math.inf, strict_low=False, high=math.inf) -> np.ndarray:
    """``count`` numbers: one number (for every entry) or a list of ``count``, each as :func:`check_number`."""
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return np.full(count, check_number(v, file, name, low, strict_low, high))
    if not isinstance(v, list) or len(v) != count:
        got = f"{len(v)} entries" if isinstance(v, list) else repr(v)
        raise field_error(f"must be a number or a list of {count} numbers (got {got})", file, name)
    return np.array([check_number(x, file, f"{name}[{i}]", low, strict_low, high) for i, x in enumerate(v)])


@dataclass(frozen=True)
class Field:
    """One field of a file kind (module docstring).

    ``kind``: "number"; "numbers" (one number for every entry, or a list of one per entry: ``size`` says how many —
    "n" joints, "2n", "rules"); "text"; "choice" (one of ``choices``); "flag" (true or false); "integer"; "list";
    "table" (a table of further fields, named ``<name>.<key>``); "file" (a path or a shipped name)."""

    name: str
    kind: str
    doc: str
    unit: str = ""
    low: float = -math.inf
    strict_low: bool = False
    high: float = math.inf
    default: object = REQUIRED
    size: str = ""
    choices: tuple = ()

    @property
    def key(self) -> str:
        """The field's own key in its table (the last part of its name)."""
        return self.name.rsplit(".", 1)[-1]

    @property
    def table_name(self) -> str:
        """The dotted name of the table that holds it ("" at the top of the file)."""
        return self.name.rsplit(".", 1)[0] if "." in self.name else ""

    @property
    def range_text(self) -> str:
        """The allowed range as the messages state it (empty for a field without one)."""
        if self.choices:
            return "one of " + ", ".join(map(str, self.choices))
        if self.low == -math.inf and self.high == math.inf:
            return ""
        lo = f"> {self.low:g}" if self.strict_low else f"≥ {self.low:g}"
        return lo if self.high == math.inf else f"in {'(' if self.strict_low else '['}{self.low:g}, {self.high:g}]"


class FieldTable:
    """The fields of one file kind, by dotted name (module docstring)."""

    def __init__(self, kind: str, fields: Iterable[Field]):
        self.kind = kind
        self.fields = {f.name: f for f in fields}

    def __getitem__(self, name: str) -> Field:
        return self.fields[name]

    def keys(self, table: str) -> set[str]:
        """The keys the table ``table`` ("" for the file's top) allows."""
        return {f.key for f in self.fields.values() if f.table_name == table}

    def required(self, table: str) -> tuple[str, ...]:
        """The keys the table ``table`` requires, in the table's order."""
        return tuple(f.key for f in self.fields.values() if f.table_name == table and f.default is REQUIRED)

    def table(self, name: str, d, file, **kw) -> dict:
        """``d`` checked as the table ``name`` (:func:`check_table` with this table's keys)."""
        return check_table(d, name, self.keys(name), file, self.required(name), **kw)

    def value(self, name: str, d: dict, default=REQUIRED):
        """The field's value in its table ``d``: the key's, else ``default`` (when given), else the field's."""
        f = self.fields[name]
        return d.get(f.key, f.default if default is REQUIRED else default)

    def number(self, name: str, d: dict, file, *, default=REQUIRED) -> float:
        """The number ``name`` of its table ``d`` (or its default), checked against the field's range."""
        f = self.fields[name]
        return check_number(self.value(name, d, default), file, name, f.low, f.strict_low, f.high)

    def integer(self, name: str, d: dict, file) -> int:
        """The integer ``name`` of its table ``d`` (or its default), within the field's range (not a bool)."""
        f = self.fields[name]
        v = self.value(name, d)
        if isinstance(v, bool) or not isinstance(v, int) or not f.low <= v <= f.high:
            hi = "" if f.high == math.inf else f", at most {f.high:g}"
            raise field_error(f"must be an integer ≥ {f.low:g}{hi} (got {shown(v)})", file, name)
        return int(v)

    def choice(self, name: str, d: dict, file):
        """The value of the choice field ``name`` of ``d`` (or its default), one of the field's choices."""
        value = self.value(name, d)
        choices = self.fields[name].choices
        if value not in choices:
            raise field_error(f"must be one of {', '.join(choices)} (got {shown(value)})", file, name)
        return value

    def numbers(self, name: str, d: dict, count: int, file, *, default=REQUIRED) -> np.ndarray:
        """The field ``name`` of ``d`` as ``count`` numbers (:func:`check_numbers` with the field's range)."""
        f = self.fields[name]
        return check_numbers(self.value(name, d, default), count, file, name, f.low, f.strict_low, f.high)

    def rows(self) -> list[dict]:
        """Every field as plain data, in the table's order (for documents and schemas)."""
        return [{"name": f.name, "kind": f.kind, "unit": f.unit, "range": f.range_text, "size": f.size,
                 "default": None if f.default is REQUIRED else f.default, "required": f.default is REQUIRED,
                 "doc": f.doc} for f in self.fields.values()]
