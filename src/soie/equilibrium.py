"""Two-agent SOIE: each agent's best response to the other, and their fixed point.

Both agents are modelled (:mod:`soie.joint`: the 4-D closed loop, its exact moments and each
agent's own Jbar); an agent's best response to the other (:func:`best_response`, batched in
:mod:`soie.responses`) is the lambda that minimises its own Jbar with the other's
held. The two-agent SOIE is the Nash equilibrium of the two best responses, found by
relaxed (Jacobi) best-response iteration, for one dyad (:func:`fixed_point`) or for a grid
of sensing biases in lock step (:func:`fixed_point_map`, and any batch of conditions,
:func:`fixed_points`). It is the core of the ``dyad`` reading (:mod:`soie.readings`), moved
here from ``soie.beyond`` so that the core can reach it; ``soie.beyond`` re-exports it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie._validate import at_least, finite, positive
from soie.joint import Dyad, initial_moments, joint_system
from soie.model import DEG_PER_RAD, LinearAgent, NoiseModel
from soie.moments import steady_state
from soie.responses import best_responses, iterate_best_responses
from soie.search import optimize_conditions

__all__ = [
    "FixedPoint",
    "FixedPointBatch",
    "FixedPointMap",
    "best_response",
    "fixed_point",
    "fixed_point_map",
    "fixed_points",
]


def best_response(
    dyad: Dyad,
    other_lambda: float,
    *,
    who: Literal["own", "partner"] = "own",
    m0: ArrayLike | None = None,
    P0: ArrayLike | None = None,
    grid_points: int = 101,
) -> tuple[float, float]:
    """One member's optimal lambda given the other's, and its cost.

    The search is the one of :func:`soie.optimize.optimal_impedance` (a grid of
    ``grid_points`` over the member's bounds, zoom, parabolic polish) on the member's own
    two-agent Jbar.

    Parameters
    ----------
    dyad : Dyad
        The two agents.
    other_lambda : float
        The other member's lambda, held fixed, dimensionless.
    who : {"own", "partner"}
        Whose best response.
    m0, P0 : array_like, optional
        Joint initial mean (4,) and covariance (4, 4), deg; zero by default.
    grid_points : int
        Grid of the search.

    Returns
    -------
    lambda, cost : float
    """
    index = 0 if who == "own" else 1
    if who not in ("own", "partner"):
        raise InputError(f"who must be 'own' or 'partner', got {who!r}")
    m_init, P_init = initial_moments(m0, P0)
    lam, c, _ = best_responses(
        dyad,
        index,
        np.array([finite("other lambda", other_lambda)]),
        np.array([dyad.own.sensing_bias_deg]),
        np.array([dyad.partner.sensing_bias_deg]),
        m_init,
        P_init,
        grid_points,
    )
    return float(lam[0]), float(c[0])


@dataclass(frozen=True, eq=False)
class FixedPoint:
    """The two-agent SOIE equilibrium of one dyad.

    Attributes
    ----------
    lambda_self, lambda_partner : float
        Impedance parameters lambda at the end of the iteration, dimensionless.
    cost_self, cost_partner : float
        Each agent's Jbar there, dimensionless.
    iterations : int
        Best-response rounds done.
    converged : bool
        The fixed-point residual ``max |BR(lambda) - lambda|`` fell below ``tol``.
    status : str
        "converged", "cycle" (the iterates repeat with a period >= 2) or "max_iterations".
    residual : float
        The last fixed-point residual, in units of lambda (dimensionless).
    relaxation : float
        omega of ``lambda <- (1 - omega) lambda + omega BR(lambda)``, dimensionless, in
        (0, 1] (1: plain iteration).
    history : ndarray, shape (iterations + 1, 2)
        The iterates, starting point first.
    lambda_one_agent : float
        The own agent's one-agent optimum lambda, dimensionless (the partner's uncoupled
        error as haptic bias).
    lambda_partner_one_agent : float
        The partner's one-agent optimum lambda, dimensionless, in its own frame.
    steady_error_self_deg, steady_error_partner_deg : float
        Stationary mean errors of the two agents at the fixed point (common frame), deg.
    dyad : Dyad
        The problem.
    partner_fixed : bool
        The partner's lambda was held at its start (one best response of the own agent).
    """

    lambda_self: float
    lambda_partner: float
    cost_self: float
    cost_partner: float
    iterations: int
    converged: bool
    status: str
    residual: float
    relaxation: float
    history: NDArray[np.float64]
    lambda_one_agent: float
    lambda_partner_one_agent: float
    steady_error_self_deg: float
    steady_error_partner_deg: float
    dyad: Dyad
    partner_fixed: bool = False

    @property
    def stiffness_self_Nm_per_rad(self) -> float:
        """lambda_self 180/pi, Nm/rad."""
        return self.lambda_self * DEG_PER_RAD

    @property
    def stiffness_partner_Nm_per_rad(self) -> float:
        """lambda_partner 180/pi, Nm/rad."""
        return self.lambda_partner * DEG_PER_RAD

    def to_dict(self) -> dict[str, Any]:
        """The JSON keys of ``soie two-agent --json``."""
        d = self.dyad
        return {
            "lambda_self": self.lambda_self,
            "lambda_partner": self.lambda_partner,
            "stiffness_self_Nm_per_rad": self.stiffness_self_Nm_per_rad,
            "stiffness_partner_Nm_per_rad": self.stiffness_partner_Nm_per_rad,
            "cost_self": self.cost_self,
            "cost_partner": self.cost_partner,
            "iterations": self.iterations,
            "converged": self.converged,
            "status": self.status,
            "residual": self.residual,
            "relaxation": self.relaxation,
            "partner_fixed": self.partner_fixed,
            "lambda_one_agent": self.lambda_one_agent,
            "stiffness_one_agent_Nm_per_rad": self.lambda_one_agent * DEG_PER_RAD,
            "lambda_partner_one_agent": self.lambda_partner_one_agent,
            "stiffness_partner_one_agent_Nm_per_rad": self.lambda_partner_one_agent * DEG_PER_RAD,
            "steady_error_self_deg": self.steady_error_self_deg,
            "steady_error_partner_deg": self.steady_error_partner_deg,
            "own_bias_deg": d.own.sensing_bias_deg,
            "partner_sensing_bias_deg": d.partner.sensing_bias_deg,
            "haptic_std_deg": d.haptic_std_deg,
            "bias_sides": d.bias_sides,
            "history": self.history,
        }


def _one_agent_start(
    dyad: Dyad, own_bias: NDArray[np.float64], partner_bias: NDArray[np.float64], grid_points: int
) -> NDArray[np.float64]:
    """Both members' one-agent optima, (C, 2), batched over conditions."""
    out = []
    for who in ("own", "partner"):
        p = dyad.one_agent_params(who)
        me, other = (own_bias, partner_bias) if who == "own" else (partner_bias, own_bias)
        noise = NoiseModel.create(
            own_bias_deg=me.reshape(-1, 1),
            own_std_deg=p.noise.own_std_deg,
            partner_bias_deg=dyad.sign * other.reshape(-1, 1),
            partner_std_deg=p.noise.partner_std_deg,
            motor_std_Nm=p.noise.motor_std_Nm,
        )
        r = optimize_conditions(
            LinearAgent.from_params(p.agent), noise, p.cost, grid_points=grid_points
        )
        out.append(np.asarray(r.lam, dtype=float))
    return np.stack(out, axis=-1)


