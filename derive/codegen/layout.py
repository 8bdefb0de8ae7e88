"""Named layouts of flat parameter vectors (the ``p`` of generated functions).

A layout is an ordered list of blocks, each a name and a length; the entries are named
``<block>`` (length 1) or ``<block>[i]``. The manifest and the sweep use these names. A block may be marked
``computed``: its values come from floating-point linear algebra (P of eq. 21), not from an input file, and
comparisons of generated folders allow them a relative tolerance (:func:`armgen.derive.codegen.drift.compare_folders`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Layout:
    """Ordered named blocks of a flat vector."""

    blocks: list[tuple[str, int]] = field(default_factory=list)
    computed: set[str] = field(default_factory=set)

    def add(self, name: str, length: int, *, computed: bool = False) -> slice:
        """Append a block and return its slice; ``computed`` marks values computed by linear algebra."""
        start = self.size
        self.blocks.append((name, int(length)))
        if computed:
            self.computed.add(name)
        return slice(start, start + int(length))

    def extend(self, other: "Layout") -> None:
        """Append every block of ``other`` (with its ``computed`` mark)."""
        for b, k in other.blocks:
            self.add(b, k, computed=b in other.computed)

    @property
    def size(self) -> int:
        """Total length."""
        return sum(n for _, n in self.blocks)

    def slice(self, name: str) -> slice:
        """Slice of block ``name``."""
        start = 0
        for b, n in self.blocks:
            if b == name:
                return slice(start, start + n)
            start += n
        raise KeyError(name)

    def span(self, names) -> slice:
        """The slice covering the blocks ``names`` (consecutive blocks of the layout; none: an empty slice)."""
        names = list(names)
        if not names:
            return slice(0, 0)
        first, last = self.slice(names[0]), self.slice(names[-1])
        covered = [b for b, _ in self.blocks][[b for b, _ in self.blocks].index(names[0]):][:len(names)]
        if covered != names:
            raise ValueError(f"blocks {names} are not consecutive in the layout")
        return slice(first.start, last.stop)

    def names(self, blocks=None) -> list[str]:
        """Name of every entry, in order (of the blocks named in ``blocks`` only, when given)."""
        out = []
        for b, n in self.blocks:
            if blocks is None or b in blocks:
                out += [b] if n == 1 else [f"{b}[{i}]" for i in range(n)]
        return out

    def computed_names(self) -> list[str]:
        """Names of the entries of ``computed`` blocks, in order."""
        return self.names(self.computed)

    def pack(self, values: dict[str, np.ndarray | float]) -> np.ndarray:
        """Assemble a vector from one value (array or scalar) per block."""
        out = np.zeros(self.size)
        for b, n in self.blocks:
            out[self.slice(b)] = np.broadcast_to(np.asarray(values[b], dtype=float).ravel(), (n,))
        return out
