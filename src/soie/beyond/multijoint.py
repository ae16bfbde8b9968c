"""SOIE for n joints: one lambda per joint, coupled inertia (SPEC §3, beyond the paper).

The model and the exact cost are those of :class:`soie.model.LinearAgent` and
:func:`soie.cost.exact_cost`, which take n joints: state ``[xi_1..n, xi_dot_1..n]`` in
degrees, ``L' = diag(lambda) [1_n, rho 1_n]``, the same Q weights on every joint, and the
effort ``R |lambda|^2`` per step. What this module adds is the optimiser over
``lambda in [lambda_min, lambda_max]^n`` and a two-joint wrist example (flexion/extension
and radial/ulnar deviation with a cross inertia).

Search
------
For one joint (``search="auto"``) it is the one-joint optimiser itself
(:func:`soie.optimize.optimize_conditions`: grid, zoom, parabola), so n = 1 reproduces
:func:`soie.optimize.optimal_impedance` exactly. For n > 1 (or ``search="grid+lbfgsb"``):
a product grid over the box (21 points per axis for n = 2, fewer for more joints, all in
batched cost calls), then L-BFGS-B with bounds from the best grid point, with a central
finite-difference gradient (step 1e-6, the 2n + 1 costs in one batched call).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie.cost import exact_cost
from soie.model import DEG_PER_RAD, LinearAgent, NoiseModel
from soie.params import CostParams
from soie.search import optimize_conditions

__all__ = [
    "SEARCHES",
    "WRIST_INERTIA_KGM2",
    "MultiJointOptimum",
    "optimal_impedance_nd",
    "wrist_agent",
]

#: The search strategies of :func:`optimal_impedance_nd`.
SEARCHES = ("auto", "grid+lbfgsb")

Search = Literal["auto", "grid+lbfgsb"]

#: An illustrative two-joint wrist inertia, kg m^2: flexion/extension 0.008 (Table I, the
#: handle with the wrist), radial/ulnar deviation 0.010 and a cross term 0.002. The paper
#: has one joint; these numbers are an example, not a measurement.
WRIST_INERTIA_KGM2 = ((0.008, 0.002), (0.002, 0.010))

_FD_STEP = 1e-6


def wrist_agent(
    *,
    inertia_kgm2: ArrayLike = WRIST_INERTIA_KGM2,
    coupling_stiffness_Nm_per_rad: float = 17.32,
    coupling_damping_Nms_per_rad: float = 0.0,
    stiffness_Nm_per_rad: ArrayLike = 0.0,
    damping_Nms_per_rad: ArrayLike = 0.0,
    rho_s: float = 0.01,
) -> LinearAgent:
    """A two-joint wrist (flexion/extension, radial/ulnar deviation) with coupled inertia.

    Each joint has its own connection spring (diagonal H); the inertia couples them.

    Parameters
    ----------
    inertia_kgm2 : array_like, shape (2, 2)
        Symmetric positive definite inertia, kg m^2.
    coupling_stiffness_Nm_per_rad, coupling_damping_Nms_per_rad : float
        Connection per joint (Table I: 17.32 Nm/rad, 0).
    stiffness_Nm_per_rad, damping_Nms_per_rad : float or array_like, shape (2, 2)
        Intrinsic K, D.
    rho_s : float
        Control viscosity/stiffness ratio, s.
    """
    return LinearAgent.from_matrices(
        inertia_kgm2=inertia_kgm2,
        stiffness_Nm_per_rad=stiffness_Nm_per_rad,
        damping_Nms_per_rad=damping_Nms_per_rad,
        coupling_stiffness_Nm_per_rad=coupling_stiffness_Nm_per_rad,
        coupling_damping_Nms_per_rad=coupling_damping_Nms_per_rad,
        rho_s=rho_s,
        n=2,
    )


@dataclass(frozen=True, eq=False)
class MultiJointOptimum:
    """lambda* per joint for one noise condition.

    Attributes
    ----------
    lambda_ : ndarray, shape (n,)
        lambda* per joint.
    stiffness_Nm_per_rad, damping_Nms_per_rad : ndarray, shape (n,)
        lambda* 180/pi and rho lambda* 180/pi.
    cost : float
        Jbar(lambda*), dimensionless.
    at_bound : ndarray of bool, shape (n,)
        Joints whose lambda* is on a bound.
    search : str
        "grid+zoom" (n = 1, the one-joint optimiser) or "grid+lbfgsb".
    evaluations : int
        Cost evaluations (grid points included).
    grid_best : ndarray, shape (n,)
        The best grid point the local search started from.
    """

    lambda_: NDArray[np.float64]
    stiffness_Nm_per_rad: NDArray[np.float64]
    damping_Nms_per_rad: NDArray[np.float64]
    cost: float
    at_bound: NDArray[np.bool_]
    search: str
    evaluations: int
    grid_best: NDArray[np.float64]

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {
            "lambda": self.lambda_,
            "stiffness_Nm_per_rad": self.stiffness_Nm_per_rad,
            "damping_Nms_per_rad": self.damping_Nms_per_rad,
            "cost": self.cost,
            "at_bound": self.at_bound,
            "search": self.search,
            "evaluations": self.evaluations,
        }


def _default_grid_points(n: int) -> int:
    return {1: 101, 2: 21, 3: 11}.get(n, 6)


def optimal_impedance_nd(
    agent: LinearAgent,
    noise: NoiseModel,
    cost: CostParams,
    *,
    search: Search = "auto",
    grid_points: int | None = None,
    m0: ArrayLike | None = None,
    P0: ArrayLike | None = None,
    max_grid: int = 20000,
) -> MultiJointOptimum:
    """lambda* in [lambda_min, lambda_max]^n for an n-joint agent.

    Parameters
    ----------
    agent : LinearAgent
        n joints (:meth:`~soie.model.LinearAgent.from_matrices`).
    noise : NoiseModel
        One condition: arrays of shape (n,) (per joint biases and stds).
    cost : CostParams
        Weights (the same on every joint), horizon, bounds.
    search : {"auto", "grid+lbfgsb"}
        "auto": the one-joint optimiser for n = 1, grid + L-BFGS-B otherwise.
    grid_points : int, optional
        Points per axis of the grid (default 101 for n = 1, 21 for 2, 11 for 3, 6 beyond).
    m0, P0 : array_like, optional
        Initial mean (2n,) and covariance (2n, 2n), deg.
    max_grid : int
        Largest product grid allowed (grid_points ** n).

    Returns
    -------
    MultiJointOptimum
    """
    from scipy.optimize import minimize

    n = agent.n
    if search not in SEARCHES:
        raise InputError(f"search must be one of {', '.join(SEARCHES)}, got {search!r}")
    for name in (
        "own_bias_deg",
        "own_std_deg",
        "partner_bias_deg",
        "partner_std_deg",
        "motor_std_Nm",
    ):
        arr = getattr(noise, name)
        if arr.shape not in ((n,), (1,)):
            raise InputError(
                f"noise {name} must have one entry per joint (shape ({n},)), got {arr.shape}"
            )
    g = _default_grid_points(n) if grid_points is None else int(grid_points)
    if g < 2:
        raise InputError(f"grid_points must be >= 2, got {g}")
    if g**n > max_grid:
        raise InputError(
            f"a {g}^{n} grid has {g**n} points (> {max_grid}): lower grid_points or raise max_grid"
        )
    lo, hi = cost.lambda_min, cost.lambda_max
    rho = agent.rho_s

    if n == 1 and search == "auto" and m0 is None and P0 is None:
        r = optimize_conditions(agent, noise, cost, grid_points=g)
        lam1 = np.array([float(r.lam[0])])
        return MultiJointOptimum(
            lambda_=lam1,
            stiffness_Nm_per_rad=lam1 * DEG_PER_RAD,
            damping_Nms_per_rad=lam1 * DEG_PER_RAD * rho,
            cost=float(r.cost[0]),
            at_bound=np.array([bool(r.at_bound[0])]),
            search="grid+zoom",
            evaluations=int(r.grid.size),
            grid_best=np.array([float(r.grid[np.argmin(r.grid_cost[0])])]),
        )

    def J(lam: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray(exact_cost(agent, noise, cost, lam, m0=m0, P0=P0))

    axis = np.linspace(lo, hi, g)
    pts = np.array(list(itertools.product(axis, repeat=n)))  # (g^n, n)
    values = np.concatenate(
        [J(chunk) for chunk in np.array_split(pts, max(1, math.ceil(len(pts) / 2000)))]
    )
    values = np.where(np.isfinite(values), values, np.inf)
    start = pts[int(np.argmin(values))]
    evaluations = [len(pts)]

    def fun(x: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
        # Central differences, clipped into the box (one-sided at a bound).
        h = _FD_STEP
        up = np.minimum(x + h, hi)
        dn = np.maximum(x - h, lo)
        probes = np.repeat(x[None, :], 2 * n + 1, axis=0)
        for j in range(n):
            probes[1 + 2 * j, j] = up[j]
            probes[2 + 2 * j, j] = dn[j]
        v = J(probes)
        evaluations[0] += probes.shape[0]
        grad = np.array([(v[1 + 2 * j] - v[2 + 2 * j]) / (up[j] - dn[j]) for j in range(n)])
        return float(v[0]), grad

    res = minimize(
        fun,
        start,
        jac=True,
        method="L-BFGS-B",
        bounds=[(lo, hi)] * n,
        options={"maxiter": 500, "ftol": 1e-14, "gtol": 1e-10},
    )
    x = np.clip(np.asarray(res.x, dtype=float), lo, hi)
    fx = float(J(x[None, :])[0])
    best_grid = float(np.min(values))
    if not fx <= best_grid:
        x, fx = start.astype(float), best_grid
    span = hi - lo
    at_bound = (x <= lo + 1e-9 * span) | (x >= hi - 1e-9 * span)
    return MultiJointOptimum(
        lambda_=x,
        stiffness_Nm_per_rad=x * DEG_PER_RAD,
        damping_Nms_per_rad=x * DEG_PER_RAD * rho,
        cost=fx,
        at_bound=at_bound,
        search="grid+lbfgsb",
        evaluations=evaluations[0] + 1,
        grid_best=start.astype(float),
    )
