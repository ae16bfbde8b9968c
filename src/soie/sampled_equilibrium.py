"""The ``sampled`` reading's equilibria: each robot's lambda at the fixed point of the two
best responses under the sampled two-agent model (:mod:`soie.sampled`).

Each robot's lambda is the fixed point of the two best responses (its own cost, the
other's lambda held), found by the Jacobi iteration of :func:`soie.responses.
iterate_best_responses` **from the start (0.5, 0.5)** (the middle of the lambda bounds), with
windowed searches after the first round. The two-agent model has more than one equilibrium
in places (a robot that free-rides at lambda = 0 while the other stiffens, or the
reverse). :func:`sampled_equilibria` iterates again from the two corner starts
``(lambda_min, lambda_max)`` and ``(lambda_max, lambda_min)`` when ``check_others`` is set,
and reports a fixed point that differs from the chosen one by more than
:data:`DISTINCT_LAMBDA` as ``other``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie.joint import Dyad
from soie.responses import iterate_best_responses
from soie.sampled import SampledModel, sampled_costs

__all__ = ["DISTINCT_LAMBDA", "SampledEquilibria", "sampled_equilibria"]

FloatArray = NDArray[np.float64]

#: Two fixed points whose lambdas differ by more than this (dimensionless) are distinct.
DISTINCT_LAMBDA = 1e-3


@dataclass(frozen=True, eq=False)
class SampledEquilibria:
    """The sampled reading's fixed points for C conditions.

    Attributes
    ----------
    own_bias_deg, partner_bias_deg : ndarray, shape (C,)
        Sensing biases of each condition, deg.
    lam : ndarray, shape (C, 2)
        Own and partner lambda at the chosen fixed point (from ``start``), dimensionless.
    cost : ndarray, shape (C, 2)
        Each robot's Jbar there.
    start : ndarray, shape (2,)
        The start of the chosen iteration.
    iterations : ndarray of int, shape (C,)
        Rounds done.
    status : ndarray of str, shape (C,)
        "converged", "cycle" or "max_iterations".
    other : ndarray, shape (C, 2)
        Another fixed point reached from a corner start, NaN where none was found (or
        ``checked`` is False).
    checked : bool
        The corner starts were iterated.
    """

    own_bias_deg: FloatArray
    partner_bias_deg: FloatArray
    lam: FloatArray
    cost: FloatArray
    start: FloatArray
    iterations: NDArray[np.int64]
    status: NDArray[np.str_]
    other: FloatArray
    checked: bool

    @property
    def several(self) -> NDArray[np.bool_]:
        """Where another fixed point was found, shape (C,)."""
        return np.asarray(np.all(np.isfinite(self.other), axis=-1))

    def to_dict(self, index: int = 0) -> dict[str, Any]:
        """The JSON of condition ``index``: the start, status and any other equilibrium."""
        o = self.other[index]
        return {
            "equilibrium_start": self.start.tolist(),
            "equilibrium_status": str(self.status[index]),
            "other_equilibria_checked": self.checked,
            "other_equilibrium": o.tolist() if np.all(np.isfinite(o)) else None,
        }


def _alike(dyad: Dyad) -> bool:
    """The two members are the same agent but for their sensing bias."""
    return replace(dyad.own, sensing_bias_deg=0.0) == replace(dyad.partner, sensing_bias_deg=0.0)


def sampled_equilibria(
    model: SampledModel,
    own_bias_deg: ArrayLike,
    partner_bias_deg: ArrayLike,
    *,
    start: tuple[float, float] | None = None,
    check_others: bool = True,
    tol: float = 1e-6,
    max_iter: int = 100,
    grid_points: int = 101,
) -> SampledEquilibria:
    """The fixed points of the two robots' best responses under the sampled model.

    Parameters
    ----------
    model : SampledModel
        The sampled two-agent model (its members' bounds bound the searches).
    own_bias_deg, partner_bias_deg : array_like, shape (C,)
        Sensing biases of each condition, deg.
    start : (float, float), optional
        Start of the iteration; the middle of the own robot's bounds by default (0.5, 0.5).
    check_others : bool
        Iterate also from the corners (lambda_min, lambda_max) and (lambda_max,
        lambda_min) and report a distinct fixed point (about three times the time).
    tol, max_iter, grid_points
        As in :func:`soie.equilibrium.fixed_point`.

    Returns
    -------
    SampledEquilibria
    """
    ob, pb = np.broadcast_arrays(
        np.atleast_1d(np.asarray(own_bias_deg, dtype=float)),
        np.atleast_1d(np.asarray(partner_bias_deg, dtype=float)),
    )
    if ob.ndim != 1 or ob.size == 0 or not (np.all(np.isfinite(ob)) and np.all(np.isfinite(pb))):
        raise InputError("the sampled reading needs 1-D, finite, non-empty sensing biases")
    c = model.dyad.own.cost
    mid = 0.5 * (c.lambda_min + c.lambda_max)
    x0 = np.array([mid, mid] if start is None else [float(start[0]), float(start[1])])

    def costs(l1: Any, l2: Any, b1: Any, b2: Any) -> tuple[FloatArray, FloatArray]:
        return sampled_costs(model, l1, l2, b1, b2)

    # Alike members: solve each unordered pair once; (b2, b1) is (b1, b2) mirrored. The
    # start (0.5, 0.5) and the two corners are mirror images of themselves or each other.
    swap = np.zeros(ob.size, dtype=bool)
    uo, up, back = ob, pb, np.arange(ob.size)
    if _alike(model.dyad) and x0[0] == x0[1]:
        swap = ob > pb
        pairs, inv = np.unique(
            np.stack([np.where(swap, pb, ob), np.where(swap, ob, pb)], -1),
            axis=0,
            return_inverse=True,
        )
        back = np.asarray(inv).reshape(-1)
        uo, up = pairs[:, 0].copy(), pairs[:, 1].copy()

    def run(s: FloatArray, tol_: float, iters: int, grid: int) -> Any:
        return iterate_best_responses(
            model.dyad,
            uo,
            up,
            np.broadcast_to(s, (uo.size, 2)).copy(),
            relaxation=1.0,
            tol=tol_,
            max_iter=iters,
            grid_points=grid,
            m0=None,
            P0=None,
            fixed_partner=False,
            costs=costs,
        )

    r = run(x0, tol, max_iter, grid_points)
    lam, cost, its, status = r.lam, r.cost, r.iterations, r.status
    other = np.full((uo.size, 2), np.nan)
    if check_others:
        # A coarser search suffices to tell fixed points DISTINCT_LAMBDA apart.
        lo, hi = c.lambda_min, c.lambda_max
        for corner in (np.array([lo, hi]), np.array([hi, lo])):
            q = run(corner, 1e-4, 40, 41)
            ok = q.status == "converged"
            new = ok & (np.max(np.abs(q.lam - lam), axis=-1) > DISTINCT_LAMBDA)
            new &= ~np.all(np.isfinite(other), axis=-1)
            other[new] = q.lam[new]

    def spread(x: NDArray[Any]) -> NDArray[Any]:
        y = x[back]
        if y.ndim == 2:
            y = np.where(swap[:, None], y[:, ::-1], y)
        return y

    return SampledEquilibria(
        own_bias_deg=ob.copy(),
        partner_bias_deg=pb.copy(),
        lam=spread(lam),
        cost=spread(cost),
        start=x0,
        iterations=spread(its),
        status=spread(status),
        other=spread(other),
        checked=bool(check_others),
    )
