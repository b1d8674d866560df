"""Shared by the benchmarks: the best wall time of several repetitions."""

from __future__ import annotations

import time


def best(fn, repeat: int = 5) -> float:
    """Smallest wall time (s) of ``repeat`` calls of ``fn`` (the least disturbed run)."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)
