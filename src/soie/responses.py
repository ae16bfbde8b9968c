"""Best responses in the two-agent SOIE, batched over conditions.

A member's best response to the other's lambda minimises its own two-agent Jbar
(:func:`soie.joint.two_agent_costs`) over its own bounds, with the search of
:func:`soie.search.optimize_conditions` (grid, zoom, parabolic polish), for C conditions
in one call. :mod:`soie.equilibrium` builds on them: the best response of one dyad and the
fixed point of the two (the ``dyad`` reading of :mod:`soie.readings`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie.joint import Dyad, two_agent_costs
from soie.methods import CostEstimate
from soie.model import LinearAgent, NoiseModel
from soie.search import optimize_conditions

__all__ = [
    "BestResponseIteration",
    "PairCosts",
    "best_responses",
    "best_responses_near",
    "detect_cycle",
    "iterate_best_responses",
]


#: Both members' costs of a batch of lambda pairs, ``costs(lam_own, lam_partner, own_bias,
#: partner_bias) -> (cost_own, cost_partner)``: another model of the pair than
#: :func:`soie.joint.two_agent_costs` (the ``sampled`` reading, :mod:`soie.sampled`).
PairCosts = Callable[..., tuple[NDArray[np.float64], NDArray[np.float64]]]


def _pair_costs(
    dyad: Dyad,
    costs: PairCosts | None,
    lam_own: ArrayLike,
    lam_partner: ArrayLike,
    own_bias: ArrayLike,
    partner_bias: ArrayLike,
    m0: NDArray[np.float64] | None,
    P0: NDArray[np.float64] | None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    if costs is not None:
        return costs(lam_own, lam_partner, own_bias, partner_bias)
    return two_agent_costs(
        dyad,
        lam_own,
        lam_partner,
        own_bias_deg=own_bias,
        partner_bias_deg=partner_bias,
        m0=m0,
        P0=P0,
    )


@dataclass(frozen=True, eq=False)
class _BestResponseCost:
    """A :class:`~soie.methods.CostMethod` that scores one member's lambda, the other's fixed.

    ``optimize_conditions`` calls ``cost(agent, noise, cost, lam)`` with ``lam`` of shape
    (*batch, 1) broadcasting against the C conditions as (C, 1); the one-joint agent and
    noise it passes are placeholders and are ignored. The search runs on u in [0, 1],
    mapped to each condition's window ``lambda = lo + span u``.
    """

    dyad: Dyad
    who: int
    other: NDArray[np.float64]  # (C, 1)
    own_bias: NDArray[np.float64]  # (C, 1)
    partner_bias: NDArray[np.float64]  # (C, 1)
    m0: NDArray[np.float64] | None
    P0: NDArray[np.float64] | None
    lo: NDArray[np.float64]  # (C, 1)
    span: NDArray[np.float64]  # (C, 1)
    costs: PairCosts | None = None
    name: str = "exact"

    def cost(self, agent: Any, noise: Any, cost: Any, lam: ArrayLike) -> CostEstimate:
        mine = self.lo + self.span * np.asarray(lam, dtype=float)[..., 0]
        first, second = (mine, self.other) if self.who == 0 else (self.other, mine)
        values = _pair_costs(
            self.dyad, self.costs, first, second, self.own_bias, self.partner_bias, self.m0, self.P0
        )
        v = values[self.who]
        return CostEstimate(value=v, se=np.zeros_like(v))


def best_responses(
    dyad: Dyad,
    who: int,
    other: NDArray[np.float64],
    own_bias: NDArray[np.float64],
    partner_bias: NDArray[np.float64],
    m0: NDArray[np.float64] | None,
    P0: NDArray[np.float64] | None,
    grid_points: int,
    window: NDArray[np.float64] | None = None,
    zoom: tuple[int, int] = (21, 4),
    costs: PairCosts | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Best responses of member ``who`` for C conditions at once.

    Parameters
    ----------
    dyad : Dyad
        The two agents (its sensing biases are overridden by ``own_bias``, ``partner_bias``).
    who : int
        0 for the own agent, 1 for the partner.
    other : ndarray, shape (C,)
        The other member's lambda in each condition, held fixed, dimensionless.
    own_bias, partner_bias : ndarray, shape (C,)
        Sensing biases of each condition, deg (see :func:`soie.joint.joint_system`).
    m0, P0 : ndarray or None
        Joint initial mean (4,) and covariance (4, 4), deg; None for zero.
    grid_points : int
        Grid of each search.
    window : ndarray, shape (C, 2), optional
        Restricts each search to [lo, hi], clipped to the member's bounds, dimensionless.
    zoom : (int, int)
        (zoom_points, zoom_levels) of the refine.
    costs : callable, optional
        The pair's costs (:data:`PairCosts`); :func:`soie.joint.two_agent_costs` of
        ``dyad`` by default.

    Returns
    -------
    lambda, cost : ndarray, shape (C,)
        The best responses (dimensionless) and the member's Jbar there.
    on_edge : ndarray of bool, shape (C,)
        The minimiser sits on a window edge that is not one of the member's bounds (the
        window missed the minimum).
    """
    C = other.shape[0]
    member = dyad.own if who == 0 else dyad.partner
    lo_b, hi_b = member.cost.lambda_min, member.cost.lambda_max
    if window is None:
        lo = np.full(C, lo_b)
        hi = np.full(C, hi_b)
    else:
        lo = np.clip(window[:, 0], lo_b, hi_b)
        hi = np.clip(window[:, 1], lo_b, hi_b)
    span = hi - lo
    method = _BestResponseCost(
        dyad=dyad,
        who=who,
        other=other.reshape(C, 1),
        own_bias=own_bias.reshape(C, 1),
        partner_bias=partner_bias.reshape(C, 1),
        m0=m0,
        P0=P0,
        lo=lo.reshape(C, 1),
        span=span.reshape(C, 1),
        costs=costs,
    )
    placeholder_agent = LinearAgent.from_params(member.agent)
    placeholder_noise = NoiseModel.create(own_bias_deg=np.zeros((C, 1)))
    unit = replace(member.cost, lambda_min=0.0, lambda_max=1.0)
    r = optimize_conditions(
        placeholder_agent,
        placeholder_noise,
        unit,
        method=method,
        grid_points=grid_points,
        zoom_points=zoom[0],
        zoom_levels=zoom[1],
    )
    u = np.asarray(r.lam, dtype=float)
    lam = lo + span * u
    eps = 1e-9
    on_edge = ((u <= eps) & (lo > lo_b + eps)) | ((u >= 1 - eps) & (hi < hi_b - eps))
    return lam, np.asarray(r.cost, dtype=float), on_edge


