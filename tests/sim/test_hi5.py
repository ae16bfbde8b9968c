"""Tests for soie.sim.hi5: the handle's exact zero-order-hold step and its parameter checks."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from soie._errors import InputError
from soie.sim.dyad import DyadParams, DyadPlant
from soie.sim.hi5 import Hi5Params, RelaxedHand, SimDevice, zoh_discretise


@pytest.mark.parametrize("hand", [None, RelaxedHand()])
def test_zoh_step_is_the_exponential_of_the_augmented_matrix(hand: RelaxedHand | None) -> None:
    plant = DyadPlant.from_params(DyadParams(hand_1=hand))
    phi, gam = zoh_discretise(plant.A, plant.B, 0.001)
    aug = np.zeros((6, 6))
    aug[:4, :4], aug[:4, 4:] = plant.A, plant.B
    e = expm(aug * 0.001)
    # Two algorithms for one exponential (scipy's Pade, the core's Taylor series): they
    # agree to a few units in the last place of the largest entry (|Phi| <= 1, |Gamma| ~ 6e-5).
    np.testing.assert_allclose(phi, e[:4, :4], rtol=0, atol=1e-14)
    np.testing.assert_allclose(gam, e[:4, 4:], rtol=1e-13, atol=0)
    assert phi.flags.c_contiguous and gam.flags.c_contiguous


def test_zoh_step_of_one_handle_conserves_energy_without_damping() -> None:
    # A handle on a spring, no damping: Phi is a rotation in the (sqrt(k) q, sqrt(I) qdot)
    # plane, so its determinant is 1 to rounding.
    i, k = 0.008, 17.2
    phi, _ = zoh_discretise([[0.0, 1.0], [-k / i, 0.0]], [[0.0], [1.0 / i]], 0.001)
    assert np.linalg.det(phi) == pytest.approx(1.0, abs=1e-14)


def test_bad_shapes_and_parameters_raise() -> None:
    with pytest.raises(InputError, match="shapes"):
        zoh_discretise(np.eye(3), np.ones((3, 1)), 0.001)
    with pytest.raises(InputError, match="inertia_kgm2 must be > 0"):
        Hi5Params(inertia_kgm2=0.0)
    with pytest.raises(InputError, match="torque_noise_std_Nm must be >= 0"):
        Hi5Params(torque_noise_std_Nm=-1.0)
    assert Hi5Params(encoder_resolution_rad=0).encoder_resolution_rad == 0.0
    with pytest.raises(InputError, match="damping_Nms_per_rad must be >= 0"):
        RelaxedHand(damping_Nms_per_rad=-0.1)
    with pytest.raises(InputError, match="own_std_deg must be >= 0"):
        SimDevice(own_std_deg=-1.0)
