"""lambda*: the SPEC reference values, an independent optimiser, bounds, the map's shape."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.optimize

from soie import (
    LinearAgent,
    NoiseModel,
    exact_cost,
    impedance_map,
    optimal_impedance,
    paper_defaults,
)
from soie.params import HUMAN_ROBOT_CONDITIONS

# SPEC §2 reference stiffnesses (Nm/rad) from an independent implementation.
REFERENCE = {"SN": 30.79, "SS": 23.96, "NS": 6.30, "NN": 8.95}


@pytest.mark.parametrize("condition", list(REFERENCE))
def test_spec_reference_stiffnesses_within_half_a_percent(condition: str) -> None:
    nu, mu = HUMAN_ROBOT_CONDITIONS[condition]
    r = optimal_impedance(paper_defaults().with_(own_bias_deg=nu, partner_bias_deg=mu))
    # The tolerance: 0.5 % (the reference is quoted to 2 decimals).
    assert r.stiffness_Nm_per_rad == pytest.approx(REFERENCE[condition], rel=5e-3)
    assert not r.at_bound
    assert r.damping_Nms_per_rad == pytest.approx(0.01 * r.stiffness_Nm_per_rad)


@pytest.mark.parametrize(("nu", "mu"), [(7.01, 2.56), (0.0, 3.67), (2.0, 6.0), (0.0, 0.0)])
def test_refine_agrees_with_scipy_bounded_minimiser(nu: float, mu: float) -> None:
    p = paper_defaults().with_(own_bias_deg=nu, partner_bias_deg=mu)
    ag = LinearAgent.from_params(p.agent)
    nz = NoiseModel.from_params(p.noise)
    r = optimal_impedance(p)
    f = lambda x: float(exact_cost(ag, nz, p.cost, x)[()])  # noqa: E731
    lo = max(0.0, r.lambda_ - 0.02)
    ref = scipy.optimize.minimize_scalar(
        f, bounds=(lo, min(1.0, r.lambda_ + 0.02)), method="bounded", options={"xatol": 1e-10}
    )
    # Both resolve the minimum of a smooth cost: agreement to 1e-6 in lambda (~6e-5 Nm/rad),
    # and our cost is never worse than scipy's by more than rounding.
    assert r.lambda_ == pytest.approx(ref.x, abs=1e-6)
    assert r.cost <= ref.fun * (1 + 1e-12)


def test_optimum_on_the_lower_bound_is_reported() -> None:
    # No haptic noise: at lambda = 0 nothing drives the error, so any stiffness only
    # adds sensing noise and effort.
    r = optimal_impedance(paper_defaults().with_(own_bias_deg=1.0, partner_std_deg=0.0))
    assert r.lambda_ == 0.0 and r.at_bound


def test_optimum_on_the_upper_bound_is_reported() -> None:
    # No effort cost and a sharp agent with a noisy partner: stiffer is always better.
    r = optimal_impedance(paper_defaults().with_(effort_weight=0.0, partner_bias_deg=5.0))
    assert r.lambda_ == 1.0 and r.at_bound


def test_the_8x8_map_falls_with_own_noise_and_rises_with_partner_noise() -> None:
    b = np.arange(8.0)
    m = impedance_map(b, b)
    k = m.stiffness_Nm_per_rad
    # Strictly monotone along both axes except the sharp-sharp corner, where both
    # biases are zero and only the stds matter.
    assert np.all(np.diff(k, axis=0) < 0)
    assert np.all(np.diff(k, axis=1) > 0)
    assert not m.at_bound.any()
    # Each map cell equals the single-condition optimiser (same algorithm, batched).
    one = optimal_impedance(paper_defaults().with_(own_bias_deg=3.0, partner_bias_deg=5.0))
    assert m.lambda_[3, 5] == pytest.approx(one.lambda_, abs=1e-9)


def test_cost_curve_is_returned_for_plots() -> None:
    r = optimal_impedance(paper_defaults())
    assert r.grid_lambda.shape == (101,) and r.grid_cost.shape == (101,)
    assert r.cost <= r.grid_cost.min()
