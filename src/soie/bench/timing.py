"""The timers the benchmark suites share: medians of repeated calls, traced peak memory.

Speed and memory targets live in the suites, not in timed unit tests: the machine is shared
and noisy, so each figure is the median of several repetitions and ratios are taken within
one run.
"""

from __future__ import annotations

import statistics
import time
import tracemalloc
from collections.abc import Callable

__all__ = ["peak_traced_MiB", "timed_median"]


def timed_median(fn: Callable[[], object], repeat: int) -> float:
    """Median wall time of ``repeat`` calls of ``fn`` after one warm-up call, s.

    Parameters
    ----------
    fn : callable
        The function to time, called without arguments.
    repeat : int
        Number of timed calls (at least one is made).

    Returns
    -------
    float
        Median wall time of one call, s.
    """
    fn()
    times = []
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def peak_traced_MiB(fn: Callable[[], object]) -> float:
    """Peak of the memory allocated through Python (numpy included) during one call, MiB.

    Parameters
    ----------
    fn : callable
        The function to measure, called once without arguments.

    Returns
    -------
    float
        The peak traced by ``tracemalloc`` during the call, MiB.
    """
    tracemalloc.start()
    try:
        fn()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return peak / 2**20