def _check_iteration_args(relaxation: float, tol: float, max_iter: int, grid_points: int) -> None:
    if not (0.0 < finite("relaxation", relaxation) <= 1.0):
        raise InputError(f"relaxation must be in (0, 1], got {relaxation:g}")
    positive("tol", tol)
    at_least("max_iter", max_iter, 1)
    at_least("grid_points", grid_points, 3)


def fixed_point(
    dyad: Dyad,
    *,
    start: tuple[float, float] | None = None,
    fix_partner: float | None = None,
    relaxation: float = 1.0,
    tol: float = 1e-6,
    max_iter: int = 100,
    grid_points: int = 101,
    m0: ArrayLike | None = None,
    P0: ArrayLike | None = None,
) -> FixedPoint:
    """The two-agent SOIE: iterate both best responses to a fixed point.

    ``lambda <- (1 - omega) lambda + omega [BR_own(lambda~), BR_partner(lambda)]`` (both
    best responses from the same iterate, a Jacobi sweep, which keeps symmetric dyads
    symmetric), until ``max |BR(lambda) - lambda| < tol``.

    Parameters
    ----------
    dyad : Dyad
        The two agents.
    start : (float, float), optional
        Starting lambdas; default both members' one-agent optima.
    fix_partner : float, optional
        Hold the partner's lambda at this value (dimensionless): the result is the own
        agent's best response to it (one round; ``converged`` is True after it).
    relaxation : float
        omega in (0, 1]; below 1 it damps oscillating iterations.
    tol : float
        Fixed-point tolerance on lambda.
    max_iter : int
        Rounds before giving up (status "max_iterations" or "cycle").
    grid_points : int
        Grid of each best-response search.
    m0, P0 : array_like, optional
        Joint initial mean (4,) and covariance (4, 4), deg; zero by default.

    Returns
    -------
    FixedPoint
    """
    _check_iteration_args(relaxation, tol, max_iter, grid_points)
    m_init, P_init = initial_moments(m0, P0)
    ob = np.array([dyad.own.sensing_bias_deg])
    pb = np.array([dyad.partner.sensing_bias_deg])
    one = _one_agent_start(dyad, ob, pb, grid_points)
    if fix_partner is not None:
        x0 = np.array([[one[0, 0], finite("fixed partner lambda", fix_partner)]])
    elif start is not None:
        x0 = np.array([[finite("start", start[0]), finite("start", start[1])]])
    else:
        x0 = one.copy()
    r = iterate_best_responses(
        dyad,
        ob,
        pb,
        x0,
        relaxation=1.0 if fix_partner is not None else relaxation,
        tol=tol if fix_partner is None else math.inf,
        max_iter=1 if fix_partner is not None else max_iter,
        grid_points=grid_points,
        m0=m_init,
        P0=P_init,
        fixed_partner=fix_partner is not None,
    )
    agent, noise = joint_system(dyad)
    ss = steady_state(agent, noise, r.lam[0], dt_s=dyad.own.cost.dt_s)
    return FixedPoint(
        lambda_self=float(r.lam[0, 0]),
        lambda_partner=float(r.lam[0, 1]),
        cost_self=float(r.cost[0, 0]),
        cost_partner=float(r.cost[0, 1]),
        iterations=int(r.iterations[0]),
        converged=bool(r.status[0] == "converged"),
        status=str(r.status[0]),
        residual=float(r.residual[0]) if fix_partner is None else 0.0,
        relaxation=relaxation,
        history=r.history[0],
        lambda_one_agent=float(one[0, 0]),
        lambda_partner_one_agent=float(one[0, 1]),
        steady_error_self_deg=float(ss.mean[0]),
        steady_error_partner_deg=float(ss.mean[1]),
        dyad=dyad,
        partner_fixed=fix_partner is not None,
    )


