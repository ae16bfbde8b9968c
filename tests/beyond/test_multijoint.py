"""n-joint SOIE: n = 1 is the one-joint optimiser; two joints against independent answers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from soie._errors import InputError
from soie.beyond.multijoint import optimal_impedance_nd, wrist_agent
from soie.cost import cost_from_moments, exact_cost
from soie.model import LinearAgent, NoiseModel
from soie.optimize import optimal_impedance
from soie.params import HUMAN_ROBOT_CONDITIONS, CostParams, paper_defaults

#: SPEC §2 reference stiffnesses (Nm/rad) of the human-robot conditions.
REFERENCE = {"SN": 30.79, "SS": 23.96, "NS": 6.30, "NN": 8.95}


@pytest.mark.parametrize("name", list(HUMAN_ROBOT_CONDITIONS))
def test_one_joint_reproduces_the_one_joint_optimum(name: str) -> None:
    own, partner = HUMAN_ROBOT_CONDITIONS[name]
    p = paper_defaults().with_(own_bias_deg=own, partner_bias_deg=partner)
    ref = optimal_impedance(p)
    agent = LinearAgent.from_params(p.agent)
    noise = NoiseModel.from_params(p.noise)
    r = optimal_impedance_nd(agent, noise, p.cost)
    assert r.lambda_[0] == ref.lambda_ and r.cost == ref.cost  # the same search: identical
    assert round(float(r.stiffness_Nm_per_rad[0]), 2) == REFERENCE[name]
    g = optimal_impedance_nd(agent, noise, p.cost, search="grid+lbfgsb")
    # The n-joint search on one joint: L-BFGS-B with finite-difference gradients stops
    # within ~1e-7 of the 1-D refine's lambda.
    assert g.lambda_[0] == pytest.approx(ref.lambda_, abs=1e-6)
    assert round(float(g.stiffness_Nm_per_rad[0]), 2) == REFERENCE[name]


def test_decoupled_two_joints_are_two_one_joint_problems() -> None:
    cost = CostParams()
    agent = LinearAgent.from_matrices(inertia_kgm2=np.diag([0.008, 0.012]), n=2)
    noise = NoiseModel.create(own_bias_deg=[0.0, 7.01], partner_bias_deg=[3.67, 2.56])
    r = optimal_impedance_nd(agent, noise, cost)
    a = optimal_impedance(paper_defaults().with_(own_bias_deg=0.0, partner_bias_deg=3.67))
    b = optimal_impedance(
        paper_defaults().with_(own_bias_deg=7.01, partner_bias_deg=2.56, inertia_kgm2=0.012)
    )
    # A diagonal plant separates the cost into a sum: the optimum is the pair of 1-D optima
    # (L-BFGS-B with FD gradients vs the 1-D refine: ~1e-7 in lambda).
    np.testing.assert_allclose(r.lambda_, [a.lambda_, b.lambda_], atol=1e-6)
    assert r.cost == pytest.approx(a.cost + b.cost, rel=1e-9)


def test_coupled_inertia_in_modal_coordinates() -> None:
    # With isotropic connection, gains (equal lambda), weights and noise stds, an inertia
    # I = R diag(a, b) R' is decoupled by the rotation R: the cost equals the sum of two
    # one-joint costs with inertias a, b and the rotated biases R' delta.
    th = 0.4
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    a_i, b_i = 0.006, 0.011
    agent = LinearAgent.from_matrices(inertia_kgm2=R @ np.diag([a_i, b_i]) @ R.T, n=2)
    own = np.array([1.0, 5.0])
    partner = np.array([3.0, -2.0])
    noise = NoiseModel.create(own_bias_deg=own, partner_bias_deg=partner, motor_std_Nm=0.05)
    cost = CostParams(horizon_s=5.0)
    lam = 0.23
    J = float(exact_cost(agent, noise, cost, np.array([lam, lam])))
    own_m, partner_m = R.T @ own, R.T @ partner
    parts = 0.0
    for j, inertia in enumerate((a_i, b_i)):
        one = LinearAgent.from_matrices(inertia_kgm2=inertia, n=1)
        nz = NoiseModel.create(
            own_bias_deg=own_m[j], partner_bias_deg=partner_m[j], motor_std_Nm=0.05
        )
        parts += float(exact_cost(one, nz, cost, lam))
    assert J == pytest.approx(parts, rel=1e-9)  # same physics in two frames: rounding only


def test_wrist_cost_against_an_independent_step_loop() -> None:
    # The closed form against a plain loop over scipy's expm of the augmented matrix.
    agent = wrist_agent()
    noise = NoiseModel.create(
        own_bias_deg=[2.0, 7.0], partner_bias_deg=[3.0, 1.0], motor_std_Nm=[0.02, 0.05]
    )
    cost = CostParams(horizon_s=1.0)
    lam = np.array([0.3, 0.1])
    Abar = agent.closed_loop(lam)
    X = np.zeros((6, 6))
    X[:4, :4] = Abar * cost.dt_s
    X[:4, 4:] = agent.B * cost.dt_s
    E = expm(X)
    Phi, G = E[:4, :4], E[:4, 4:]
    s_mean, s_cov = noise.torque_moments(agent, lam)
    m = np.zeros(4)
    P = np.zeros((4, 4))
    means, covs = [m], [P]
    for _ in range(cost.n_steps):
        m = Phi @ m + G @ s_mean
        P = Phi @ P @ Phi.T + G @ s_cov @ G.T
        means.append(m)
        covs.append(P)
    ref = cost_from_moments(np.array(means), np.array(covs), lam, cost, n=2)
    got = exact_cost(agent, noise, cost, lam)
    assert float(got) == pytest.approx(float(ref), rel=1e-9)  # scipy Pade vs our Taylor


def test_wrist_optimum_is_a_local_minimum() -> None:
    agent = wrist_agent()
    noise = NoiseModel.create(own_bias_deg=[0.0, 7.01], partner_bias_deg=[3.67, 2.56])
    cost = CostParams(horizon_s=5.0)
    r = optimal_impedance_nd(agent, noise, cost)
    assert r.search == "grid+lbfgsb" and r.lambda_.shape == (2,)
    probes = r.lambda_ + 1e-3 * np.array([[1, 0], [-1, 0], [0, 1], [0, -1]])
    probes = np.clip(probes, 0.0, 1.0)
    assert np.all(exact_cost(agent, noise, cost, probes) >= r.cost)


def test_bad_inputs() -> None:
    agent = wrist_agent()
    with pytest.raises(InputError, match="one entry per joint"):
        optimal_impedance_nd(agent, NoiseModel.create(own_bias_deg=[1.0, 2.0, 3.0]), CostParams())
    with pytest.raises(InputError, match="grid has"):
        optimal_impedance_nd(agent, NoiseModel.create(), CostParams(), grid_points=1000)
    with pytest.raises(InputError, match="search"):
        optimal_impedance_nd(agent, NoiseModel.create(), CostParams(), search="newton")  # type: ignore[arg-type]
