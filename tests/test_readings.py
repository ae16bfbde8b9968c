"""Readings of the model (paper, plant, dyad): names, contracts and what each one computes."""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest

import soie
from soie._errors import InputError
from soie.equilibrium import fixed_points
from soie.impedance_map import ImpedanceMap, impedance_map
from soie.joint import joint_system, two_agent_costs
from soie.methods import Exact, MonteCarlo
from soie.model import DEG_PER_RAD, LinearAgent, NoiseModel
from soie.moments import steady_state
from soie.optimize import optimal_impedance
from soie.params import HUMAN_ROBOT_CONDITIONS, paper_defaults
from soie.readings import (
    DEFAULT_MOTOR_STD_NM,
    READINGS,
    check_reading,
    describe,
    dyad_of,
    one_agent_noise,
)

# lambda* and Jbar of the four human-robot conditions, and a hash of the 8 x 8 map, computed
# by the code before readings existed (float.hex: exact bits).
BEFORE = {
    "SN": ("0x1.1321dcdc62a17p-1", "0x1.7b76de4fb6482p+12"),
    "SS": ("0x1.ac28328a604e5p-2", "0x1.ea8ecae4757bfp+11"),
    "NS": ("0x1.c251eb6fa50d6p-4", "0x1.0a26b4e33277dp+8"),
    "NN": ("0x1.400b91ce0b03ap-3", "0x1.4aa53bae0cacap+8"),
}
BEFORE_MAP_SHA256 = "1027d607a7151619d77ed76677f6a91515c1754b8bc7555735dff26bdcea455e"

H_DEG = 17.32 / DEG_PER_RAD  # Nm/deg


def test_names_and_descriptions() -> None:
    assert READINGS == ("paper", "plant", "dyad", "sampled")
    for name in READINGS:
        assert check_reading(name) == name
        text = describe(name)
        assert text.endswith(".") and "\n" not in text
    with pytest.raises(InputError, match="paper, plant, dyad, sampled"):
        check_reading("papers")
    with pytest.raises(InputError, match="unknown reading"):
        optimal_impedance(paper_defaults(), reading="x")
    with pytest.raises(InputError, match="unknown reading"):
        impedance_map([0.0], [0.0], reading="x")


def test_default_motor_noise_is_sigma_zeta_through_the_wrist() -> None:
    assert DEFAULT_MOTOR_STD_NM == pytest.approx(
        math.sqrt(1.28**2 * 0.035 + 0.064**2 * 0.00035), rel=1e-12
    )
    assert DEFAULT_MOTOR_STD_NM == pytest.approx(0.2395, abs=1e-4)


@pytest.mark.parametrize("name", list(HUMAN_ROBOT_CONDITIONS))
def test_paper_reading_is_bit_identical_to_before(name: str) -> None:
    own, partner = HUMAN_ROBOT_CONDITIONS[name]
    p = paper_defaults().with_(own_bias_deg=own, partner_bias_deg=partner)
    doubling = Exact(solver="doubling")  # the cost's arithmetic before the closed form
    for r in (
        optimal_impedance(p, method=doubling),
        optimal_impedance(p, reading="paper", method=doubling),
    ):
        assert r.lambda_.hex() == BEFORE[name][0]
        assert r.cost.hex() == BEFORE[name][1]
        assert r.reading == "paper"
    # The closed form (the default) moves the cost's last digits (~1e-13 relative), and
    # lambda*, the vertex of a parabola through three nearly equal costs, by ~1e-11.
    for r in (optimal_impedance(p), optimal_impedance(p, reading="paper")):
        assert r.lambda_ == pytest.approx(float.fromhex(BEFORE[name][0]), rel=1e-10)
        assert r.cost == pytest.approx(float.fromhex(BEFORE[name][1]), rel=1e-10)
        assert r.reading == "paper"


