"""Benchmarks behind ``soie bench --suite NAME``: medians measured in one run.

One module per suite: :mod:`soie.bench.core` (the SOIE core), :mod:`soie.bench.sim` (the
simulation, the controller and the wall-clock loop), :mod:`soie.bench.beyond` (the
beyond-the-paper solvers) and :mod:`soie.bench.lab` (the participant's screen); the timers
they share are in :mod:`soie.bench.timing`. Speed and
memory targets live here, not in timed unit tests: the machine is shared and noisy, so each
figure is the median of several repetitions and ratios are taken within one run.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from soie._errors import InputError
from soie.bench.beyond import bench_beyond
from soie.bench.core import bench_core
from soie.bench.lab import bench_lab
from soie.bench.sim import bench_sim
from soie.bench.timing import timed_median

__all__ = ["SUITES", "run_suite", "timed_median"]


def _bench_sim(repeat: int | None = None) -> dict[str, Any]:
    return {"suite": "sim", **(bench_sim() if repeat is None else bench_sim(runs=repeat))}


def _bench_beyond(repeat: int | None = None) -> dict[str, Any]:
    return {"suite": "beyond", **bench_beyond(repeat=repeat)}


#: The benchmark suites :func:`run_suite` knows, by name: each takes ``repeat`` and
#: returns its keys and times.
SUITES: dict[str, Callable[[int | None], dict[str, Any]]] = {
    "core": bench_core,
    "sim": _bench_sim,
    "beyond": _bench_beyond,
    "lab": bench_lab,
}


def run_suite(name: str, repeat: int | None = None) -> dict[str, Any]:
    """Run one benchmark suite by name.

    Parameters
    ----------
    name : str
        A key of :data:`SUITES`: ``"core"``, ``"sim"``, ``"beyond"`` or ``"lab"``.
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