@dataclass(frozen=True, eq=False)
class FixedPointBatch:
    """Two-agent fixed points of C conditions (pairs of sensing biases), from :func:`fixed_points`.

    Attributes
    ----------
    own_bias_deg, partner_bias_deg : ndarray, shape (C,)
        Sensing biases of the own agent and of the partner in each condition, deg.
    lam : ndarray, shape (C, 2)
        lambda of the own agent (column 0) and of the partner (column 1) at the end of the
        iteration, dimensionless.
    cost : ndarray, shape (C, 2)
        Each agent's own Jbar there, dimensionless.
    lambda_one_agent : ndarray, shape (C, 2)
        Both members' one-agent optima (the starting point), dimensionless.
    iterations : ndarray of int, shape (C,)
        Best-response rounds done.
    status : ndarray of str, shape (C,)
        "converged", "cycle" or "max_iterations" (see :class:`FixedPoint`).
    """

    own_bias_deg: NDArray[np.float64]
    partner_bias_deg: NDArray[np.float64]
    lam: NDArray[np.float64]
    cost: NDArray[np.float64]
    lambda_one_agent: NDArray[np.float64]
    iterations: NDArray[np.int64]
    status: NDArray[np.str_]

    @property
    def converged(self) -> NDArray[np.bool_]:
        """Where the iteration converged, shape (C,)."""
        return np.asarray(self.status == "converged")


