"""The benchmarks' one timer: the best wall time of repeated calls."""

from __future__ import annotations

import time


def best_of(fn, repeat: int = 1, *, warm_up: bool = False):
    """Best wall time (s) of ``repeat`` calls of ``fn`` and the last result; ``warm_up``
    makes one untimed call first (numba's cache, page faults)."""
    if warm_up:
        fn()
    best, result = float("inf"), None
    for _ in range(repeat):
        t = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t)
    return best, result
