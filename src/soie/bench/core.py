"""The SOIE core benchmark (``soie bench --suite core``): optimisation, map, Monte Carlo."""

from __future__ import annotations

import resource
from typing import Any

import numpy as np

from soie.bench.timing import peak_traced_MiB, timed_median

__all__ = ["bench_core", "floor_timings"]


def floor_timings(repeat: int = 30) -> tuple[float, float]:
    """``floor_s`` and ``exact_cost_101_s``: one 101-point exact-cost call, doubling and closed.

    The condition of ``optimize_exact_s`` (own bias 7.01 deg, partner 2.56 deg, Table I),
    the grid of its first stage (101 lambdas in [0, 1]).

    Parameters
    ----------
    repeat : int
        Timed calls of each (median).

    Returns
    -------
    floor_s, closed_s : float
        Median wall time of one call, s.
    """
    from soie.cost import exact_cost
    from soie.model import LinearAgent, NoiseModel
    from soie.params import paper_defaults

    params = paper_defaults().with_(own_bias_deg=7.01, partner_bias_deg=2.56)
    agent = LinearAgent.from_params(params.agent)
    noise = NoiseModel.from_params(params.noise)
    grid = np.linspace(params.cost.lambda_min, params.cost.lambda_max, 101)
    floor = timed_median(
        lambda: exact_cost(agent, noise, params.cost, grid, solver="doubling"), repeat
    )
    closed = timed_median(lambda: exact_cost(agent, noise, params.cost, grid), repeat)
    return floor, closed


def bench_core(repeat: int | None = None) -> dict[str, Any]:
    """The SOIE core: one exact optimisation, the 8 x 8 map, the 500-path Monte Carlo.

    Keys: ``floor_s`` (the in-run reference: one batched 101-point exact-cost call by
    doubling, ``solver="doubling"``, the core's arithmetic before the closed form),
    ``exact_cost_101_s`` (the same call in closed form, the default), ``optimize_exact_s``,
    ``optimize_over_floor`` (their quotient; aim <= 1), ``map8x8_exact_s`` (aim <= 0.01),
    ``optimize_montecarlo500_s``, ``montecarlo_over_exact`` (speed ratio),
    ``montecarlo500_peak_MiB`` (traced numpy and Python allocations during one Monte Carlo
    optimisation), ``peak_rss_MiB`` (process); the two-agent readings in the same run:
    ``optimize_dyad_s`` (one condition's fixed point), ``optimize_sampled_s`` (the same under
    the sampled model at 1 ms, other equilibria checked; aim <= 2 ``optimize_dyad_s``),
    ``sampled_over_dyad`` (their quotient), ``map8x8_sampled_s`` (aim <= 1 s) and
    ``sampled_lambda_rate_hz`` (one sampled lambda* per second: the rate at which it can be
    re-solved online, 1 / ``optimize_sampled_s``).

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
    floor, closed = floor_timings(max(r_fast, 30))
    t_exact = timed_median(lambda: optimal_impedance(params), r_fast)
    t_map = timed_median(lambda: impedance_map(biases, biases, params), max(3, r_fast // 3))
    mc = MonteCarlo(n_paths=500, seed=0)
    t_mc = timed_median(lambda: optimal_impedance(params, method=mc), r_slow)
    peak_mc = peak_traced_MiB(lambda: optimal_impedance(params, method=mc))
    optimal_impedance(params, reading="sampled")  # compile / load the kernel first
    t_dyad = timed_median(lambda: optimal_impedance(params, reading="dyad"), r_slow)
    t_sampled = timed_median(lambda: optimal_impedance(params, reading="sampled"), r_slow)
    t_map_s = timed_median(lambda: impedance_map(biases, biases, params, reading="sampled"), r_slow)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux
    return {
        "suite": "core",
        "floor_s": floor,
        "exact_cost_101_s": closed,
        "optimize_exact_s": t_exact,
        "optimize_over_floor": t_exact / floor,
        "map8x8_exact_s": t_map,
        "optimize_montecarlo500_s": t_mc,
        "montecarlo_over_exact": t_mc / t_exact,
        "montecarlo500_peak_MiB": peak_mc,
        "peak_rss_MiB": rss,
        "optimize_dyad_s": t_dyad,
        "optimize_sampled_s": t_sampled,
        "sampled_over_dyad": t_sampled / t_dyad,
        "map8x8_sampled_s": t_map_s,
        "sampled_lambda_rate_hz": 1.0 / t_sampled,
        "grid_points": 101,
    }