def _alike(dyad: Dyad) -> bool:
    """The two members are the same agent but for their sensing bias."""
    return replace(dyad.own, sensing_bias_deg=0.0) == replace(dyad.partner, sensing_bias_deg=0.0)


def fixed_points(
    dyad: Dyad,
    own_bias_deg: ArrayLike,
    partner_bias_deg: ArrayLike,
    *,
    relaxation: float = 1.0,
    tol: float = 1e-6,
    max_iter: int = 100,
    grid_points: int = 101,
    mirror: bool = True,
) -> FixedPointBatch:
    """Fixed points of C conditions (pairs of sensing biases), iterated in lock step.

    Parameters
    ----------
    dyad : Dyad
        Everything but the sensing biases, which each condition overrides.
    own_bias_deg, partner_bias_deg : array_like, shape (C,)
        Sensing biases of the own agent and of the partner, deg.
    relaxation, tol, max_iter, grid_points
        As in :func:`fixed_point`.
    mirror : bool
        When the two members are alike but for their biases, solve each unordered pair
        once: the fixed point of (b2, b1) is that of (b1, b2) with the members swapped
        (default True; the iteration is mirror-symmetric, so this only saves time).

    Returns
    -------
    FixedPointBatch
        lambdas, costs, starts, rounds and status of each condition.
    """
    _check_iteration_args(relaxation, tol, max_iter, grid_points)
    ob, pb = np.broadcast_arrays(
        np.atleast_1d(np.asarray(own_bias_deg, dtype=float)),
        np.atleast_1d(np.asarray(partner_bias_deg, dtype=float)),
    )
    if ob.ndim != 1 or ob.size == 0:
        raise InputError("fixed points need 1-D, non-empty arrays of sensing biases")
    if not (np.all(np.isfinite(ob)) and np.all(np.isfinite(pb))):
        raise InputError("the sensing biases must be finite")
    swap = np.zeros(ob.size, dtype=bool)
    solve_o, solve_p = ob, pb
    back = np.arange(ob.size)
    if mirror and _alike(dyad):
        swap = ob > pb
        lo, hi = np.where(swap, pb, ob), np.where(swap, ob, pb)
        pairs, back = np.unique(np.stack([lo, hi], axis=-1), axis=0, return_inverse=True)
        back = np.asarray(back).reshape(-1)
        solve_o, solve_p = pairs[:, 0].copy(), pairs[:, 1].copy()
    one = _one_agent_start(dyad, solve_o, solve_p, grid_points)
    r = iterate_best_responses(
        dyad,
        solve_o,
        solve_p,
        one,
        relaxation=relaxation,
        tol=tol,
        max_iter=max_iter,
        grid_points=grid_points,
        m0=None,
        P0=None,
        fixed_partner=False,
    )

    def spread(x: NDArray[Any]) -> NDArray[Any]:
        y = x[back]
        if y.ndim == 2:
            y = np.where(swap[:, None], y[:, ::-1], y)
        return y

    return FixedPointBatch(
        own_bias_deg=ob.copy(),
        partner_bias_deg=pb.copy(),
        lam=spread(r.lam),
        cost=spread(r.cost),
        lambda_one_agent=spread(one),
        iterations=spread(r.iterations),
        status=spread(r.status),
    )


