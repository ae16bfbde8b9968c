"""Tests for soie.sim.human: SOIE impedance choice, wrist mechanics, EMG and calibration."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from soie._errors import InputError
from soie.analysis.emg import CalibrationProtocol, expected_envelope
from soie.control.controller import impedance_torque
from soie.model import LinearAgent, NoiseModel
from soie.moments import propagate
from soie.optimize import optimal_impedance
from soie.params import CostParams, NoiseParams, SOIEParams
from soie.sim.human import (
    HumanPopulation,
    LearningCurve,
    WristParams,
    calibration_recording,
    cocontraction_from_lambda,
    draw_humans,
    dyad_reference_noise_rad,
    effective_partner_bias_deg,
    emg_activation,
    fit_muscle_calibration,
    lambda_from_cocontraction,
    muscle_torques,
    predicted_error_deg,
    soie_lambda,
)


def test_batched_effort_weights_equal_one_by_one_optimisation() -> None:
    own = np.array([2.56, 3.67, 1.0, 5.0])
    partner = np.array([3.67, 2.56, 0.5, 4.0])
    r = np.array([4.02, 1.0, 10.0, 0.5])
    lam = soie_lambda(own, partner, r)
    w = WristParams()
    for o, p, rr, got in zip(own, partner, r, lam, strict=True):
        ref = optimal_impedance(
            SOIEParams(
                agent=w.agent(),
                noise=NoiseParams(own_bias_deg=o, partner_bias_deg=p),
                cost=CostParams(effort_weight=rr),
            )
        )
        # The noise scaling is an exact identity of the cost, so only the optimiser's
        # resolution (grid 0.01 refined by 4 zooms of 1/10, then a parabola) separates them.
        assert got == pytest.approx(ref.lambda_, abs=1e-6)


def test_predicted_error_matches_step_by_step_moments() -> None:
    own, partner, lam = 3.67, 2.56, 0.2
    w = WristParams()
    agent = LinearAgent.from_params(w.agent())
    noise = NoiseModel.create(own_bias_deg=own, partner_bias_deg=partner)
    m = propagate(agent, noise, np.array([lam]), dt_s=0.01, n_steps=2000)
    ref = math.sqrt(float(np.mean(m.mean[1:, 0] ** 2 + m.cov[1:, 0, 0])))
    # Two exact computations of the same sum (doubling vs step by step): rounding only.
    assert float(predicted_error_deg(own, partner, lam)) == pytest.approx(ref, rel=1e-9)


def test_cocontraction_mapping_is_the_stated_gain() -> None:
    # lambda 0.1 -> 0.1 * 180/pi = 5.7296 Nm/rad of stiffness, / 10 Nm/rad per Nm.
    assert float(cocontraction_from_lambda(0.1)) == pytest.approx(0.572958, abs=1e-6)
    x = np.linspace(0, 1, 5)
    np.testing.assert_allclose(
        lambda_from_cocontraction(cocontraction_from_lambda(x, gain_per_rad=7.0), gain_per_rad=7.0),
        x,
    )
    w = WristParams()
    c = 1.5
    assert float(w.stiffness_Nm_per_rad(c)) == pytest.approx(1.28 + 15.0)
    assert float(w.damping_Nms_per_rad(c)) == pytest.approx(0.064 + 0.15)


def test_effective_partner_bias() -> None:
    # 0.5 + 7.01 * 30 / (30 + 17.2)
    assert float(effective_partner_bias_deg(7.01, 30.0)) == pytest.approx(0.5 + 7.01 * 30 / 47.2)
    assert float(effective_partner_bias_deg(0.0, 30.0)) == pytest.approx(0.5)


def test_muscle_torques_split() -> None:
    u = np.array([-2.0, 0.0, 1.5])
    f, e = muscle_torques(u, 0.7)
    np.testing.assert_allclose(f - e, u)
    np.testing.assert_allclose(np.minimum(f, e), 0.7)
    with pytest.raises(InputError, match="cocontraction"):
        muscle_torques(u, -1.0)


def test_emg_activation_inverts_expected_envelope() -> None:
    h = draw_humans(1, seed=3)[0]
    tau = np.array([0.0, 0.5, 1.0, 4.0])
    act = emg_activation(
        tau, h.flexor, noise_gain_mV=h.emg_noise_gain_mV, baseline_mV=h.emg_baseline_mV
    )
    env = expected_envelope(act, noise_gain=h.emg_noise_gain_mV, baseline_mV=h.emg_baseline_mV)
    floor = math.sqrt(2 / math.pi) * h.emg_baseline_mV
    want = np.maximum((tau - h.flexor.b) / h.flexor.a, floor)
    np.testing.assert_allclose(env, want, rtol=1e-12)


def test_calibration_recovers_a_b_with_long_holds() -> None:
    h = dataclasses.replace(draw_humans(1, seed=11)[0], hold_accuracy=0.0)
    proto = CalibrationProtocol(hold_s=120.0)
    for k in range(3):
        f, e = fit_muscle_calibration(
            calibration_recording(h, np.random.default_rng(k), protocol=proto)
        )
        # 118 s of 100 Hz envelope per hold: the mean rectified EMG has relative s.e.
        # sqrt(pi/2 - 1)/sqrt(11 800) = 0.7 % per level; through the 4-point line that is
        # about 2 % on a and 0.02 Nm on b. 6 % and 0.08 Nm are three s.e. or more.
        assert f.a == pytest.approx(h.flexor.a, rel=0.06)
        assert e.a == pytest.approx(h.extensor.a, rel=0.06)
        assert f.b == pytest.approx(h.flexor.b, abs=0.08)
        assert e.b == pytest.approx(h.extensor.b, abs=0.08)


def test_calibration_with_paper_protocol_is_unbiased() -> None:
    humans = draw_humans(30, seed=5)
    ratio, diff = [], []
    for h in humans:
        f, e = fit_muscle_calibration(calibration_recording(h))
        ratio += [f.a / h.flexor.a, e.a / h.extensor.a]
        diff += [f.b - h.flexor.b, e.b - h.extensor.b]
    # One calibration (2 s holds, 3 % torque error) gives a within about 8 % (s.d.) and b
    # within 0.14 Nm; over 60 muscles the means have s.e. 1.1 % and 0.018 Nm, so 4 % and
    # 0.07 Nm are about four s.e.
    assert np.mean(ratio) == pytest.approx(1.0, abs=0.04)
    assert abs(np.mean(diff)) < 0.07
    assert np.all(np.isfinite(ratio))


def test_participants_do_not_depend_on_cohort_size() -> None:
    a = draw_humans(3, seed=9)
    b = draw_humans(7, seed=9)
    assert a[2] == b[2]
    assert a[0] != a[1]
    assert draw_humans(2, seed=9) == draw_humans(2, seed=9)


def test_no_spread_gives_typical_participant() -> None:
    pop = HumanPopulation(
        effort_weight_spread=0.0,
        bias_spread=0.0,
        relaxed_spread=0.0,
        gain_spread=0.0,
        motor_noise_spread=0.0,
        lag_spread=0.0,
        learning_spread=0.0,
        emg_spread=0.0,
    )
    h = draw_humans(2, seed=0, population=pop)
    assert h[0].hyper == pop.hyper
    assert h[0].wrist == pop.wrist
    assert h[0].flexor.a == pytest.approx(20.0)


def test_reference_noise_reproduces_the_wrist_law() -> None:
    rng = np.random.default_rng(0)
    n = 7
    q, qd = rng.normal(size=n), rng.normal(size=n)
    target = rng.normal(size=(1, n, 3))
    lagged = rng.normal(size=(1, n, 3))
    off, off_v, zeta = rng.normal(size=(1, n)), rng.normal(size=(1, n)), rng.normal(size=(1, n))
    k = rng.uniform(2, 40, n)
    d = 0.01 * k
    inertia = 0.008
    nu = dyad_reference_noise_rad(
        target_rad=target,
        lagged_target_rad=lagged,
        offset_deg=off,
        offset_velocity_deg_s=off_v,
        motor_noise_Nm=zeta,
        stiffness_Nm_per_rad=k,
        damping_Nms_per_rad=d,
        inertia_kgm2=inertia,
    )[0]
    eta, eta_d, eta_dd = target[0].T
    dyad = impedance_torque(q, qd, eta + nu, eta_d, eta_dd, k, d, inertia)
    r = lagged[0, :, 0] + off[0] * math.pi / 180
    r_d = lagged[0, :, 1] + off_v[0] * math.pi / 180
    want = inertia * lagged[0, :, 2] - k * (q - r) - d * (qd - r_d) + zeta[0]
    # An algebraic identity: rounding only.
    np.testing.assert_allclose(dyad, want, rtol=1e-10, atol=1e-12)


def test_learning_curve() -> None:
    lc = LearningCurve()
    e = lc.extra_cocontraction(np.arange(10))
    assert e[0] == pytest.approx(0.8)
    assert np.all(np.diff(e) < 0)
    # exp(-6) of 0.8 Nm: the last four trials are within 0.002 Nm of the optimum.
    assert e[6] < 0.002
    lag = lc.lag(np.arange(10), 0.03)
    assert lag[0] == pytest.approx(0.15) and lag[-1] < 0.05


def test_soie_lambda_rejects_bad_effort_weight() -> None:
    with pytest.raises(InputError, match="effort weight"):
        soie_lambda(1.0, 1.0, 0.0)
    with pytest.raises(InputError, match="stiffness_gain_per_rad"):
        WristParams(stiffness_gain_per_rad=0.0)
