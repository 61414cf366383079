"""How many cores a process may use, for the parts of helisym that work on several at once
(compiler processes, Floquet steps on threads, correlation cases in processes)."""
from __future__ import annotations

import os

__all__ = ["available_cores"]


def available_cores(limit: int | None = None) -> int:
    """The cores this process may use (its CPU affinity on Linux, else ``os.cpu_count()``), at
    most ``limit``; at least 1."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:                               # not on Linux
        n = os.cpu_count() or 1
    return max(1, n if limit is None else min(n, int(limit)))
