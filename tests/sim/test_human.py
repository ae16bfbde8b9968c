"""Tests for soie.sim.human: the wrist, its SOIE impedance choice and its learning."""

from __future__ import annotations

import math

import numpy as np
import pytest

from soie._errors import InputError
from soie.control.controller import impedance_torque
from soie.model import LinearAgent, NoiseModel
from soie.moments import propagate
from soie.optimize import optimal_impedance
from soie.params import CostParams, NoiseParams, SOIEParams
from soie.sim.human import (
    HumanHyper,
    LearningCurve,
    WristParams,
    cocontraction_from_lambda,
    effective_partner_bias_deg,
    lambda_from_cocontraction,
    predicted_error_deg,
    soie_lambda,
)
from soie.sim.wrist_trial import dyad_reference_noise_rad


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


def test_parameter_objects_check_their_numbers() -> None:
    with pytest.raises(InputError, match="effort_weight must be > 0"):
        HumanHyper(effort_weight=0.0)
    with pytest.raises(InputError, match="sharp_bias_deg must be >= 0"):
        HumanHyper(sharp_bias_deg=-1.0)
    with pytest.raises(InputError, match="lag_s must be finite"):
        WristParams(lag_s=float("nan"))
    with pytest.raises(InputError, match="tau_trials must be > 0"):
        LearningCurve(tau_trials=0.0)
    with pytest.raises(InputError, match="gain_per_rad must be > 0"):
        cocontraction_from_lambda(1.0, gain_per_rad=0.0)
    # Integers become floats.
    assert isinstance(WristParams(inertia_kgm2=1).inertia_kgm2, float)