@dataclass(frozen=True, eq=False)
class FixedPointMap:
    """Two-agent fixed points over a grid of own x partner sensing biases.

    Attributes
    ----------
    own_bias_deg : ndarray, shape (A,)
    partner_bias_deg : ndarray, shape (P,)
        Partner sensing biases (two-agent reading), deg.
    lambda_self, lambda_partner : ndarray, shape (A, P)
    lambda_one_agent : ndarray, shape (A, P)
        The own agent's one-agent optimum for the same numbers read as (delta_nu, delta_mu).
    iterations : ndarray of int, shape (A, P)
    status : ndarray of str, shape (A, P)
    dyad : Dyad
        The dyad whose biases the grid overrides.
    """

    own_bias_deg: NDArray[np.float64]
    partner_bias_deg: NDArray[np.float64]
    lambda_self: NDArray[np.float64]
    lambda_partner: NDArray[np.float64]
    lambda_one_agent: NDArray[np.float64]
    iterations: NDArray[np.int64]
    status: NDArray[np.str_]
    dyad: Dyad

    @property
    def converged(self) -> NDArray[np.bool_]:
        """Where the iteration converged, shape (A, P)."""
        return np.asarray(self.status == "converged")

    def to_dict(self) -> dict[str, Any]:
        """JSON form: axes, lambdas and stiffnesses (rows own bias, columns partner bias)."""
        return {
            "own_bias_deg": self.own_bias_deg,
            "partner_bias_deg": self.partner_bias_deg,
            "lambda_self": self.lambda_self,
            "lambda_partner": self.lambda_partner,
            "lambda_one_agent": self.lambda_one_agent,
            "stiffness_self_Nm_per_rad": self.lambda_self * DEG_PER_RAD,
            "stiffness_one_agent_Nm_per_rad": self.lambda_one_agent * DEG_PER_RAD,
            "iterations": self.iterations,
            "status": self.status.tolist(),
            "bias_sides": self.dyad.bias_sides,
            "haptic_std_deg": self.dyad.haptic_std_deg,
        }


def fixed_point_map(
    own_bias_deg: ArrayLike,
    partner_bias_deg: ArrayLike,
    dyad: Dyad,
    *,
    relaxation: float = 1.0,
    tol: float = 1e-6,
    max_iter: int = 100,
    grid_points: int = 101,
) -> FixedPointMap:
    """Fixed points for every own x partner sensing bias, iterated in lock step.

    Parameters
    ----------
    own_bias_deg : array_like, shape (A,)
        Own sensing biases, deg.
    partner_bias_deg : array_like, shape (P,)
        Partner sensing biases, deg.
    dyad : Dyad
        Everything else (its own biases are overridden).
    relaxation, tol, max_iter, grid_points
        As in :func:`fixed_point`.
    """
    _check_iteration_args(relaxation, tol, max_iter, grid_points)
    a = np.atleast_1d(np.asarray(own_bias_deg, dtype=float))
    p = np.atleast_1d(np.asarray(partner_bias_deg, dtype=float))
    if a.ndim != 1 or p.ndim != 1 or a.size == 0 or p.size == 0:
        raise InputError("the fixed-point map needs 1-D, non-empty own and partner bias grids")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(p))):
        raise InputError("the bias grids must be finite")
    A, P = np.meshgrid(a, p, indexing="ij")
    r = fixed_points(
        dyad,
        A.ravel(),
        P.ravel(),
        relaxation=relaxation,
        tol=tol,
        max_iter=max_iter,
        grid_points=grid_points,
        mirror=False,
    )
    shape = (a.size, p.size)
    return FixedPointMap(
        own_bias_deg=a,
        partner_bias_deg=p,
        lambda_self=r.lam[:, 0].reshape(shape),
        lambda_partner=r.lam[:, 1].reshape(shape),
        lambda_one_agent=r.lambda_one_agent[:, 0].reshape(shape),
        iterations=r.iterations.reshape(shape),
        status=r.status.reshape(shape),
        dyad=dyad,
    )