def test_paper_map_is_bit_identical_to_before() -> None:
    b = np.arange(8.0)
    doubling = Exact(solver="doubling")
    for m in (
        impedance_map(b, b, method=doubling),
        impedance_map(b, b, reading="paper", method=doubling),
    ):
        digest = hashlib.sha256(m.lambda_.tobytes() + m.cost.tobytes()).hexdigest()
        assert digest == BEFORE_MAP_SHA256
        assert m.reading == "paper"
    ref = impedance_map(b, b, method=doubling)
    for m in (impedance_map(b, b), impedance_map(b, b, reading="paper")):
        # closed form: lambda* and Jbar within rtol 1e-10 of the doubling (see above)
        np.testing.assert_allclose(m.lambda_, ref.lambda_, rtol=1e-10)
        np.testing.assert_allclose(m.cost, ref.cost, rtol=1e-10)


def test_plant_is_the_paper_with_the_own_bias_negated() -> None:
    p = paper_defaults().with_(own_bias_deg=3.0, partner_bias_deg=5.0, motor_std_Nm=0.1)
    plant = optimal_impedance(p, reading="plant")
    negated = optimal_impedance(p.with_(own_bias_deg=-3.0))
    assert plant.lambda_ == negated.lambda_
    assert plant.cost == negated.cost
    assert plant.reading == "plant"
    b = np.array([0.0, 2.0, 6.0])
    m = impedance_map(b, b, p, reading="plant")
    direct = impedance_map(-b[::-1], b, p)  # rows -6, -2, 0
    # (the batches differ, so the stacked kernels may round differently)
    np.testing.assert_allclose(m.lambda_, direct.lambda_[::-1], rtol=1e-8)


@pytest.mark.parametrize("lam", [0.05, 0.3, 0.9])
def test_plant_steady_mean_error_has_the_closed_form(lam: float) -> None:
    # K = D = 0: the steady mean error is (h delta_mu + l delta_nu) / (h + l).
    agent = LinearAgent.from_params(paper_defaults().agent)
    dnu, dmu = 4.0, 1.5
    noise = one_agent_noise(NoiseModel.create(own_bias_deg=dnu, partner_bias_deg=dmu), "plant")
    ss = steady_state(agent, noise, lam, dt_s=0.01)
    h, k = H_DEG, lam  # Nm/deg: L = lambda Nm/deg
    assert ss.mean[0] == pytest.approx((h * dmu + k * dnu) / (h + k), rel=1e-10)
    raw = NoiseModel.create(own_bias_deg=dnu, partner_bias_deg=dmu)
    written = steady_state(agent, raw, lam, dt_s=0.01)
    assert written.mean[0] == pytest.approx((h * dmu - k * dnu) / (h + k), rel=1e-10)


@pytest.mark.parametrize("bias", [1.0, 3.0, 7.0])
def test_plant_is_exact_on_the_diagonal(bias: float) -> None:
    """Equal biases: the partner's error equals its bias at every lambda (both robots at it).

    The plant reading's steady mean error is then the two-agent model's, at every lambda;
    eq_mean as written misses it by 2 l b / (h + l).
    """
    p = paper_defaults().with_(own_bias_deg=bias, partner_bias_deg=bias)
    agent = LinearAgent.from_params(p.agent)
    noise = NoiseModel.from_params(p.noise)
    dyad = dyad_of(p)
    j_agent, j_noise = joint_system(dyad)
    for lam in (0.02, 0.2, 0.6, 1.0):
        plant = steady_state(agent, one_agent_noise(noise, "plant"), lam, dt_s=0.01)
        joint = steady_state(j_agent, j_noise, [lam, lam], dt_s=0.01)
        # The joint model's common frame has both errors at -delta ("same" sides).
        assert -joint.mean[1] == pytest.approx(bias, rel=1e-9)  # the partner errs at its bias
        assert plant.mean[0] == pytest.approx(-joint.mean[0], rel=1e-9)
        paper = steady_state(agent, noise, lam, dt_s=0.01)
        assert bias - paper.mean[0] == pytest.approx(2 * lam * bias / (H_DEG + lam), rel=1e-9)