def best_responses_near(
    dyad: Dyad,
    who: int,
    other: NDArray[np.float64],
    own_bias: NDArray[np.float64],
    partner_bias: NDArray[np.float64],
    m0: NDArray[np.float64] | None,
    P0: NDArray[np.float64] | None,
    grid_points: int,
    near: NDArray[np.float64] | None,
    half_width: float,
    costs: PairCosts | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Best responses searched in ``near +- half_width`` first, the full range where missed.

    Parameters
    ----------
    dyad : Dyad
        The two agents.
    who : int
        0 for the own agent, 1 for the partner.
    other : ndarray, shape (C,)
        The other member's lambda in each condition, dimensionless.
    own_bias, partner_bias : ndarray, shape (C,)
        Sensing biases of each condition, deg.
    m0, P0 : ndarray or None
        Joint initial mean (4,) and covariance (4, 4), deg; None for zero.
    grid_points : int
        Grid of a full-range search.
    near : ndarray, shape (C,), or None
        Centre of each window (the previous best response), dimensionless; None searches
        the full range.
    half_width : float
        Half width of the windows, dimensionless.
    costs : callable, optional
        The pair's costs (:data:`PairCosts`), as in :func:`best_responses`.

    Returns
    -------
    lambda, cost : ndarray, shape (C,)
        The best responses (dimensionless) and the member's Jbar there.
    """
    if near is None:
        lam, c, _ = best_responses(
            dyad, who, other, own_bias, partner_bias, m0, P0, grid_points, costs=costs
        )
        return lam, c
    # 21 points over the window (spacing half_width / 10) and three zooms of 11 resolve
    # lambda to half_width * 8e-5 before the parabola, as fine as the full search.
    window = np.stack([near - half_width, near + half_width], axis=-1)
    lam, c, edge = best_responses(
        dyad, who, other, own_bias, partner_bias, m0, P0, 21, window, (11, 3), costs
    )
    if np.any(edge):
        i = np.flatnonzero(edge)
        lam[i], c[i], _ = best_responses(
            dyad, who, other[i], own_bias[i], partner_bias[i], m0, P0, grid_points, costs=costs
        )
    return lam, c


@dataclass(frozen=True, eq=False)
class BestResponseIteration:
    """The outcome of :func:`iterate_best_responses` for C conditions.

    Attributes
    ----------
    lam : ndarray, shape (C, 2)
        lambda of the own agent and of the partner at the end, dimensionless.
    cost : ndarray, shape (C, 2)
        Each agent's Jbar there, dimensionless.
    iterations : ndarray of int, shape (C,)
        Rounds done.
    residual : ndarray, shape (C,)
        The last ``max |BR(lambda) - lambda|``, dimensionless.
    status : ndarray of str, shape (C,)
        "converged", "cycle" or "max_iterations".
    history : list of ndarray
        Per condition, the iterates, shape (iterations + 1, 2), start first.
    """

    lam: NDArray[np.float64]  # (C, 2)
    cost: NDArray[np.float64]  # (C, 2)
    iterations: NDArray[np.int64]  # (C,)
    residual: NDArray[np.float64]  # (C,)
    status: NDArray[np.str_]  # (C,)
    history: list[NDArray[np.float64]]  # per condition, (k + 1, 2)


def detect_cycle(hist: NDArray[np.float64], tol: float, max_period: int = 8) -> int:
    """The smallest period p >= 2 with which the last iterates repeat, or 0.

    A cycle returns to where it was after p steps while its single steps are large: the
    return distance must be below a tenth of the smallest step inside the last period
    (a slow monotone drift, whose p-step distance is about p single steps, is no cycle).

    Parameters
    ----------
    hist : ndarray, shape (k, 2)
        The iterates, oldest first, dimensionless.
    tol : float
        The fixed-point tolerance (steps below it are no cycle), dimensionless.
    max_period : int
        Longest period looked for.

    Returns
    -------
    int
        The period, or 0 when the tail does not repeat.
    """
    k = hist.shape[0]
    for p in range(2, max_period + 1):
        if k < 2 * p + 1:
            break
        tail = hist[-(2 * p + 1) :]
        back = np.max(np.abs(tail[p:] - tail[:-p]))
        steps = np.max(np.abs(np.diff(tail[-(p + 1) :], axis=0)), axis=-1)
        if np.min(steps) > tol and back < 0.1 * np.min(steps):
            return p
    return 0


def iterate_best_responses(
    dyad: Dyad,
    own_bias: NDArray[np.float64],
    partner_bias: NDArray[np.float64],
    start: NDArray[np.float64],
    *,
    relaxation: float,
    tol: float,
    max_iter: int,
    grid_points: int,
    m0: NDArray[np.float64] | None,
    P0: NDArray[np.float64] | None,
    fixed_partner: bool,
    window: float = 0.05,
    costs: PairCosts | None = None,
) -> BestResponseIteration:
    """Relaxed Jacobi best-response iteration for C conditions in lock step.

    From the second round on, each best response is searched within ``+- window`` of the
    previous one (the full range where the minimiser lands on that window's edge), and a
    round that meets the tolerance is confirmed by a full-range search before it counts.

    Parameters
    ----------
    dyad : Dyad
        The two agents (their sensing biases are overridden per condition).
    own_bias, partner_bias : ndarray, shape (C,)
        Sensing biases of each condition, deg.
    start : ndarray, shape (C, 2)
        Starting lambdas, dimensionless.
    relaxation : float
        omega of ``lambda <- (1 - omega) lambda + omega BR(lambda)``, in (0, 1].
    tol : float
        Fixed-point tolerance on lambda, dimensionless.
    max_iter : int
        Rounds before giving up.
    grid_points : int
        Grid of a full-range search.
    m0, P0 : ndarray or None
        Joint initial mean (4,) and covariance (4, 4), deg; None for zero.
    fixed_partner : bool
        Hold the partner at its start (only the own agent responds).
    window : float
        Half width of the windowed searches, dimensionless; 0 for full searches only.
    costs : callable, optional
        The pair's costs (:data:`PairCosts`); :func:`soie.joint.two_agent_costs` of
        ``dyad`` by default.

    Returns
    -------
    BestResponseIteration
        lambdas, costs, rounds, residuals, status and history of each condition.
    """
    C = own_bias.shape[0]
    lam = start.astype(float).copy()
    iterations = np.zeros(C, dtype=np.int64)
    residual = np.full(C, np.inf)
    status = np.array(["max_iterations"] * C, dtype="<U16")
    history = [[lam[c].copy()] for c in range(C)]
    last_br = np.full((C, 2), np.nan)
    active = np.arange(C)
    local = window > 0

    def responses(
        idx: NDArray[np.int64], x: NDArray[np.float64], near: NDArray[np.float64] | None
    ) -> NDArray[np.float64]:
        ob, pb = own_bias[idx], partner_bias[idx]
        br_own, _ = best_responses_near(
            dyad,
            0,
            x[:, 1],
            ob,
            pb,
            m0,
            P0,
            grid_points,
            None if near is None else near[:, 0],
            window,
            costs,
        )
        if fixed_partner:
            br_partner = x[:, 1]
        else:
            br_partner, _ = best_responses_near(
                dyad,
                1,
                x[:, 0],
                ob,
                pb,
                m0,
                P0,
                grid_points,
                None if near is None else near[:, 1],
                window,
                costs,
            )
        return np.stack([br_own, br_partner], axis=-1)

    for it in range(1, max_iter + 1):
        if active.size == 0:
            break
        x = lam[active]
        windowed = local and it > 1
        br = responses(active, x, last_br[active] if windowed else None)
        res = np.max(np.abs(br - x), axis=-1)
        done = res < tol
        if windowed and np.any(done):
            # Confirm with full-range searches: a windowed search could sit in a local
            # minimum that a full search would leave.
            sel = np.flatnonzero(done)
            full = responses(active[sel], x[sel], None)
            br[sel] = full
            res[sel] = np.max(np.abs(full - x[sel]), axis=-1)
            done = res < tol
        new = (1.0 - relaxation) * x + relaxation * br
        # A converged condition keeps the best responses themselves (residual < tol).
        new[done] = br[done]
        lam[active] = new
        last_br[active] = br
        residual[active] = res
        iterations[active] = it
        for j, c in enumerate(active):
            history[c].append(new[j].copy())
        status[active[done]] = "converged"
        active = active[~done]
    for c in active:
        if detect_cycle(np.array(history[c]), tol):
            status[c] = "cycle"
    # Costs at the reported point (after the last relaxed step).
    final = _pair_costs(dyad, costs, lam[:, 0], lam[:, 1], own_bias, partner_bias, m0, P0)
    return BestResponseIteration(
        lam=lam,
        cost=np.stack(final, axis=-1),
        iterations=iterations,
        residual=residual,
        status=status,
        history=[np.array(h) for h in history],
    )
