"""Closed-loop matrices in degree units (SPEC §1–2)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from soie import InputError, LinearAgent, NoiseModel, paper_defaults
from soie.model import lambda_to_stiffness, stiffness_to_lambda


def test_matrices_of_the_paper_defaults() -> None:
    ag = LinearAgent.from_params(paper_defaults().agent)
    inertia_deg = 0.008 * math.pi / 180  # Nm s^2/deg
    np.testing.assert_allclose(ag.A, [[0, 1], [0, 0]])
    np.testing.assert_allclose(ag.B, [[0], [1 / inertia_deg]], rtol=1e-15)
    np.testing.assert_allclose(ag.H, [[17.32 * math.pi / 180, 0.0]], rtol=1e-15)
    lam = 0.3
    # Abar = A - B H - B L', L' = lambda [1, rho] Nm/deg
    expected = np.array(
        [[0, 1], [-(17.32 * math.pi / 180 + lam) / inertia_deg, -(lam * 0.01) / inertia_deg]]
    )
    np.testing.assert_allclose(ag.closed_loop(lam), expected, rtol=1e-13)


def test_intrinsic_impedance_enters_as_unit_free_ratios() -> None:
    ag = LinearAgent.from_params(
        paper_defaults().with_(stiffness_Nm_per_rad=1.28, damping_Nms_per_rad=0.064).agent
    )
    np.testing.assert_allclose(ag.A, [[0, 1], [-1.28 / 0.008, -0.064 / 0.008]])


def test_batched_gain_and_closed_loop_shapes() -> None:
    ag = LinearAgent.from_params(paper_defaults().agent)
    lam = np.linspace(0, 1, 5)
    assert ag.gain(lam).shape == (5, 1, 2)
    assert ag.closed_loop(lam).shape == (5, 2, 2)
    np.testing.assert_allclose(ag.gain(lam)[:, 0, 1], 0.01 * lam)


def test_stiffness_conversion_round_trip() -> None:
    assert lambda_to_stiffness(1.0) == pytest.approx(180 / math.pi)
    assert stiffness_to_lambda(lambda_to_stiffness(0.42)) == pytest.approx(0.42)


def test_torque_noise_moments() -> None:
    ag = LinearAgent.from_params(paper_defaults().agent)
    nz = NoiseModel.create(
        own_bias_deg=2.0,
        own_std_deg=0.1,
        partner_bias_deg=3.0,
        partner_std_deg=0.2,
        motor_std_Nm=0.05,
    )
    lam = 0.5
    mean, cov = nz.torque_moments(ag, lam)
    h = 17.32 * math.pi / 180
    # s = -lambda nu + h mu + zeta on the position components
    assert mean[0] == pytest.approx(-lam * 2.0 + h * 3.0)
    assert cov[0, 0] == pytest.approx(lam**2 * 0.01 + h**2 * 0.04 + 0.05**2)


def test_bad_matrices_rejected() -> None:
    with pytest.raises(InputError, match="positive definite"):
        LinearAgent.from_matrices(inertia_kgm2=np.array([[1.0, 2.0], [2.0, 1.0]]))
    with pytest.raises(InputError, match="must be a scalar or an 2x2"):
        LinearAgent.from_matrices(inertia_kgm2=np.eye(2), stiffness_Nm_per_rad=np.ones(3))
    with pytest.raises(InputError, match="standard deviation is never negative"):
        NoiseModel.create(own_std_deg=-1.0)
