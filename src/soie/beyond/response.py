"""Best responses in the two-agent SOIE, batched over conditions.

A member's best response to the other's lambda minimises its own two-agent Jbar
(:func:`soie.joint.two_agent_costs`) over its own bounds, with the search of
:func:`soie.optimize.optimize_conditions` (grid, zoom, parabolic polish), for C conditions
in one call. :mod:`soie.beyond.two_agent` builds on them: the best response of one dyad
and the fixed point of the two.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie.joint import Dyad, two_agent_costs
from soie.methods import CostEstimate
from soie.model import LinearAgent, NoiseModel
from soie.optimize import optimize_conditions

__all__ = ["best_responses", "best_responses_near"]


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
    name: str = "exact"

    def cost(self, agent: Any, noise: Any, cost: Any, lam: ArrayLike) -> CostEstimate:
        mine = self.lo + self.span * np.asarray(lam, dtype=float)[..., 0]
        pair = (mine, self.other) if self.who == 0 else (self.other, mine)
        values = two_agent_costs(
            self.dyad,
            *pair,
            own_bias_deg=self.own_bias,
            partner_bias_deg=self.partner_bias,
            m0=self.m0,
            P0=self.P0,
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

    Returns
    -------
    lambda, cost : ndarray, shape (C,)
        The best responses (dimensionless) and the member's Jbar there.
    """
    if near is None:
        lam, c, _ = best_responses(dyad, who, other, own_bias, partner_bias, m0, P0, grid_points)
        return lam, c
    # 21 points over the window (spacing half_width / 10) and three zooms of 11 resolve
    # lambda to half_width * 8e-5 before the parabola, as fine as the full search.
    window = np.stack([near - half_width, near + half_width], axis=-1)
    lam, c, edge = best_responses(
        dyad, who, other, own_bias, partner_bias, m0, P0, 21, window, (11, 3)
    )
    if np.any(edge):
        i = np.flatnonzero(edge)
        lam[i], c[i], _ = best_responses(
            dyad, who, other[i], own_bias[i], partner_bias[i], m0, P0, grid_points
        )
    return lam, c
