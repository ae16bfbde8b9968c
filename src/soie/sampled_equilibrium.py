"""The ``sampled`` reading's equilibria: each robot's lambda at the fixed point of the two
best responses under the sampled two-agent model (:mod:`soie.sampled`).

Which fixed point, from where
-----------------------------
A robot's best response minimises its own cost with the other's lambda held; a fixed point
of the two is a Nash equilibrium. :func:`sampled_equilibria` finds it **from the start
(0.5, 0.5)**, the middle of the lambda bounds:

1. one round of full-range best responses from the start (grid 41, three zooms; the
   search of :func:`soie.responses.best_responses`) puts both robots in the basin of
   their best responses;
2. Newton's method on the two first-order conditions ``dJ1/dlambda1 = 0``,
   ``dJ2/dlambda2 = 0`` (central differences on a 3 x 3 stencil of step 1e-4; a robot on a
   bound whose gradient points outwards stays there, as a bounded best response does)
   until no lambda moves by more than 1e-9;
3. the point is verified by full-range best responses of both robots: each must be its
   robot's global best response within :data:`DISTINCT_LAMBDA`. Where Newton's method
   fails or the check does, the Jacobi iteration of
   :func:`soie.responses.iterate_best_responses` from the same start is used instead
   (tolerance 1e-6). Both agree to 1e-7 in lambda on the 8 x 8 robot-robot grid.

The two-agent model can have more than one equilibrium (a robot that free-rides at
lambda = 0 while the other stiffens, or the reverse; a coordination of both). With
``check_others`` (the default), steps 1-2 are run again from the four corners of the
bounds, ``(lambda_min, lambda_max)``, ``(lambda_max, lambda_min)``, ``(lambda_min,
lambda_min)`` and ``(lambda_max, lambda_max)``; a point they reach that differs from the
chosen one by more than :data:`DISTINCT_LAMBDA` and passes step 3 is reported as
``other``. The chosen point is always the one from the middle. On the robot-robot grid of
``soie validate`` (0..7 deg, 1 ms, sigma_zeta 0.2395 Nm, with or without the hand) and for
the human partner model no condition has another.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie.joint import Dyad
from soie.responses import best_responses, iterate_best_responses
from soie.sampled import SampledModel, sampled_costs

__all__ = ["DISTINCT_LAMBDA", "SampledEquilibria", "sampled_equilibria"]

#: The finite-difference step of the Newton iteration on lambda, dimensionless.
_H = 1e-4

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
        """The JSON of one condition: the start, status and any other equilibrium.

        Parameters
        ----------
        index : int
            The condition.

        Returns
        -------
        dict
            ``equilibrium_start``, ``equilibrium_status``, ``other_equilibria_checked`` and
            ``other_equilibrium`` (the other fixed point's lambdas, or None).
        """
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
    tol, max_iter, grid_points
        Of the Jacobi iteration used where Newton's method fails (as in
        :func:`soie.equilibrium.fixed_point`).
    check_others : bool
        Iterate also from the four corners of the bounds and report a distinct fixed point
        (the module docstring; about 1.6 times the time).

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
    # start (0.5, 0.5) and the corners are mirror images of themselves or of each other.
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

    def run(s: FloatArray, tol_: float, iters: int, grid: int, idx: Any) -> Any:
        return iterate_best_responses(
            model.dyad,
            uo[idx],
            up[idx],
            np.broadcast_to(s, (len(idx), 2)).copy(),
            relaxation=1.0,
            tol=tol_,
            max_iter=iters,
            grid_points=grid,
            m0=None,
            P0=None,
            fixed_partner=False,
            costs=costs,
        )

    solver = _Newton(model, uo, up, costs)
    lam, newton_ok = solver.solve(np.broadcast_to(x0, (uo.size, 2)), verify=True)
    its = np.full(uo.size, solver.rounds, dtype=np.int64)
    status = np.where(newton_ok, "converged", "max_iterations").astype("<U16")
    if not np.all(newton_ok):
        # Where Newton's method did not reach a verified fixed point: the Jacobi iteration.
        bad = np.flatnonzero(~newton_ok)
        r = run(x0, tol, max_iter, grid_points, bad)
        lam[bad], its[bad], status[bad] = r.lam, r.iterations, r.status
    cost = np.stack(costs(lam[:, 0], lam[:, 1], uo, up), axis=-1)
    other = np.full((uo.size, 2), np.nan)
    if check_others:
        lo, hi = c.lambda_min, c.lambda_max
        for corner in ([lo, hi], [hi, lo], [lo, lo], [hi, hi]):
            q, ok = solver.solve(
                np.broadcast_to(np.array(corner), (uo.size, 2)), verify=False, grid=21
            )
            # Newton's point, and the round of best responses it started from: a fixed
            # point where the cost is not smooth (both limp, no disturbance) is found so.
            for cand, where in ((q, ok), (solver.first, ~ok)):
                new = where & (np.max(np.abs(cand - lam), axis=-1) > DISTINCT_LAMBDA)
                new &= ~np.all(np.isfinite(other), axis=-1)
                if np.any(new):
                    # a distinct point counts only if it is a fixed point of the full searches
                    idx = np.flatnonzero(new)
                    br = _Newton(model, uo[idx], up[idx], costs).responses(cand[idx], 41)
                    new[idx] = np.max(np.abs(br - cand[idx]), axis=-1) <= DISTINCT_LAMBDA
                other[new] = cand[new]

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


class _Newton:
    """Newton's method on the two first-order conditions of a Nash equilibrium, batched.

    Each round evaluates both robots' costs on the 3 x 3 stencil ``lambda + (i h, j h)``
    (central differences: each robot's gradient and curvature in its own lambda and the
    cross derivative), then solves ``[[J1_11, J1_12], [J2_21, J2_22]] d = -[J1_1, J2_2]``
    for the robots off their bounds; a robot on a bound whose gradient points outwards
    stays there (the complementarity of a bounded best response). The start is one round
    of full-range best responses; the end is verified by full-range best responses (the
    point must be each robot's global best response, within :data:`DISTINCT_LAMBDA`).
    """

    def __init__(self, model: SampledModel, ob: FloatArray, pb: FloatArray, costs: Any) -> None:
        self.model, self.ob, self.pb, self.costs = model, ob, pb, costs
        c = model.dyad.own.cost, model.dyad.partner.cost
        self.lo = np.array([c[0].lambda_min, c[1].lambda_min])
        self.hi = np.array([c[0].lambda_max, c[1].lambda_max])
        self.rounds = 0
        self.first = np.full((ob.size, 2), np.nan)

    def responses(
        self, x: FloatArray, grid: int, idx: Any = None, zoom: tuple[int, int] = (11, 3)
    ) -> FloatArray:
        """Both robots' full-range best responses at ``x`` (C, 2) (conditions ``idx``)."""
        ob = self.ob if idx is None else self.ob[idx]
        pb = self.pb if idx is None else self.pb[idx]
        br1, _, _ = best_responses(
            self.model.dyad, 0, x[:, 1], ob, pb, None, None, grid, zoom=zoom, costs=self.costs
        )
        br2, _, _ = best_responses(
            self.model.dyad, 1, x[:, 0], ob, pb, None, None, grid, zoom=zoom, costs=self.costs
        )
        return np.stack([br1, br2], axis=-1)

    def solve(
        self,
        start: FloatArray,
        *,
        verify: bool,
        grid: int = 41,
        start_round: bool = True,
        tol: float = 1e-9,
        max_rounds: int = 30,
    ) -> tuple[FloatArray, NDArray[np.bool_]]:
        """The fixed points from ``start`` (C, 2), and where they were reached (and verified).

        Where Newton's method fails, the point returned is the round of best responses.
        """
        x = np.array(start, dtype=float)
        if start_round:
            # a coarse grid only needs the basin: Newton's method refines it
            x = self.responses(x, grid, zoom=(11, 3) if grid > 21 else (7, 2))
        first = x.copy()
        self.first = first
        C = x.shape[0]
        d = np.array([-1.0, 0.0, 1.0]) * _H
        done = np.zeros(C, dtype=bool)
        for k in range(1, max_rounds + 1):
            act = np.flatnonzero(~done)
            if act.size == 0:
                break
            self.rounds = max(self.rounds, k)
            xa = x[act]
            l1 = xa[:, 0, None, None] + d[None, :, None]
            l2 = xa[:, 1, None, None] + d[None, None, :]
            j1, j2 = self.costs(l1, l2, self.ob[act, None, None], self.pb[act, None, None])
            g1 = (j1[:, 2, 1] - j1[:, 0, 1]) / (2 * _H)
            h11 = (j1[:, 2, 1] - 2 * j1[:, 1, 1] + j1[:, 0, 1]) / _H**2
            h12 = (j1[:, 2, 2] - j1[:, 2, 0] - j1[:, 0, 2] + j1[:, 0, 0]) / (4 * _H**2)
            g2 = (j2[:, 1, 2] - j2[:, 1, 0]) / (2 * _H)
            h22 = (j2[:, 1, 2] - 2 * j2[:, 1, 1] + j2[:, 1, 0]) / _H**2
            h21 = (j2[:, 2, 2] - j2[:, 0, 2] - j2[:, 2, 0] + j2[:, 0, 0]) / (4 * _H**2)
            g = np.stack([g1, g2], axis=-1)
            pinned = ((xa <= self.lo) & (g >= 0)) | ((xa >= self.hi) & (g <= 0))
            f1, f2 = ~pinned[:, 0], ~pinned[:, 1]
            step = np.zeros_like(xa)
            both = f1 & f2
            det = h11 * h22 - h12 * h21
            with np.errstate(divide="ignore", invalid="ignore"):
                step[both, 0] = (-g1 * h22 + g2 * h12)[both] / det[both]
                step[both, 1] = (-g2 * h11 + g1 * h21)[both] / det[both]
                one1, one2 = f1 & ~f2, f2 & ~f1
                step[one1, 0] = -g1[one1] / h11[one1]
                step[one2, 1] = -g2[one2] / h22[one2]
            convex = (~f1 | (h11 > 0)) & (~f2 | (h22 > 0)) & (~both | (det != 0))
            new = np.clip(xa + np.where(np.isfinite(step), step, 0.0), self.lo, self.hi)
            moved = np.max(np.abs(new - xa), axis=-1)
            x[act] = new
            finished = (moved <= tol) | ~convex
            done[act[finished]] = True
            bad = act[finished & ~convex]
            x[bad] = np.nan
        ok = done & np.all(np.isfinite(x), axis=-1)
        if verify and np.any(ok):
            idx = np.flatnonzero(ok)
            br = self.responses(x[idx], grid, idx)
            ok[idx] = np.max(np.abs(br - x[idx]), axis=-1) <= DISTINCT_LAMBDA
        x = np.where(np.isfinite(x), x, first)
        return x, ok
