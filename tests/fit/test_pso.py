"""Tests for the particle swarm in soie.fit.pso."""

from __future__ import annotations

import numpy as np
import pytest

from soie._errors import InputError
from soie.fit import SwarmResult, particle_swarm


def sphere(x: np.ndarray) -> np.ndarray:
    # Works on one position (d,) and on a swarm (n, d): the row sums are the same bits.
    return np.sum(x**2, axis=-1)


def rosenbrock(x: np.ndarray) -> np.ndarray:
    return 100.0 * (x[..., 1] - x[..., 0] ** 2) ** 2 + (1.0 - x[..., 0]) ** 2


@pytest.mark.parametrize("d", [2, 5])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sphere_reaches_minimum(d: int, seed: int) -> None:
    res = particle_swarm(sphere, -5.0 * np.ones(d), 5.0 * np.ones(d), seed=seed)
    # The constricted swarm contracts geometrically on a convex bowl; with the defaults we see
    # 1e-18..2e-14 over 200 seeds (5-D), so 1e-8 leaves six orders of margin.
    assert res.fun < 1e-8
    assert np.all(np.abs(res.x) < 1e-4)
    assert res.fun == float(sphere(res.x))


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_rosenbrock_2d(seed: int) -> None:
    res = particle_swarm(rosenbrock, [-2.0, -2.0], [2.0, 2.0], seed=seed, n_iter=1000)
    # The minimum lies in a curved, flat valley: near (1, 1) the smallest Hessian eigenvalue is
    # about 0.4, so f ~ 0.2 |x - 1|^2 along the valley and a stalled swarm may stop at f ~ 1e-7,
    # i.e. |x - 1| ~ 1e-3 in the worst case. The worst over 200 seeds was 2.6e-4 (seed 1 here).
    np.testing.assert_allclose(res.x, [1.0, 1.0], atol=1e-3, rtol=0)
    assert res.converged


def test_same_seed_same_bits() -> None:
    a = particle_swarm(rosenbrock, [-2, -2], [2, 2], seed=123, n_iter=100)
    b = particle_swarm(rosenbrock, [-2, -2], [2, 2], seed=123, n_iter=100)
    # Exact equality: the run is a deterministic function of the seed.
    assert np.array_equal(a.x, b.x)
    assert a.fun == b.fun
    assert np.array_equal(a.history, b.history)
    assert (a.n_iter, a.n_evals, a.converged) == (b.n_iter, b.n_evals, b.converged)


def test_generator_seed_matches_integer_seed() -> None:
    a = particle_swarm(sphere, [-1, -1], [1, 1], seed=7, n_iter=20)
    b = particle_swarm(sphere, [-1, -1], [1, 1], seed=np.random.default_rng(7), n_iter=20)
    assert np.array_equal(a.history, b.history)


def test_different_seeds_differ() -> None:
    a = particle_swarm(sphere, [-1, -1], [1, 1], seed=1, n_iter=5)
    b = particle_swarm(sphere, [-1, -1], [1, 1], seed=2, n_iter=5)
    assert not np.array_equal(a.history, b.history)


@pytest.mark.parametrize("fun", [sphere, rosenbrock])
def test_vectorized_matches_scalar(fun) -> None:
    kw = dict(seed=42, n_iter=150)
    scalar = particle_swarm(fun, [-2, -2], [2, 2], vectorized=False, **kw)
    vector = particle_swarm(fun, [-2, -2], [2, 2], vectorized=True, **kw)
    # Same random draws, same per-row arithmetic: bit-identical.
    assert np.array_equal(scalar.x, vector.x)
    assert np.array_equal(scalar.history, vector.history)
    assert scalar.n_evals == vector.n_evals


def test_bounds_respected_every_evaluation() -> None:
    lo = np.array([1.0, -3.0, 0.5])
    hi = np.array([2.0, -1.0, 0.75])
    seen: list[np.ndarray] = []

    def shifted(x: np.ndarray) -> np.ndarray:
        seen.append(x.copy())
        # Unconstrained minimum at the origin, outside the box: the swarm presses on the walls.
        return np.sum(x**2, axis=-1)

    res = particle_swarm(shifted, lo, hi, seed=0, n_iter=60, vectorized=True)
    allx = np.concatenate(seen)
    assert np.all(allx >= lo) and np.all(allx <= hi)
    # Box-constrained minimum: the corner nearest the origin.
    np.testing.assert_allclose(res.x, [1.0, -1.0, 0.5], atol=1e-12)


def test_result_bookkeeping() -> None:
    res = particle_swarm(sphere, [-1, -1], [1, 1], n_particles=10, n_iter=25, seed=3, patience=100)
    assert isinstance(res, SwarmResult)
    assert res.n_iter == 25 and not res.converged
    assert res.n_evals == 10 * 26
    assert res.history.shape == (26,)
    assert np.all(np.diff(res.history) <= 0)
    assert res.history[-1] == res.fun


def test_n_iter_zero_evaluates_initial_swarm_only() -> None:
    res = particle_swarm(sphere, [-1], [1], n_particles=4, n_iter=0, seed=0)
    assert res.n_iter == 0 and res.n_evals == 4 and res.history.shape == (1,)


def test_nan_is_never_best() -> None:
    def f(x: np.ndarray) -> float:
        return float("nan") if x[0] > 0 else float(x[0] ** 2)

    res = particle_swarm(f, [-1.0], [1.0], seed=0, n_iter=50)
    assert res.x[0] <= 0 and np.isfinite(res.fun)


def test_frozen_result() -> None:
    res = particle_swarm(sphere, [-1], [1], seed=0, n_iter=2)
    with pytest.raises(AttributeError):
        res.fun = 0.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("lower", "upper", "match"),
    [
        ([0.0, 1.0], [1.0, 1.0], r"lower must be < upper"),
        ([2.0], [1.0], r"lower must be < upper"),
        ([0.0, 0.0], [1.0], r"same length"),
        ([0.0, -np.inf], [1.0, 1.0], r"finite"),
        ([0.0, np.nan], [1.0, 1.0], r"finite"),
        ([], [], r"empty"),
        ([[0.0]], [[1.0]], r"1-D"),
    ],
)
def test_bad_bounds_raise(lower, upper, match) -> None:
    with pytest.raises(InputError, match=match):
        particle_swarm(sphere, lower, upper)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(n_particles=0), r"n_particles must be an integer >= 1"),
        (dict(n_particles=2.5), r"n_particles must be an integer"),
        (dict(n_iter=-1), r"n_iter must be an integer >= 0"),
        (dict(patience=0), r"patience must be an integer >= 1"),
        (dict(inertia=-0.1), r"inertia must be >= 0"),
        (dict(social=np.inf), r"social must be finite"),
        (dict(velocity_clamp=0.0), r"velocity_clamp must be > 0"),
        (dict(tol=-1.0), r"tol must be"),
    ],
)
def test_bad_settings_raise(kwargs, match) -> None:
    with pytest.raises(InputError, match=match):
        particle_swarm(sphere, [0.0], [1.0], **kwargs)


def test_vectorized_wrong_shape_raises() -> None:
    with pytest.raises(InputError, match=r"vectorized fun returned shape"):
        particle_swarm(lambda x: np.sum(x), [0.0, 0.0], [1.0, 1.0], vectorized=True)


def test_no_velocity_clamp_still_converges() -> None:
    res = particle_swarm(sphere, [-5, -5], [5, 5], velocity_clamp=None, seed=0)
    # Constriction alone guarantees convergence (Clerc & Kennedy 2002); same margin as above.
    assert res.fun < 1e-8
