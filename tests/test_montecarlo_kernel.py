"""The compiled Monte Carlo paths are the array version's: the same draws, the same sums."""

from __future__ import annotations

import numpy as np
import pytest

from soie import LinearAgent, NoiseModel, monte_carlo, paper_defaults
from soie.montecarlo import _simulate_block
from soie.montecarlo_kernel import CHUNK_STEPS

P = paper_defaults()
AGENT = LinearAgent.from_params(P.agent)
TWO = LinearAgent.from_matrices(
    inertia_kgm2=np.array([[0.02, 0.004], [0.004, 0.015]]),
    coupling_stiffness_Nm_per_rad=np.diag([17.32, 12.0]),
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


def _both(agent, noise, lam, moments: bool, n_paths: int = 40):
    seq = np.random.SeedSequence(2024)
    a = agent.as_lambda(lam)
    args = (agent, noise, P.cost, a, n_paths, seq, "exact", 1, moments)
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
    fast, slow = _both(TWO, NOISE_TWO, lam, moments, n_paths=30)
    assert fast.per_path.shape == (2, 30)
    np.testing.assert_allclose(fast.per_path, slow.per_path, rtol=RTOL)
    if moments:
        _close_second_moments(fast.sum_zz, slow.sum_zz)


def test_the_estimate_is_the_array_versions_with_blocks_and_moments() -> None:
    import soie.montecarlo as mc

    lam = np.array([0.05, 0.11, 0.3])
    noise = NoiseModel.create(own_bias_deg=7.01, partner_bias_deg=2.56)
    fast = monte_carlo(AGENT, noise, P.cost, lam, n_paths=70, block_paths=25, seed=3)
    with pytest.MonkeyPatch.context() as mp:
        array = mc._simulate_block
        mp.setattr(mc, "_simulate_block", lambda *a: array(*a, compiled=False))
        slow = monte_carlo(AGENT, noise, P.cost, lam, n_paths=70, block_paths=25, seed=3)
    np.testing.assert_allclose(fast.cost, slow.cost, rtol=RTOL)
    np.testing.assert_allclose(fast.cost_se, slow.cost_se, rtol=1e-10)  # a difference of sums
