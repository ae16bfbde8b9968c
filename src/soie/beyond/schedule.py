"""Time-varying impedance lambda(t) optimised over the exact moment equations (SPEC §3).

The paper fixes lambda within a trial and names continuous impedance adjustment as future
work. Here lambda(t) is piecewise linear on K knots over [0, T] (20-40 in practice); its exact
cost and the adjoint gradient are :mod:`soie.beyond.schedule_cost` (re-exported here).

The optimiser is L-BFGS-B with bounds [lambda_min, lambda_max] on the knots (a piecewise
linear schedule then stays within them), started from the constant optimum, a feasible
point. The result keeps the cost of the optimiser's final point (``cost_optimised``) apart
from the cost of the schedule returned (``cost_time_varying``): by default the constant
optimum is returned when the optimiser did not end below it by more than
:data:`IMPROVEMENT_RTOL`. "The returned schedule is never costlier than the constant one" is
therefore a guarantee of that fallback, not a finding; whether the optimiser itself improved
on the constant schedule is ``Schedule.improved``. ``fallback=False`` returns the optimiser's
point whatever its cost.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie._validate import in_range
from soie.beyond.schedule_cost import (
    SPACINGS,
    Spacing,
    discrete_step_derivative,
    interpolation_matrix,
    knot_grid,
    stage_costs,
    time_varying_cost,
)
from soie.cost import exact_cost
from soie.methods import CostEstimate
from soie.model import DEG_PER_RAD, LinearAgent, NoiseModel
from soie.params import RANGES, CostParams, SOIEParams
from soie.search import optimize_conditions

__all__ = [
    "IMPROVEMENT_RTOL",
    "SPACINGS",
    "Schedule",
    "discrete_step_derivative",
    "interpolation_matrix",
    "knot_grid",
    "optimal_schedule",
    "stage_costs",
    "time_varying_cost",
]

#: The most steps a schedule's horizon may have: the schedule keeps a (steps, knots)
#: interpolation matrix and per-step moments (200 000 steps: 20 s at 0.1 ms, about 50 MB).
MAX_SCHEDULE_STEPS = 200_000

#: Relative margin by which the optimiser's cost must fall below the constant optimum's to
#: count as an improvement. Both costs come from the same step recursion, whose rounding is
#: about N eps ~ 1e-13 of the cost for N = 2000; the constant optimum itself is polished in
#: lambda, so re-polishing it moves the cost by far less. 1e-9 is well above both, and far
#: below any gain worth reporting (the smallest measured, zero initial state, is ~4e-5).
IMPROVEMENT_RTOL = 1e-9


@dataclass(frozen=True, eq=False)
class _ExactFrom:
    """Exact cost from a given initial state: a :class:`~soie.methods.CostMethod`."""

    m0: NDArray[np.float64]
    P0: NDArray[np.float64]
    name: str = "exact"

    def cost(
        self, agent: LinearAgent, noise: NoiseModel, cost: CostParams, lam: ArrayLike
    ) -> CostEstimate:
        v = exact_cost(agent, noise, cost, lam, m0=self.m0, P0=self.P0)
        return CostEstimate(value=v, se=np.zeros_like(v))


@dataclass(frozen=True, eq=False)
class Schedule:
    """An optimal time-varying impedance and the constant optimum it is compared with.

    Attributes
    ----------
    knots_s : ndarray, shape (K,)
        Knot times, s.
    lambda_ : ndarray, shape (K,)
        lambda at the knots (piecewise linear in between).
    lambda_constant : float
        The constant optimum (from the same initial state), dimensionless.
    cost_constant : float
        Jbar of the constant optimum, dimensionless.
    cost_time_varying : float
        Jbar of the schedule returned (``lambda_``), dimensionless: ``cost_optimised`` when
        the optimiser's point is returned, ``cost_constant`` when the constant is.
    cost_optimised : float
        Jbar of the optimiser's final point, returned or not, dimensionless.
    improved : bool
        ``cost_optimised < cost_constant - IMPROVEMENT_RTOL * |cost_constant|``: the
        optimiser found a schedule strictly cheaper than the constant optimum.
    fallback_used : bool
        The constant optimum was returned in place of the optimiser's point (only with
        ``fallback=True`` and ``improved`` False).
    lambda_optimised : ndarray, shape (K,)
        The optimiser's final knots (equal to ``lambda_`` unless ``fallback_used``).
    time_s : ndarray, shape (N,)
        Step start times t_k, s.
    lambda_steps : ndarray, shape (N,)
        lambda_k = lambda(t_k).
    error_constant, error_time_varying : ndarray, shape (N,)
        Per-step error part of each cost.
    effort_constant, effort_time_varying : ndarray, shape (N,)
        Per-step effort part.
    initial_error_deg : float
        Initial mean position error m0[0], deg.
    success : bool
        L-BFGS-B reported success (about its own convergence, not about ``improved``).
    message : str
        The solver's message.
    iterations, evaluations : int
        L-BFGS-B iterations and cost/gradient evaluations.
    solve_s : float
        Wall time of the L-BFGS-B solve, s.
    spacing : str
        Knot spacing.
    """

    knots_s: NDArray[np.float64]
    lambda_: NDArray[np.float64]
    lambda_constant: float
    cost_constant: float
    cost_time_varying: float
    cost_optimised: float
    improved: bool
    fallback_used: bool
    lambda_optimised: NDArray[np.float64]
    time_s: NDArray[np.float64]
    lambda_steps: NDArray[np.float64]
    error_constant: NDArray[np.float64]
    error_time_varying: NDArray[np.float64]
    effort_constant: NDArray[np.float64]
    effort_time_varying: NDArray[np.float64]
    initial_error_deg: float
    success: bool
    message: str
    iterations: int
    evaluations: int
    solve_s: float
    spacing: str

    @property
    def reduction(self) -> float:
        """cost_constant - cost_time_varying (>= 0 when the fallback is on)."""
        return self.cost_constant - self.cost_time_varying

    def windows(self, edge_s: float = 1.0) -> dict[str, dict[str, float]]:
        """Where the cost is saved: the reduction of error and effort in three windows.

        ``start`` is [0, edge), ``end`` is [T - edge, T), ``middle`` the rest; each gives
        ``error`` and ``effort`` (constant minus time-varying; positive = saved).

        Parameters
        ----------
        edge_s : float
            Length of the start and end windows, s (at most T / 3).

        Returns
        -------
        dict
            ``{window: {"error": float, "effort": float}}``.
        """
        t = self.time_s
        T = t[-1] + (t[1] - t[0] if t.size > 1 else 0.0)
        edge = min(edge_s, T / 3)
        masks = {"start": t < edge, "end": t >= T - edge}
        masks["middle"] = ~(masks["start"] | masks["end"])
        de = self.error_constant - self.error_time_varying
        du = self.effort_constant - self.effort_time_varying
        return {
            name: {"error": float(np.sum(de[mask])), "effort": float(np.sum(du[mask]))}
            for name, mask in masks.items()
        }

    def to_dict(self) -> dict[str, Any]:
        """The JSON keys of ``soie schedule --json``."""
        return {
            "cost_constant": self.cost_constant,
            "cost_time_varying": self.cost_time_varying,
            "cost_optimised": self.cost_optimised,
            "improved": self.improved,
            "fallback_used": self.fallback_used,
            "improvement_rtol": IMPROVEMENT_RTOL,
            "reduction": self.reduction,
            "reduction_fraction": self.reduction / self.cost_constant
            if self.cost_constant
            else 0.0,
            "lambda_constant": self.lambda_constant,
            "stiffness_constant_Nm_per_rad": self.lambda_constant * DEG_PER_RAD,
            "knots_s": self.knots_s,
            "lambda": self.lambda_,
            "lambda_optimised": self.lambda_optimised,
            "stiffness_Nm_per_rad": self.lambda_ * DEG_PER_RAD,
            "initial_error_deg": self.initial_error_deg,
            "saved_by_window": self.windows(),
            "spacing": self.spacing,
            "success": self.success,
            "message": self.message,
            "iterations": self.iterations,
            "evaluations": self.evaluations,
            "solve_s": self.solve_s,
        }


def optimal_schedule(
    params: SOIEParams,
    *,
    n_knots: int = 30,
    spacing: Spacing = "cosine",
    initial_error_deg: float = 0.0,
    m0: ArrayLike | None = None,
    P0: ArrayLike | None = None,
    maxiter: int = 500,
    grid_points: int = 101,
    fallback: bool = True,
) -> Schedule:
    """Optimise a piecewise-linear lambda(t) by L-BFGS-B with the adjoint gradient.

    Parameters
    ----------
    params : SOIEParams
        One-joint agent, noise condition, cost (bounds of lambda from ``params.cost``).
    n_knots : int
        Number of knots K (20-40 recommended).
    spacing : {"cosine", "uniform"}
        Knot placement (:func:`knot_grid`).
    initial_error_deg : float
        Initial mean position error, deg (shorthand for ``m0 = [e, 0]``).
    m0, P0 : array_like, optional
        Initial mean (2,) and covariance (2, 2), deg; ``m0`` overrides ``initial_error_deg``.
    maxiter : int
        L-BFGS-B iteration limit.
    grid_points : int
        Grid of the constant optimum's search.
    fallback : bool
        Return the constant optimum when the optimiser did not improve on it (``improved``
        False); ``False`` returns the optimiser's final point whatever its cost.

    Returns
    -------
    Schedule
        ``cost_optimised`` and ``improved`` describe the optimiser's point either way.
    """
    from scipy.optimize import minimize

    if maxiter < 1:
        raise InputError(f"maxiter must be >= 1, got {maxiter}")
    # An angle within half a turn, as the parameter objects bound every angle: far past it
    # the moment recursion overflows before any check on the result could catch it.
    e0 = in_range("initial error", initial_error_deg, *RANGES["bias_deg"], "deg")
    if params.cost.n_steps > MAX_SCHEDULE_STEPS:
        raise InputError(
            f"the schedule evaluates every step: horizon/dt = {params.cost.n_steps:.3g} steps "
            f"is more than {MAX_SCHEDULE_STEPS}; give a larger --dt or a shorter --horizon"
        )
    m_init = np.array([e0, 0.0]) if m0 is None else np.asarray(m0, dtype=float)
    P_init = np.zeros((2, 2)) if P0 is None else np.asarray(P0, dtype=float)
    if m_init.shape != (2,) or P_init.shape != (2, 2):
        raise InputError("initial mean and covariance must have shapes (2,) and (2, 2), deg")
    agent = LinearAgent.from_params(params.agent)
    noise = NoiseModel.from_params(params.noise)
    cost = params.cost
    lo, hi = cost.lambda_min, cost.lambda_max
    const = optimize_conditions(
        agent, noise, cost, method=_ExactFrom(m_init, P_init), grid_points=grid_points
    )
    lam_c = float(const.lam[0])
    knots = knot_grid(cost.horizon_s, n_knots, spacing)
    times = np.arange(cost.n_steps, dtype=float) * cost.dt_s
    Bm = interpolation_matrix(knots, times)

    def fun(theta: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
        J, grad = time_varying_cost(
            agent, noise, cost, Bm @ theta, m0=m_init, P0=P_init, gradient=True
        )
        assert grad is not None
        return J, Bm.T @ grad

    theta0 = np.full(knots.size, lam_c)
    # The constant optimum's cost through the same recursion as the schedule's, so that the
    # comparison below is not blurred by the rounding of two evaluation orders.
    cost_c = time_varying_cost(agent, noise, cost, Bm @ theta0, m0=m_init, P0=P_init)[0]
    t0 = time.perf_counter()
    res = minimize(
        fun,
        theta0,
        jac=True,
        method="L-BFGS-B",
        bounds=[(lo, hi)] * knots.size,
        options={"maxiter": int(maxiter), "ftol": 1e-13, "gtol": 1e-9},
    )
    solve_s = time.perf_counter() - t0
    theta_opt = np.clip(np.asarray(res.x, dtype=float), lo, hi)
    cost_opt = time_varying_cost(agent, noise, cost, Bm @ theta_opt, m0=m_init, P0=P_init)[0]
    # A NaN cost is no improvement (the comparison is False).
    improved = bool(cost_opt < cost_c - IMPROVEMENT_RTOL * abs(cost_c))
    fallback_used = fallback and not improved
    theta, cost_tv = (theta0, cost_c) if fallback_used else (theta_opt, cost_opt)
    lam_steps = Bm @ theta
    err_c, eff_c = stage_costs(
        agent, noise, cost, np.full(cost.n_steps, lam_c), m0=m_init, P0=P_init
    )
    err_t, eff_t = stage_costs(agent, noise, cost, lam_steps, m0=m_init, P0=P_init)
    return Schedule(
        knots_s=knots,
        lambda_=theta,
        lambda_constant=lam_c,
        cost_constant=cost_c,
        cost_time_varying=float(cost_tv),
        cost_optimised=float(cost_opt),
        improved=improved,
        fallback_used=fallback_used,
        lambda_optimised=theta_opt,
        time_s=times,
        lambda_steps=lam_steps,
        error_constant=err_c,
        error_time_varying=err_t,
        effort_constant=eff_c,
        effort_time_varying=eff_t,
        initial_error_deg=float(m_init[0]),
        success=bool(res.success),
        message=str(res.message),
        iterations=int(res.nit),
        evaluations=int(res.nfev),
        solve_s=solve_s,
        spacing=spacing,
    )