def test_dyad_fixed_point_is_a_mutual_best_response_by_direct_scan() -> None:
    p = paper_defaults().with_(own_bias_deg=1.0, partner_bias_deg=5.0, motor_std_Nm=0.2)
    r = optimal_impedance(p, reading="dyad")
    assert r.reading == "dyad" and r.status == "converged" and r.partner_lambda is not None
    dyad = dyad_of(p)
    grid = np.linspace(0.0, 1.0, 4001)
    # The partner's best response to the own robot's lambda is the partner's own lambda ...
    _, partner_cost = two_agent_costs(dyad, r.lambda_, grid)
    assert abs(grid[np.argmin(partner_cost)] - r.partner_lambda) <= 2.5e-4
    # ... and the own robot's best response to the partner's is its own.
    own_cost, _ = two_agent_costs(dyad, grid, r.partner_lambda)
    assert abs(grid[np.argmin(own_cost)] - r.lambda_) <= 2.5e-4
    assert r.cost <= own_cost.min() + 1e-9 * abs(own_cost.min())
    # The reported grid stage is the own cost with the partner held at its fixed point.
    np.testing.assert_allclose(
        r.grid_cost, two_agent_costs(dyad, r.grid_lambda, r.partner_lambda)[0]
    )


@pytest.mark.parametrize("bias", [0.0, 3.0, 7.0])
def test_symmetric_pair_gives_symmetric_lambdas(bias: float) -> None:
    p = paper_defaults().with_(own_bias_deg=bias, partner_bias_deg=bias, motor_std_Nm=0.24)
    r = optimal_impedance(p, reading="dyad")
    assert r.partner_lambda == pytest.approx(r.lambda_, abs=1e-6)


def test_dyad_map_entries_are_the_own_lambda_at_each_pairs_fixed_point() -> None:
    p = paper_defaults().with_(motor_std_Nm=0.24)
    b = np.array([0.0, 2.0, 6.0])
    m = impedance_map(b, b, p, reading="dyad")
    assert m.reading == "dyad" and m.method == "exact"
    A, P = np.meshgrid(b, b, indexing="ij")
    direct = fixed_points(dyad_of(p), A.ravel(), P.ravel(), mirror=False)
    assert np.all(direct.converged)
    np.testing.assert_allclose(m.lambda_.ravel(), direct.lam[:, 0], atol=5e-6)
    # Robot 2 of condition (b1, b2) looks up (b2, b1): the partner's fixed-point lambda.
    np.testing.assert_allclose(m.lambda_.T.ravel(), direct.lam[:, 1], atol=5e-6)
    one = optimal_impedance(p.with_(own_bias_deg=6.0, partner_bias_deg=2.0), reading="dyad")
    assert one.lambda_ == pytest.approx(m.lambda_[2, 1], abs=1e-6)


def test_dyad_reading_needs_the_exact_method() -> None:
    with pytest.raises(InputError, match="exact"):
        optimal_impedance(paper_defaults(), reading="dyad", method=MonteCarlo(n_paths=10))
    with pytest.raises(InputError, match="exact"):
        impedance_map([0.0], [0.0], reading="dyad", method=MonteCarlo(n_paths=10))
    with pytest.raises(InputError, match="one-agent"):
        one_agent_noise(NoiseModel.create(), "dyad")


def test_the_reading_travels_with_a_saved_map(tmp_path) -> None:
    m = impedance_map([0.0, 4.0], [1.0, 3.0], reading="plant")
    m.save(tmp_path)
    back = ImpedanceMap.load(tmp_path)
    assert back.reading == "plant"
    np.testing.assert_array_equal(back.lambda_, m.lambda_)
    assert m.to_dict()["reading"] == "plant"
    assert optimal_impedance(paper_defaults(), reading="plant").to_dict()["reading"] == "plant"


def test_readings_are_reexported_by_the_beyond_package() -> None:
    import soie.beyond as beyond
    import soie.equilibrium as eq

    assert beyond.fixed_point is eq.fixed_point
    assert beyond.fixed_point_map is eq.fixed_point_map
    assert soie.optimal_impedance is optimal_impedance
