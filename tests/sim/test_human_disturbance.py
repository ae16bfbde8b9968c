"""The human SOIE model with a Gauss-Markov cloud disturbance (soie.sim.human)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from soie._errors import InputError
from soie.disturbance import GaussMarkov
from soie.model import LinearAgent, NoiseModel
from soie.moments import propagate
from soie.params import CostParams
from soie.search import optimize_conditions
from soie.sim.human import WristParams, predicted_error_deg, soie_lambda

W = WristParams()
AGENT = LinearAgent.from_params(W.agent())


def test_batched_effort_weights_with_a_cloud_equal_one_by_one_optimisation() -> None:
    own = np.array([2.56, 3.67, 1.0, 5.0])
    partner = np.array([3.67, 2.56, 0.5, 4.0])
    r = np.array([4.02, 1.0, 10.0, 0.5])
    own_cloud = np.array([1.0, 0.5, 2.0, 0.0])
    partner_cloud = np.array([0.0, 0.8, 0.3, 1.2])
    tau = np.array([0.4, 0.2, 0.8, 0.4])
    lam = soie_lambda(
        own,
        partner,
        r,
        own_cloud_std_deg=own_cloud,
        own_cloud_tau_s=tau,
        partner_cloud_std_deg=partner_cloud,
        partner_cloud_tau_s=0.3,
    )
    for i in range(own.size):
        noise = NoiseModel.create(
            own_bias_deg=own[i],
            own_std_deg=W.own_std_deg,
            partner_bias_deg=partner[i],
            partner_std_deg=W.partner_std_deg,
            motor_std_Nm=0.0,
        )
        gm = GaussMarkov.create(
            own_std_deg=own_cloud[i],
            own_tau_s=tau[i],
            partner_std_deg=partner_cloud[i],
            partner_tau_s=0.3,
        )
        ref = optimize_conditions(AGENT, noise, CostParams(effort_weight=r[i]), disturbance=gm)
        # Scaling every noise amplitude by sqrt(R_ref / R) is an exact identity of the
        # minimiser, so only the optimiser's resolution (zooms to 1e-4, then a parabola)
        # separates the two.
        assert lam[i] == pytest.approx(ref.lam[0], abs=1e-6)


def test_cloud_of_zero_std_keeps_todays_lambda() -> None:
    own = np.array([2.56, 3.67])
    a = soie_lambda(own, 3.0, [4.02, 1.0])
    b = soie_lambda(own, 3.0, [4.02, 1.0], own_cloud_std_deg=0.0, own_cloud_tau_s=0.1)
    np.testing.assert_array_equal(a, b)


def test_own_cloud_lowers_and_partner_cloud_raises_lambda() -> None:
    # The own disturbance reaches the torque through L' (more impedance amplifies it), the
    # partner's through H (more impedance rejects it). Values at the wrist defaults, tau
    # 0.4 s: own 0, 0.5, 1, 2 deg -> 0.349, 0.337, 0.302, 0.198; partner -> 0.349, 0.364,
    # 0.404, 0.527 (sharp bias 2.56, partner 3.67, R 4.02).
    s = np.array([0.0, 0.5, 1.0, 2.0])
    for own, partner in ((2.56, 3.67), (3.67, 2.56), (1.0, 1.0)):
        lo = soie_lambda(own, partner, 4.02, own_cloud_std_deg=s)
        hi = soie_lambda(own, partner, 4.02, partner_cloud_std_deg=s)
        assert np.all(np.diff(lo) < 0), lo
        assert np.all(np.diff(hi) > 0), hi


def test_predicted_error_with_a_cloud_matches_step_by_step_moments() -> None:
    own, partner, lam = 3.67, 2.56, 0.2
    noise = NoiseModel.create(own_bias_deg=own, partner_bias_deg=partner)
    gm = GaussMarkov.create(own_std_deg=1.5, own_tau_s=0.4, partner_std_deg=0.5, partner_tau_s=0.3)
    m = propagate(AGENT, noise, np.array([lam]), dt_s=0.01, n_steps=2000, disturbance=gm)
    ref = math.sqrt(float(np.mean(m.mean[1:, 0] ** 2 + m.cov[1:, 0, 0])))
    got = predicted_error_deg(
        own,
        partner,
        lam,
        own_cloud_std_deg=1.5,
        own_cloud_tau_s=0.4,
        partner_cloud_std_deg=0.5,
        partner_cloud_tau_s=0.3,
    )
    # Two exact computations of the same sum (doubling vs step by step): rounding only.
    assert float(got) == pytest.approx(ref, rel=1e-9)
    assert float(got) > float(predicted_error_deg(own, partner, lam))


def test_cloud_inputs_are_validated() -> None:
    with pytest.raises(InputError):
        soie_lambda(1.0, 1.0, 4.02, own_cloud_std_deg=-1.0)
    with pytest.raises(InputError):
        predicted_error_deg(1.0, 1.0, 0.2, partner_cloud_std_deg=1.0, partner_cloud_tau_s=0.0)
