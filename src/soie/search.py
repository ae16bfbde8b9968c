"""The batched search for lambda* = argmin Jbar over [lambda_min, lambda_max] (Methods).

A grid (>= 101 points, endpoints included) finds the best cell, then a bounded refine
zooms in around it: each zoom level evaluates a small local grid in one batched call,
clipped to the bounds, and a final parabola through the best point and its neighbours
polishes the minimum. Everything is batched over noise conditions, so a whole impedance
map costs a few calls. ``at_bound`` says when lambda* sits on a bound.

It is the engine under :func:`soie.optimize.optimal_impedance`,
:func:`soie.impedance_map.impedance_map` and the two-agent best responses
(:mod:`soie.responses`); any :class:`~soie.methods.CostMethod` can be searched.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from soie._errors import InputError
from soie.cost import exact_cost
from soie.disturbance import GaussMarkov
from soie.methods import CostMethod, Exact
from soie.model import LinearAgent, NoiseModel
from soie.params import CostParams

__all__ = ["BatchOptimum", "optimize_conditions"]


@dataclass(frozen=True, eq=False)
class BatchOptimum:
    """lambda* for a batch of C noise conditions, from :func:`optimize_conditions`.

    Attributes
    ----------
    lam : ndarray, shape (C,)
        lambda* of each condition, dimensionless.
    cost : ndarray, shape (C,)
        Jbar(lambda*), dimensionless.
    se : ndarray, shape (C,)
        Its standard error (0 for the exact method), same units.
    at_bound : ndarray of bool, shape (C,)
        lambda* is on lambda_min or lambda_max.
    grid : ndarray, shape (G,)
        The lambdas of the first grid, dimensionless.
    grid_cost : ndarray, shape (C, G)
        Jbar on that grid for each condition (inf where the estimate diverged).
    """

    lam: NDArray[np.float64]
    cost: NDArray[np.float64]
    se: NDArray[np.float64]
    at_bound: NDArray[np.bool_]
    grid: NDArray[np.float64]
    grid_cost: NDArray[np.float64]


def optimize_conditions(
    agent: LinearAgent,
    noise: NoiseModel,
    cost: CostParams,
    *,
    method: CostMethod | None = None,
    grid_points: int = 101,
    zoom_points: int = 21,
    zoom_levels: int = 2,
    disturbance: GaussMarkov | None = None,
) -> BatchOptimum:
    """lambda* for a batch of C noise conditions of a one-joint agent.

    Parameters
    ----------
    agent : LinearAgent
        One joint (n = 1).
    noise : NoiseModel
        Arrays of shape (C, 1) (or (1,) for one condition), deg and Nm.
    cost : CostParams
        Weights, horizon and the bounds of lambda.
    method : CostMethod, optional
        :class:`~soie.methods.Exact` (default) or :class:`~soie.methods.MonteCarlo`.
    grid_points : int
        Points of the first grid, endpoints included (>= 101 recommended).
    zoom_points, zoom_levels : int
        Local grid size and number of zoom levels of the refine; the final resolution
        is the grid spacing times (2 / (zoom_points - 1)) ** zoom_levels before the
        parabolic polish.
    disturbance : GaussMarkov, optional
        A Gauss-Markov sensing disturbance per condition (arrays of shape (C, 1) or (1,)),
        searched with the exact cost (:func:`soie.cost.exact_cost`); other methods raise
        :class:`~soie.InputError`. None (default): today's search, the same bits.

    Returns
    -------
    BatchOptimum
        ``lam``, ``cost``, ``se``, ``at_bound`` of shape (C,), ``grid`` (G,), ``grid_cost`` (C, G);
        lambda dimensionless, the costs Jbar.
    """
    if agent.n != 1:
        raise InputError(
            "optimize_conditions is for one joint; use soie.beyond.multijoint for n > 1"
        )
    if grid_points < 3 or zoom_points < 3 or zoom_levels < 0:
        raise InputError("grid_points and zoom_points must be >= 3 and zoom_levels >= 0")
    cost_method: CostMethod = Exact() if method is None else method
    if disturbance is not None and not isinstance(cost_method, Exact):
        raise InputError("a Gauss-Markov disturbance is searched with the exact cost only")
    lo, hi = cost.lambda_min, cost.lambda_max

    def as_batch(x: NDArray[np.float64]) -> NDArray[np.float64]:
        return x.reshape(-1, 1) if x.ndim == 1 else x

    nz = NoiseModel(
        own_bias_deg=as_batch(noise.own_bias_deg)[:, None, :],
        own_std_deg=as_batch(noise.own_std_deg)[:, None, :],
        partner_bias_deg=as_batch(noise.partner_bias_deg)[:, None, :],
        partner_std_deg=as_batch(noise.partner_std_deg)[:, None, :],
        motor_std_Nm=as_batch(noise.motor_std_Nm)[:, None, :],
    )
    arrays = [
        nz.own_bias_deg,
        nz.own_std_deg,
        nz.partner_bias_deg,
        nz.partner_std_deg,
        nz.motor_std_Nm,
    ]
    dz = None
    if disturbance is not None:
        dz = GaussMarkov(
            own_std_deg=as_batch(disturbance.own_std_deg)[:, None, :],
            own_tau_s=as_batch(disturbance.own_tau_s)[:, None, :],
            partner_std_deg=as_batch(disturbance.partner_std_deg)[:, None, :],
            partner_tau_s=as_batch(disturbance.partner_tau_s)[:, None, :],
        )
        arrays += [dz.own_std_deg, dz.own_tau_s, dz.partner_std_deg, dz.partner_tau_s]
    C = int(np.broadcast_shapes(*(a.shape[:-2] for a in arrays))[0])

    def evaluate(lam: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        if dz is not None:
            v = np.broadcast_to(
                exact_cost(agent, nz, cost, lam[..., None], disturbance=dz), (C, lam.shape[-1])
            )
            return np.where(np.isfinite(v), v, np.inf), np.zeros_like(v)
        est = cost_method.cost(agent, nz, cost, lam[..., None])
        v = np.broadcast_to(est.value, (C, lam.shape[-1]))
        s = np.broadcast_to(est.se, (C, lam.shape[-1]))
        # A diverging estimate (Euler) is never the optimum.
        return np.where(np.isfinite(v), v, np.inf), s

    grid = np.linspace(lo, hi, grid_points)
    grid_cost, grid_se = evaluate(grid)
    best = np.argmin(grid_cost, axis=1)
    rows = np.arange(C)
    best_lam = grid[best]
    best_cost = grid_cost[rows, best]
    best_se = grid_se[rows, best]
    half = np.full(C, grid[1] - grid[0])
    local = None
    local_cost = None
    for _ in range(zoom_levels):
        a = np.clip(best_lam - half, lo, hi)
        b = np.clip(best_lam + half, lo, hi)
        local = a[:, None] + (b - a)[:, None] * np.linspace(0.0, 1.0, zoom_points)
        local_cost, local_se = evaluate(local)
        k = np.argmin(local_cost, axis=1)
        improve = local_cost[rows, k] <= best_cost
        best_lam = np.where(improve, local[rows, k], best_lam)
        best_se = np.where(improve, local_se[rows, k], best_se)
        best_cost = np.where(improve, local_cost[rows, k], best_cost)
        half = (b - a) / (zoom_points - 1)
    if local is not None and local_cost is not None:
        # Parabola through the best point of the last zoom and its two neighbours.
        k = np.clip(np.argmin(local_cost, axis=1), 1, zoom_points - 2)
        x0, x1, x2 = local[rows, k - 1], local[rows, k], local[rows, k + 1]
        f0, f1, f2 = local_cost[rows, k - 1], local_cost[rows, k], local_cost[rows, k + 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            num = (x1 - x0) ** 2 * (f1 - f2) - (x1 - x2) ** 2 * (f1 - f0)
            den = (x1 - x0) * (f1 - f2) - (x1 - x2) * (f1 - f0)
            vertex = x1 - 0.5 * num / den
        ok = np.isfinite(vertex) & (den != 0) & (vertex > x0) & (vertex < x2)
        vertex = np.where(ok, vertex, best_lam)
        vc, vs = evaluate(vertex[:, None])
        take = ok & (vc[:, 0] < best_cost)
        best_lam = np.where(take, vertex, best_lam)
        best_se = np.where(take, vs[:, 0], best_se)
        best_cost = np.where(take, vc[:, 0], best_cost)
    span = hi - lo
    at_bound = (best_lam <= lo + 1e-9 * span) | (best_lam >= hi - 1e-9 * span)
    return BatchOptimum(
        lam=best_lam, cost=best_cost, se=best_se, at_bound=at_bound, grid=grid, grid_cost=grid_cost
    )
