"""The compiled Monte Carlo paths are the array version's: the same draws, the same sums."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from soie import LinearAgent, NoiseModel, monte_carlo, paper_defaults
from soie.montecarlo import _simulate_block
from soie.montecarlo_kernel import CHUNK_STEPS

P = paper_defaults()
AGENT = LinearAgent.from_params(P.agent)
TWO = LinearAgent.from_matrices(
    inertia_kgm2=np.array([[0.02, 0.004], [0.004, 0.015]]),
    # not symmetric: a transposed H in the loop would show
    coupling_stiffness_Nm_per_rad=np.array([[17.32, 3.0], [-1.5, 12.0]]),
    coupling_damping_Nms_per_rad=np.diag([0.1, 0.0]),
)
#: Every noise term nonzero, with a batch of two conditions against the lambda.
NOISE = NoiseModel.create(
    own_bias_deg=[[7.01], [0.0]],
    own_std_deg=[[0.5], [1.5]],
    partner_bias_deg=[[2.56], [-1.0]],
    partner_std_deg=[[0.3], [2.0]],
    motor_std_Nm=[[0.02], [0.05]],
)
NOISE_TWO = NoiseModel.create(
    own_bias_deg=[7.01, -2.0],
    own_std_deg=[0.5, 1.0],
    partner_bias_deg=[2.56, 0.5],
    partner_std_deg=[0.3, 0.7],
    motor_std_Nm=[0.02, 0.01],
)
# Sums of a few products, rounded in another order (BLAS may fuse multiply-adds) and carried
# over 2000 steps: the largest difference measured on these cases is 9.3e-15 relative (one
# joint; 5.6e-16 for two), so 1e-12 leaves a hundredfold margin and still catches a wrong term.
RTOL = 1e-12


def _close_second_moments(fast, slow) -> None:
    """Each sum of z_i z_j to RTOL of sqrt(sum z_i^2 sum z_j^2), its size before cancelling."""
    diag = np.sqrt(np.abs(np.diagonal(slow, axis1=-2, axis2=-1)))
    scale = diag[..., :, None] * diag[..., None, :]
    err = np.max(np.abs(fast - slow) / np.where(scale > 0, scale, 1.0))
    assert err < RTOL, err


#: A terminal weight (0 in the paper) so that the final states' term is tested too.
COST_QT = dataclasses.replace(P.cost, q_terminal_position=50.0, q_terminal_velocity=0.5)


def _both(agent, noise, lam, moments: bool, n_paths: int = 40, cost=P.cost):
    seq = np.random.SeedSequence(2024)
    a = agent.as_lambda(lam)
    args = (agent, noise, cost, a, n_paths, seq, "exact", 1, moments)
    return _simulate_block(*args, compiled=True), _simulate_block(*args, compiled=False)


def test_chunked_draws_are_the_step_by_step_draws() -> None:
    # The kernel draws CHUNK_STEPS steps at once; the array version one step at a time.
    a, b = np.random.default_rng(7), np.random.default_rng(7)
    chunk = a.standard_normal((CHUNK_STEPS + 3, 11, 3))
    steps = np.stack([b.standard_normal((11, 3)) for _ in range(CHUNK_STEPS + 3)])
    assert np.array_equal(chunk, steps)


@pytest.mark.parametrize("moments", [False, True], ids=["one-joint loop", "general loop"])
def test_one_joint_paths_are_the_array_versions(moments: bool) -> None:
    lam = np.array([[0.0], [0.05], [0.11], [0.8], [2.0]])[:, None, :]  # (5, 1, 1) x noise (2,)
    fast, slow = _both(AGENT, NOISE, lam, moments)
    assert fast.per_path.shape == slow.per_path.shape == (5, 2, 40)
    rel = np.max(np.abs(fast.per_path - slow.per_path) / np.abs(slow.per_path))
    assert rel < RTOL, rel
    if moments:
        np.testing.assert_allclose(fast.sum_z, slow.sum_z, rtol=RTOL, atol=1e-12)
        _close_second_moments(fast.sum_zz, slow.sum_zz)
    else:
        assert fast.sum_z is None and fast.sum_zz is None


@pytest.mark.parametrize("moments", [False, True])
def test_two_joint_paths_are_the_array_versions(moments: bool) -> None:
    lam = np.array([[0.1, 0.3], [0.05, 1.0]])
    fast, slow = _both(TWO, NOISE_TWO, lam, moments, n_paths=30, cost=COST_QT)
    assert fast.per_path.shape == (2, 30)
    np.testing.assert_allclose(fast.per_path, slow.per_path, rtol=RTOL)
    if moments:
        _close_second_moments(fast.sum_zz, slow.sum_zz)


@pytest.mark.parametrize("moments", [False, True])
def test_the_estimate_is_the_array_versions_with_blocks(moments: bool) -> None:
    import soie.montecarlo as mc

    lam = np.array([0.05, 0.11, 0.3])
    noise = NoiseModel.create(own_bias_deg=7.01, partner_bias_deg=2.56)
    kw = {"n_paths": 70, "block_paths": 25, "seed": 3, "return_moments": moments}
    fast = monte_carlo(AGENT, noise, COST_QT, lam, **kw)
    with pytest.MonkeyPatch.context() as mp:
        array = mc._simulate_block
        mp.setattr(mc, "_simulate_block", lambda *a: array(*a, compiled=False))
        slow = monte_carlo(AGENT, noise, COST_QT, lam, **kw)
    np.testing.assert_allclose(fast.cost, slow.cost, rtol=RTOL)
    np.testing.assert_allclose(fast.cost_se, slow.cost_se, rtol=1e-10)  # a difference of sums
    if moments:
        assert fast.moments is not None and slow.moments is not None
        np.testing.assert_allclose(fast.moments.mean, slow.moments.mean, rtol=RTOL, atol=1e-12)
        # the covariance is a difference of sums: to RTOL of the second moments' size
        _close_second_moments(
            fast.moments.cov + np.einsum("...i,...j->...ij", fast.moments.mean, fast.moments.mean),
            slow.moments.cov + np.einsum("...i,...j->...ij", slow.moments.mean, slow.moments.mean),
        )


def test_a_noise_spread_batched_beyond_the_biases() -> None:
    # Each std its own condition (shape (3, 1)) against one bias: both versions broadcast it.
    noise = NoiseModel.create(own_bias_deg=7.01, own_std_deg=[[0.1], [0.5], [2.0]])
    fast, slow = _both(AGENT, noise, np.array([[0.05], [0.3]])[:, None, :], False)
    assert fast.per_path.shape == slow.per_path.shape == (2, 3, 40)
    np.testing.assert_allclose(fast.per_path, slow.per_path, rtol=RTOL)
    assert len({float(x) for x in fast.per_path[0, :, 0]}) == 3  # the three spreads differ
