"""Physics of the simulated Hi5 dyad and its equivalence with the controller class."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from soie._errors import InputError
from soie.control import Gains, ImpedanceController, SafetyLimits, Sensors
from soie.device.loop import Device
from soie.model import DEG_PER_RAD
from soie.sim import (
    ROBOT_ROBOT_TARGET,
    DyadParams,
    DyadPlant,
    DyadResult,
    Hi5Params,
    RelaxedHand,
    SimDevice,
    draw_motor_noise,
    draw_sensing_noise,
    simulate_dyad,
    zoh_discretise,
)

# Stiffness pairs (Nm/rad) spanning the impedance map: lambda_min 1.1, lambda_max 46.9.
K_PAIRS = np.array([[1.1, 1.1], [46.9, 46.9], [5.6, 30.0], [1.1, 46.9]])
T0 = np.array([0.0, 2.874, 4.64, 7.734])


def noise_free(control_period_s: float = 0.001) -> DyadResult:
    hi5 = Hi5Params(control_period_s=control_period_s)
    n_steps = round(10.0 / control_period_s)
    return simulate_dyad(
        ROBOT_ROBOT_TARGET.at(T0),
        K_PAIRS,
        0.01 * K_PAIRS,
        np.zeros((n_steps, T0.size, 2)),
        params=DyadParams(hi5=hi5),
    )


def test_noise_free_exact_feedforward_tracks_the_target() -> None:
    r = noise_free()
    err_deg = np.abs(r.angle_rad - r.target_rad[..., None]).max(axis=0) * DEG_PER_RAD
    # The only error left is the zero-order hold of the feedforward I q*'' over 1 ms: a
    # torque error of about I |q*'''| dt / 2 <= 0.008 * 9.9 * 5e-4 = 4e-5 Nm, i.e. a static
    # deflection of 2e-3 deg on the softest spring (1.1 Nm/rad). Measured: 1.3e-3 deg.
    assert err_deg.max() < 5e-3
    # It is the hold, not an integration error: it halves with the period (O(dt)).
    r2 = noise_free(0.0005)
    err2 = np.abs(r2.angle_rad - r2.target_rad[..., None]).max(axis=0) * DEG_PER_RAD
    ratio = err_deg / err2
    assert np.all((ratio > 1.8) & (ratio < 2.2))
    # The decoded target q~ + tau/K equals the target to the same accuracy (tau ~ 0).
    dec_err = np.abs(r.decoded_target_rad - r.target_rad[..., None]).max() * DEG_PER_RAD
    assert dec_err < 5e-3


def test_interaction_torques_equal_and_opposite() -> None:
    rng = [np.random.default_rng(i) for i in range(4)]
    nu = draw_sensing_noise(rng, 2000, [[0.0, 7.0]], 0.05)
    r = simulate_dyad(ROBOT_ROBOT_TARGET.at(T0), K_PAIRS, 0.01 * K_PAIRS, nu, duration_s=2.0)
    tau = r.interaction_torque_Nm
    assert np.abs(tau).max() > 0.1  # a real pull: 7 deg bias difference
    # tau_1 = k(q2 - q1) and tau_2 = k(q1 - q2) are the same rounded difference: exact.
    np.testing.assert_array_equal(tau[..., 0], -tau[..., 1])
    expected = 17.2 * (r.angle_rad[..., 1] - r.angle_rad[..., 0])
    np.testing.assert_allclose(tau[..., 0], expected, rtol=1e-12, atol=1e-15)


def test_exact_step_conserves_energy_of_an_undamped_pair() -> None:
    plant = DyadPlant.from_params(DyadParams())
    x = np.array([0.2, -0.1, 0.5, -1.0])
    e0 = float(plant.energy(x))
    energies = []
    for _ in range(10_000):  # 10 s at 1 kHz, no input
        x = plant.step(x, np.zeros(2))
        energies.append(float(plant.energy(x)))
    # The exact exponential of a conservative system only loses rounding: ~1e-16 per step,
    # a random walk over 1e4 steps stays far below 1e-11 relative.
    assert max(abs(e - e0) for e in energies) / e0 < 1e-11


def test_energy_never_increases_with_hand_damping() -> None:
    plant = DyadPlant.from_params(DyadParams(hand_2=RelaxedHand(0.0, 0.064)))
    x = np.array([0.2, -0.1, 0.5, -1.0])
    e = [float(plant.energy(x))]
    for _ in range(10_000):
        x = plant.step(x, np.zeros(2))
        e.append(float(plant.energy(x)))
    d = np.diff(e)
    assert np.all(d <= 1e-15 * e[0])  # non-increasing up to rounding
    assert e[-1] < 0.5 * e[0]  # and the damper does dissipate


def test_zoh_step_matches_an_independent_ode_solver() -> None:
    plant = DyadPlant.from_params(DyadParams(hand_1=RelaxedHand()))
    x0 = np.array([0.1, -0.2, 0.3, 0.4])
    u = np.array([0.7, -0.3])

    def f(_t: float, x: np.ndarray) -> np.ndarray:
        return plant.A @ x + plant.B @ u

    ref = solve_ivp(f, (0.0, 0.001), x0, rtol=1e-12, atol=1e-14, method="DOP853").y[:, -1]
    # solve_ivp at rtol 1e-12 is accurate to ~1e-12 of |x| ~ 0.5.
    np.testing.assert_allclose(plant.step(x0, u), ref, rtol=0, atol=1e-11)
    phi, _ = zoh_discretise(plant.A, plant.B, 0.001)
    np.testing.assert_allclose(phi, plant.Phi, rtol=1e-15)


def test_class_and_batched_sim_give_the_same_torques() -> None:
    # Small sensor range so that the watchdog trips and recovers in some trials.
    limits = SafetyLimits(torque_sensor_range_Nm=0.4, recovery_cycles=7)
    hi5 = Hi5Params(torque_sensor_range_Nm=0.4)
    params = DyadParams(hi5=hi5, limits=limits)
    n_steps = 600
    rngs = [np.random.default_rng(10 + i) for i in range(4)]
    bias = np.array([[0.0, 7.0], [3.0, 1.0], [7.0, 0.0], [2.0, 2.0]])
    nu = draw_sensing_noise(rngs, n_steps, bias, 0.05)
    r = simulate_dyad(
        ROBOT_ROBOT_TARGET.at(T0),
        K_PAIRS,
        0.01 * K_PAIRS,
        nu,
        params=params,
        duration_s=n_steps * 0.001,
        record_every=1,
    )
    assert r.watchdog_trips.sum() > 0  # the comparison covers trips and recoveries
    for n in range(T0.size):
        for i in range(2):
            k = float(K_PAIRS[n, i])
            ctrl = ImpedanceController(Gains(lambda_=k / DEG_PER_RAD), limits=limits)
            out = np.empty(n_steps)
            dec = np.empty(n_steps)
            for s in range(n_steps):
                sensors = Sensors(
                    float(r.angle_rad[s, n, i]),
                    float(r.velocity_rad_s[s, n, i]),
                    float(r.sensed_torque_Nm[s, n, i]),
                    float(r.sensed_target_rad[s, n, i]),
                    float(r.target_velocity_rad_s[s, n]),
                    float(r.target_acceleration_rad_s2[s, n]),
                )
                out[s] = ctrl.update(s * 0.001, 0.0 if s == 0 else 0.001, sensors)
                dec[s] = ctrl.decoded_target_rad
            # Same IEEE operations on the same inputs (k built back from lambda may differ
            # in the last bit): agreement to 1e-12 Nm.
            np.testing.assert_allclose(out, r.motor_torque_Nm[:, n, i], rtol=0, atol=1e-12)
            np.testing.assert_allclose(dec, r.decoded_target_rad[:, n, i], rtol=1e-12)
            assert ctrl.watchdog.trips == r.watchdog_trips[n, i]


def test_noise_is_per_trial_and_seeded() -> None:
    a = draw_sensing_noise([np.random.default_rng(3), np.random.default_rng(4)], 100, 1.0, 0.05)
    b = draw_sensing_noise([np.random.default_rng(4)], 100, 1.0, 0.05)
    np.testing.assert_array_equal(a[:, 1], b[:, 0])  # trial 2 alone draws the same
    # Mean of 200 samples of N(1 deg, 0.05^2): within 5 standard errors (0.018 deg).
    assert abs(a.mean() * DEG_PER_RAD - 1.0) < 0.02


def test_sim_device_is_a_device_and_tracks() -> None:
    dev = SimDevice(own_std_deg=0.0)
    assert isinstance(dev, Device)
    ctrl = ImpedanceController(Gains(lambda_=0.3))
    worst = 0.0
    for k in range(2000):
        s = dev.read()
        dev.write(ctrl.update(k * 0.001, 0.0 if k == 0 else 0.001, s))
        worst = max(worst, abs(s.angle_rad - s.target_rad))
    # Noise-free, exact feedforward, starting on the target: only the hold errors remain,
    # the feedforward's (I |jerk| dt / 2 / (K + k) ~ 1e-6 rad on 17.2 + 17.2 Nm/rad) and
    # the O(dt^2) mid-step hold of the partner's pull. Measured: 1.2e-6 rad.
    assert worst < 5e-6
    assert dev.time_s == pytest.approx(2.0)


def test_motor_noise_is_per_trial_seeded_and_scaled() -> None:
    a = draw_motor_noise([np.random.default_rng(s) for s in (1, 2)], 5000, 0.3)
    b = draw_motor_noise([np.random.default_rng(s) for s in (1, 2)], 5000, 0.3)
    assert a.shape == (5000, 2, 2)
    np.testing.assert_array_equal(a, b)
    assert abs(a.std() / 0.3 - 1) < 0.02 and abs(a.mean()) < 0.01
    assert not np.array_equal(a[:, 0], a[:, 1])
    with pytest.raises(InputError, match="motor_std_Nm"):
        draw_motor_noise([np.random.default_rng(0)], 10, -1.0)
    with pytest.raises(InputError, match="motor_std_Nm"):
        DyadParams(motor_std_Nm=-0.1)


def test_motor_noise_is_required_when_declared_and_zero_noise_changes_nothing() -> None:
    n_steps = 2000
    nu = np.zeros((n_steps, T0.size, 2))
    target = ROBOT_ROBOT_TARGET.at(T0)
    K = K_PAIRS
    with pytest.raises(InputError, match="draw_motor_noise"):
        simulate_dyad(target, K, 0.01 * K, nu, params=DyadParams(motor_std_Nm=0.1), duration_s=2.0)
    with pytest.raises(InputError, match="motor noise must have shape"):
        simulate_dyad(target, K, 0.01 * K, nu, duration_s=2.0, motor_noise_Nm=np.zeros((3, 4, 2)))
    plain = simulate_dyad(target, K, 0.01 * K, nu, duration_s=2.0)
    zero = simulate_dyad(target, K, 0.01 * K, nu, duration_s=2.0, motor_noise_Nm=np.zeros_like(nu))
    np.testing.assert_array_equal(plain.angle_rad, zero.angle_rad)


def test_motor_noise_enters_the_applied_torque_not_the_command_record() -> None:
    """A torque zeta held over one 1 ms period moves the state by Gamma zeta, exactly."""
    nu = np.zeros((2, 1, 2))
    zeta = np.zeros((2, 1, 2))
    zeta[0, 0, 0] = 0.5
    target = ROBOT_ROBOT_TARGET.at(np.array([0.0]))
    K = np.array([[10.0, 10.0]])
    kw = dict(duration_s=0.002, record_every=1)
    r0 = simulate_dyad(target, K, 0.1 * K, nu, **kw)
    r1 = simulate_dyad(target, K, 0.1 * K, nu, motor_noise_Nm=zeta, **kw)
    # The command of the first cycle is the same: the noise is not part of it.
    np.testing.assert_array_equal(r1.motor_torque_Nm[0], r0.motor_torque_Nm[0])
    plant = DyadPlant.from_params(DyadParams())
    x0 = np.concatenate([r0.angle_rad[1, 0], r0.velocity_rad_s[1, 0]])
    x1 = np.concatenate([r1.angle_rad[1, 0], r1.velocity_rad_s[1, 0]])
    np.testing.assert_allclose(x1 - x0, plant.Gamma @ np.array([0.5, 0.0]), rtol=1e-12, atol=1e-18)


def test_observe_steps_sees_every_control_cycle_and_changes_nothing() -> None:
    from soie.sim.dyad import observe_steps

    rng = [np.random.default_rng(i) for i in range(4)]
    nu = draw_sensing_noise(rng, 2000, [[0.0, 7.0]], 0.05)
    args = (ROBOT_ROBOT_TARGET.at(T0), K_PAIRS, 0.01 * K_PAIRS, nu)
    seen: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = []
    with observe_steps(lambda t, q, tau, tr: seen.append((t, q.copy(), tau.copy(), tr.copy()))):
        r = simulate_dyad(*args, duration_s=2.0)
    plain = simulate_dyad(*args, duration_s=2.0)  # outside the block: no hook
    assert len(seen) == 2000
    np.testing.assert_array_equal(r.angle_rad, plain.angle_rad)
    assert [s[0] for s in seen[:3]] == [0.0, 0.001, 0.002]
    # Every tenth cycle is a recorded sample: the hook sees what the controllers used.
    q = np.stack([s[1] for s in seen[::10]])
    tau = np.stack([s[2] for s in seen[::10]])
    np.testing.assert_array_equal(q, r.angle_rad)
    np.testing.assert_array_equal(tau, r.sensed_torque_Nm)
    assert not np.any(np.stack([s[3] for s in seen]))
