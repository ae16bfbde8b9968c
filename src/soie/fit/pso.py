"""Particle swarm optimisation with box bounds.

A small, dependency-free (numpy only) global-best particle swarm, used to fit the SOIE
hyper-parameters (sensory noise in sharp and noisy conditions, effort weight) to human data,
as the paper does with the method of Kennedy & Eberhart (1995).

References
----------
.. [1] J. Kennedy and R. Eberhart, "Particle swarm optimization", Proc. ICNN'95,
   vol. 4, pp. 1942-1948, 1995.
.. [2] M. Clerc and J. Kennedy, "The particle swarm - explosion, stability, and
   convergence in a multidimensional complex space", IEEE Trans. Evol. Comput.,
   vol. 6, no. 1, pp. 58-73, 2002.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie._validate import nonneg

__all__ = ["SwarmResult", "particle_swarm"]

#: Clerc-Kennedy constriction factor chi for phi = c1 + c2 = 4.1 [2]_.
_CHI = 0.7298
#: Clerc-Kennedy acceleration coefficient chi * 2.05 [2]_.
_C = 1.49618


@dataclass(frozen=True)
class SwarmResult:
    """Outcome of :func:`particle_swarm`.

    Attributes
    ----------
    x : ndarray, shape (d,)
        Best position found (within the bounds).
    fun : float
        Objective value at `x`, in the units of the objective.
    n_iter : int
        Number of swarm iterations carried out (0 means only the initial swarm was evaluated).
    n_evals : int
        Number of objective evaluations, ``n_particles * (n_iter + 1)``.
    history : ndarray, shape (n_iter + 1,)
        Best objective value so far: ``history[0]`` after evaluating the initial swarm,
        ``history[k]`` after iteration ``k``. Non-increasing.
    converged : bool
        True when the run stopped because the best value improved by no more than `tol`
        over `patience` consecutive iterations; False when it used all `n_iter` iterations
        without stalling.
    """

    x: NDArray[np.float64]
    fun: float
    n_iter: int
    n_evals: int
    history: NDArray[np.float64]
    converged: bool


def _as_bounds(lower: ArrayLike, upper: ArrayLike) -> tuple[NDArray[np.float64], ...]:
    lo = np.atleast_1d(np.asarray(lower, dtype=float))
    hi = np.atleast_1d(np.asarray(upper, dtype=float))
    if lo.ndim != 1 or hi.ndim != 1:
        raise InputError("lower and upper must be scalars or 1-D arrays, one value per dimension")
    if lo.shape != hi.shape:
        raise InputError(
            f"lower has shape {lo.shape} but upper has shape {hi.shape}; give both the same length"
        )
    if lo.size == 0:
        raise InputError("lower and upper are empty; give at least one dimension")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise InputError("lower and upper must be finite; replace inf/nan with finite bounds")
    if not np.all(lo < hi):
        bad = np.flatnonzero(~(lo < hi)).tolist()
        raise InputError(f"lower must be < upper in every dimension; not so in dimensions {bad}")
    return lo, hi


def _check_positive_int(name: str, value: int, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise InputError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def particle_swarm(
    fun: Callable[[NDArray[np.float64]], ArrayLike],
    lower: ArrayLike,
    upper: ArrayLike,
    *,
    n_particles: int = 30,
    n_iter: int = 200,
    inertia: float = _CHI,
    cognitive: float = _C,
    social: float = _C,
    velocity_clamp: float | None = 0.5,
    seed: int | np.random.Generator | None = None,
    vectorized: bool = False,
    tol: float = 1e-12,
    patience: int = 50,
) -> SwarmResult:
    """Minimise `fun` over a box with a global-best particle swarm.

    Each particle ``i`` has a position ``x_i`` and velocity ``v_i`` in ``R^d``; every
    iteration draws ``r1, r2 ~ U[0, 1)^d`` per particle and updates

    ``v_i <- w v_i + c1 r1 (p_i - x_i) + c2 r2 (g - x_i)``,
    ``x_i <- x_i + v_i``,

    where ``p_i`` is the particle's own best position and ``g`` the best position of the
    whole swarm (global-best topology). The defaults ``w = 0.7298``, ``c1 = c2 = 1.49618``
    are the constriction coefficients of Clerc & Kennedy (2002) for ``phi = 4.1``
    (``w = chi``, ``c = chi * 2.05``), which make the swarm converge without a velocity
    limit [2]_; the method itself is that of Kennedy & Eberhart (1995) [1]_.

    Parameters
    ----------
    fun : callable
        Objective. With ``vectorized=False`` it takes one position, shape (d,), and returns
        a scalar. With ``vectorized=True`` it takes all positions, shape (n_particles, d),
        and returns shape (n_particles,). A NaN value is treated as +inf (never the best).
    lower, upper : array_like, shape (d,) or scalar
        Finite box bounds, ``lower < upper`` in every dimension.
    n_particles : int, default 30
        Swarm size (>= 1).
    n_iter : int, default 200
        Maximum number of iterations after the initial evaluation (>= 0).
    inertia, cognitive, social : float
        ``w``, ``c1``, ``c2`` above (finite, >= 0).
    velocity_clamp : float or None, default 0.5
        Each velocity component is clamped to ``+-velocity_clamp * (upper - lower)`` of its
        dimension (a fraction of the search range, dimensionless); None disables the
        clamp. Initial velocities are drawn uniformly in the same range (in
        ``+-(upper - lower)`` when the clamp is disabled).
    seed : int, numpy.random.Generator or None
        Source of randomness, passed to :func:`numpy.random.default_rng`. The same integer
        seed gives bit-identical results; a Generator is advanced in place.
    vectorized : bool, default False
        Whether `fun` evaluates the whole swarm at once (see `fun`). Both modes draw the
        same random numbers, so for the same seed they give the same result whenever the
        two forms of `fun` compute the same values.
    tol : float, default 1e-12
        Stall tolerance on the best value (same units as `fun`).
    patience : int, default 50
        Stop (``converged=True``) once the best value has improved by no more than `tol`
        over the last `patience` iterations (>= 1).

    Returns
    -------
    SwarmResult
        Best position and value, iteration and evaluation counts, history, convergence flag.

    Raises
    ------
    InputError
        For invalid bounds or settings, or a vectorized `fun` returning the wrong shape.

    Notes
    -----
    Bounds are enforced by clipping ("absorbing walls"): after the move, a position
    component outside ``[lower, upper]`` is set to the bound it crossed and that velocity
    component is set to zero, so every evaluated position lies inside the box. The
    initial positions are uniform in the box.

    Examples
    --------
    >>> res = particle_swarm(lambda x: float(x @ x), [-5, -5], [5, 5], seed=1)
    >>> bool(res.fun < 1e-8)
    True
    """
    lo, hi = _as_bounds(lower, upper)
    d = lo.size
    n = _check_positive_int("n_particles", n_particles, 1)
    n_max = _check_positive_int("n_iter", n_iter, 0)
    patience = _check_positive_int("patience", patience, 1)
    w = nonneg("inertia", inertia)
    c1 = nonneg("cognitive", cognitive)
    c2 = nonneg("social", social)
    tol = nonneg("tol", tol)
    span = hi - lo
    if velocity_clamp is None:
        vmax = None
        v0 = span
    else:
        clamp = nonneg("velocity_clamp", velocity_clamp)
        if clamp == 0:
            raise InputError("velocity_clamp must be > 0 (or None for no clamp), got 0")
        vmax = clamp * span
        v0 = vmax

    rng = np.random.default_rng(seed)

    def evaluate(pos: NDArray[np.float64]) -> NDArray[np.float64]:
        if vectorized:
            out = np.asarray(fun(pos.copy()), dtype=float)
            if out.shape != (n,):
                raise InputError(
                    f"vectorized fun returned shape {out.shape}, expected ({n},); "
                    "return one value per particle or use vectorized=False"
                )
        else:
            out = np.empty(n)
            for i in range(n):
                out[i] = float(np.asarray(fun(pos[i].copy()), dtype=float))
        return np.where(np.isnan(out), np.inf, out)

    x = lo + rng.random((n, d)) * span
    v = (2.0 * rng.random((n, d)) - 1.0) * v0
    f = evaluate(x)
    pbest_x = x.copy()
    pbest_f = f.copy()
    g = int(np.argmin(pbest_f))
    history = [float(pbest_f[g])]
    converged = False
    it = 0
    while it < n_max:
        it += 1
        r1 = rng.random((n, d))
        r2 = rng.random((n, d))
        v = w * v + c1 * r1 * (pbest_x - x) + c2 * r2 * (pbest_x[g] - x)
        if vmax is not None:
            v = np.clip(v, -vmax, vmax)
        x = x + v
        outside = (x < lo) | (x > hi)
        x = np.clip(x, lo, hi)
        v[outside] = 0.0
        f = evaluate(x)
        better = f < pbest_f
        pbest_x[better] = x[better]
        pbest_f[better] = f[better]
        g = int(np.argmin(pbest_f))
        history.append(float(pbest_f[g]))
        if it >= patience and history[-1 - patience] - history[-1] <= tol:
            converged = True
            break

    return SwarmResult(
        x=pbest_x[g].copy(),
        fun=float(pbest_f[g]),
        n_iter=it,
        n_evals=n * (it + 1),
        history=np.asarray(history),
        converged=converged,
    )
