"""Benchmarks of the beyond-the-paper solvers (``soie bench --suite beyond``)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from soie.bench.timing import timed_median

__all__ = ["bench_beyond"]


def bench_beyond(repeat: int | None = None) -> dict[str, Any]:
    """Median wall times of the schedule solve, the two-agent fixed point and one adaptation.

    Keys: ``schedule_solve_s`` (L-BFGS-B over 30 knots, T = 20 s, 2000 steps, NS with a 5 deg
    initial error; the solver alone), ``schedule_total_s`` (with the constant optimum and
    the per-step breakdown), ``schedule_evaluations`` (cost + gradient evaluations),
    ``schedule_cost_gradient_s`` (one cost + adjoint gradient), ``two_agent_fixed_point_s``
    (NS with partner motor noise 0.2 Nm) and its ``two_agent_iterations``,
    ``adaptation_trial_s`` (one 20 s adaptive trial at 1 kHz with its offline twin).

    Parameters
    ----------
    repeat : int, optional
        Repetitions for the medians (default 5).

    Returns
    -------
    dict
        The keys above (seconds, counts).
    """
    from soie.beyond.adapt import adaptation_map, simulate_adaptation
    from soie.beyond.schedule import optimal_schedule, time_varying_cost
    from soie.equilibrium import fixed_point
    from soie.joint import Dyad
    from soie.model import LinearAgent, NoiseModel
    from soie.params import paper_defaults

    r = 5 if repeat is None else max(1, repeat)
    params = paper_defaults().with_(own_bias_deg=7.01, partner_bias_deg=2.56)
    solves: list[float] = []
    evaluations = 0

    def run_schedule() -> None:
        nonlocal evaluations
        s = optimal_schedule(params, n_knots=30, initial_error_deg=5.0)
        solves.append(s.solve_s)
        evaluations = s.evaluations

    t_total = timed_median(run_schedule, r)
    agent = LinearAgent.from_params(params.agent)
    noise = NoiseModel.from_params(params.noise)
    lam = np.full(params.cost.n_steps, 0.11)
    t_grad = timed_median(
        lambda: time_varying_cost(agent, noise, params.cost, lam, gradient=True), 3 * r
    )
    dyad = Dyad.from_params(params, partner_motor_std_Nm=0.2)
    iterations = 0

    def run_fixed_point() -> None:
        nonlocal iterations
        iterations = fixed_point(dyad).iterations

    t_fp = timed_median(run_fixed_point, r)
    imap = adaptation_map(paper_defaults())
    t0 = time.perf_counter()
    simulate_adaptation(7.01, 2.56, impedance=imap)
    t_adapt = time.perf_counter() - t0
    return {
        "schedule_solve_s": float(np.median(solves)),
        "schedule_total_s": t_total,
        "schedule_evaluations": evaluations,
        "schedule_cost_gradient_s": t_grad,
        "two_agent_fixed_point_s": t_fp,
        "two_agent_iterations": iterations,
        "adaptation_trial_s": t_adapt,
    }
