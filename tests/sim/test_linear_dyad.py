"""The batched linear kernel of the robot-robot plant: against simulate_dyad, seeding, sums."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from soie._errors import InputError
from soie.model import DEG_PER_RAD
from soie.sim import ROBOT_ROBOT_TARGET, DyadParams, RelaxedHand, simulate_dyad
from soie.sim.linear_dyad import draw_path, path_generator, simulate_linear_dyad

SHORT = dataclasses.replace(ROBOT_ROBOT_TARGET, duration_s=1.0)
LAM = np.array([[[0.3, 0.5], [0.02, 0.9]], [[0.2, 0.2], [1.0, 0.0]]])
BIAS = np.array([[3.0, 7.0], [1.0, 0.0]])
SEEDS = [np.random.SeedSequence(5, spawn_key=(i,)) for i in range(2)]


def run(**kw: object) -> object:
    args: dict[str, object] = {
        "bias_deg": BIAS,
        "std_deg": 0.05,
        "seeds": SEEDS,
        "n_paths": 3,
        "target": SHORT,
    }
    args.update(kw)
    K = LAM * DEG_PER_RAD
    return simulate_linear_dyad(K, 0.01 * K, **args)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "params",
    [
        DyadParams(),
        DyadParams(hand_2=RelaxedHand()),
        DyadParams(initial="rest"),
        DyadParams(feedforward=False),
        DyadParams(motor_std_Nm=0.24, hand_2=RelaxedHand()),
    ],
    ids=["plain", "hand-2", "from-rest", "no-feedforward", "motor-noise-and-hand"],
)
def test_kernel_equals_simulate_dyad(params: DyadParams) -> None:
    st = run(params=params, trajectories=True, chunk_steps=300)
    n_steps = round(SHORT.duration_s / params.hi5.control_period_s)
    K = LAM * DEG_PER_RAD
    worst = 0.0
    for c in range(2):
        for p in range(3):
            t0, z = draw_path(path_generator(SEEDS[c], p), SHORT.zeros(), n_steps)
            assert t0 == st.t0_s[c, p]
            nu = (BIAS[c] + 0.05 * z[:, :2]) / DEG_PER_RAD
            zeta = params.motor_std_Nm * z[:, 2:]
            r = simulate_dyad(
                SHORT.at(np.array([t0, t0])),
                K[c],
                0.01 * K[c],
                np.repeat(nu[:, None], 2, 1),
                params=params,
                motor_noise_Nm=np.repeat(zeta[:, None], 2, 1),
            )
            assert r.saturated_steps.sum() == 0 and r.watchdog_trips.sum() == 0
            # simulate_dyad records before each step (t = 0, 10 ms, ...); the kernel after
            # each 10 steps (t = 10 ms, ..., T): compare the common times.
            eq = r.angle_rad[1:] - r.target_rad[1:, :, None]
            ev = r.velocity_rad_s[1:] - r.target_velocity_rad_s[1:, :, None]
            got = st.trajectories[:-1, c, :, p]  # (n_samples - 1, n_ctrl, 4)
            worst = max(worst, np.abs(got[..., :2] - eq).max(), np.abs(got[..., 2:] - ev).max())
    assert worst < 1e-11  # rad, rad/s: the same arithmetic up to rounding


def test_same_seed_same_bits_whatever_the_chunks_and_paths() -> None:
    a = run(chunk_steps=500, trajectories=True)
    b = run(chunk_steps=130, trajectories=True)
    assert np.array_equal(a.trajectories, b.trajectories)
    # The samples are the same bits; the sums differ only by the order of the additions.
    np.testing.assert_allclose(a.path_sq, b.path_sq, rtol=1e-13)
    e = run(chunk_steps=500)
    assert np.array_equal(e.path_sq, run(chunk_steps=500).path_sq)
    c = run(n_paths=5, trajectories=True)
    assert np.array_equal(c.trajectories[..., :3, :], a.trajectories)
    d = run(seeds=[np.random.SeedSequence(6, spawn_key=(i,)) for i in range(2)])
    assert not np.array_equal(d.path_mean, a.path_mean)


def test_running_sums_match_the_trajectories() -> None:
    st = run(n_paths=6, motor_std_Nm=0.05, trajectories=True)
    x = st.trajectories  # (T, c, k, M, 4)
    np.testing.assert_allclose(st.mean(), x.mean(axis=(0, 3)), rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(st.variance(), x.var(axis=3, ddof=1).mean(axis=0), rtol=1e-9)
    # Jackknife of the variance, leaving out each path in turn.
    M = 6
    loo = np.stack(
        [np.delete(x, p, axis=3).var(axis=3, ddof=1).mean(axis=0) for p in range(M)], axis=2
    )
    se = np.sqrt((M - 1) / M * ((loo - loo.mean(axis=2, keepdims=True)) ** 2).sum(axis=2))
    np.testing.assert_allclose(st.variance_se(), se, rtol=1e-6)
    np.testing.assert_allclose(
        st.mean_se(), x.mean(axis=0).std(axis=2, ddof=1) / np.sqrt(M), rtol=1e-12, atol=1e-18
    )
    assert st.time_s[0] == pytest.approx(0.01) and st.time_s[-1] == pytest.approx(1.0)
    # The linear regime: the mean feedback torque stays far below the 15.38 Nm limit.
    assert st.max_feedback_Nm.max() < 8.0


def test_motor_noise_enters_as_a_held_torque() -> None:
    quiet = run(n_paths=20)
    loud = run(n_paths=20, motor_std_Nm=0.1)
    assert np.all(loud.variance() > quiet.variance())
    np.testing.assert_allclose(loud.mean(), quiet.mean(), atol=2e-3)  # zero-mean torque


def test_bad_input() -> None:
    with pytest.raises(InputError, match="one seed per condition"):
        run(seeds=SEEDS[:1])
    with pytest.raises(InputError, match="n_paths"):
        run(n_paths=2)
    with pytest.raises(InputError, match="stiffness"):
        simulate_linear_dyad(
            np.ones((2, 2)), np.ones((2, 2)), bias_deg=0, std_deg=0, seeds=SEEDS, n_paths=3
        )
    with pytest.raises(InputError, match="std_deg"):
        run(std_deg=-1.0)
