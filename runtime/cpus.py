"""How many CPUs this process may use: the compiler runs of a build and the figure children share them."""

from __future__ import annotations

import os


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity mask where the system has one, else the machine's), ≥ 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - no affinity masks (macOS, Windows)
        return os.cpu_count() or 1
