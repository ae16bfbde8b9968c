"""Benchmarks behind ``soie bench --suite NAME``: medians measured in one run.

Speed and memory targets live here, not in timed unit tests: the machine is shared and
noisy, so each figure is the median of several repetitions and ratios are taken within
one run.
"""

from __future__ import annotations

import resource
import statistics
import time
import tracemalloc
from collections.abc import Callable
from typing import Any

import numpy as np

from soie._errors import InputError

__all__ = ["SUITES", "bench_core", "run_suite", "timed_median"]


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


def _peak_traced_MiB(fn: Callable[[], object]) -> float:
    """Peak of memory allocated through Python (numpy included) during ``fn``, MiB."""
    tracemalloc.start()
    try:
        fn()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return peak / 2**20


def bench_core(repeat: int | None = None) -> dict[str, Any]:
    """The SOIE core: one exact optimisation, the 8 x 8 map, the 500-path Monte Carlo.

    Keys: ``optimize_exact_s``, ``map8x8_exact_s``, ``optimize_montecarlo500_s``,
    ``montecarlo_over_exact`` (speed ratio), ``montecarlo500_peak_MiB`` (traced numpy and
    Python allocations during one Monte Carlo optimisation), ``peak_rss_MiB`` (process).

    Parameters
    ----------
    repeat : int, optional
        Repetitions of each timing; by default 30 for the exact optimisation, 10 for the
        map and 3 for the Monte Carlo (which is capped at 3).

    Returns
    -------
    dict
        The figures above, times in s, memory in MiB, with ``suite`` and ``grid_points``.
    """
    from soie.impedance_map import impedance_map
    from soie.methods import MonteCarlo
    from soie.optimize import optimal_impedance
    from soie.params import paper_defaults

    params = paper_defaults().with_(own_bias_deg=7.01, partner_bias_deg=2.56)
    biases = np.arange(8.0)
    r_fast = 30 if repeat is None else repeat
    r_slow = 3 if repeat is None else max(1, min(repeat, 3))
    t_exact = timed_median(lambda: optimal_impedance(params), r_fast)
    t_map = timed_median(lambda: impedance_map(biases, biases, params), max(3, r_fast // 3))
    mc = MonteCarlo(n_paths=500, seed=0)
    t_mc = timed_median(lambda: optimal_impedance(params, method=mc), r_slow)
    peak_mc = _peak_traced_MiB(lambda: optimal_impedance(params, method=mc))
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux
    return {
        "suite": "core",
        "optimize_exact_s": t_exact,
        "map8x8_exact_s": t_map,
        "optimize_montecarlo500_s": t_mc,
        "montecarlo_over_exact": t_mc / t_exact,
        "montecarlo500_peak_MiB": peak_mc,
        "peak_rss_MiB": rss,
        "grid_points": 101,
    }


def _bench_sim(repeat: int | None = None) -> dict[str, Any]:
    from soie.bench_sim import bench_sim

    return {"suite": "sim", **(bench_sim() if repeat is None else bench_sim(runs=repeat))}


def _bench_beyond(repeat: int | None = None) -> dict[str, Any]:
    from soie.beyond.bench import bench_beyond

    return {"suite": "beyond", **bench_beyond(repeat=repeat)}


#: The benchmark suites :func:`run_suite` knows, by name: each takes ``repeat`` and
#: returns its keys and times.
SUITES: dict[str, Callable[[int | None], dict[str, Any]]] = {
    "core": bench_core,
    "sim": _bench_sim,
    "beyond": _bench_beyond,
}


def run_suite(name: str, repeat: int | None = None) -> dict[str, Any]:
    """Run one benchmark suite by name.

    Parameters
    ----------
    name : str
        A key of :data:`SUITES`: ``"core"``, ``"sim"`` or ``"beyond"``.
    repeat : int, optional
        Repetitions of each timing (>= 1); the suite's own defaults when None.

    Returns
    -------
    dict
        The suite's figures, its name under ``suite``.
    """
    if name not in SUITES:
        raise InputError(f"unknown benchmark suite {name!r}: use one of {', '.join(SUITES)}")
    if repeat is not None and repeat < 1:
        raise InputError("--repeat must be >= 1")
    return SUITES[name](repeat)
