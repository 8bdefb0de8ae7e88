"""Named layouts of flat parameter vectors (the ``p`` of generated functions).

A layout is an ordered list of blocks, each a name and a length; the entries are named
``<block>`` (length 1) or ``<block>[i]``. The manifest and the sweep use these names.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Layout:
    """Ordered named blocks of a flat vector."""

    blocks: list[tuple[str, int]] = field(default_factory=list)

    def add(self, name: str, length: int) -> slice:
        """Append a block and return its slice."""
        start = self.size
        self.blocks.append((name, int(length)))
        return slice(start, start + int(length))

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

    def names(self) -> list[str]:
        """Name of every entry, in order."""
        out = []
        for b, n in self.blocks:
            out += [b] if n == 1 else [f"{b}[{i}]" for i in range(n)]
        return out

    def pack(self, values: dict[str, np.ndarray | float]) -> np.ndarray:
        """Assemble a vector from one value (array or scalar) per block."""
        out = np.zeros(self.size)
        for b, n in self.blocks:
            out[self.slice(b)] = np.broadcast_to(np.asarray(values[b], dtype=float).ravel(), (n,))
        return out
