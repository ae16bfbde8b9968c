"""Time-varying impedance: exactness of the recursion, the adjoint gradient, the optimum."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm_frechet

from soie._errors import InputError
from soie.beyond.schedule import (
    discrete_step_derivative,
    interpolation_matrix,
    knot_grid,
    optimal_schedule,
    stage_costs,
    time_varying_cost,
)
from soie.cost import exact_cost
from soie.model import LinearAgent, NoiseModel
from soie.params import HUMAN_ROBOT_CONDITIONS, CostParams, paper_defaults

SHORT = CostParams(horizon_s=1.0)  # 100 steps: covers the transient, keeps tests fast


def setup(own: float = 7.01, partner: float = 2.56, cost: CostParams = SHORT):
    p = paper_defaults().with_(own_bias_deg=own, partner_bias_deg=partner, motor_std_Nm=0.02)
    return LinearAgent.from_params(p.agent), NoiseModel.from_params(p.noise), cost


def test_constant_schedule_equals_exact_cost() -> None:
    agent, noise, cost = setup(cost=CostParams())
    for lam, m0 in ((0.11, None), (0.6, [3.0, -10.0])):
        J, _ = time_varying_cost(agent, noise, cost, np.full(cost.n_steps, lam), m0=m0)
        # A step loop against the doubling closed form over 2000 steps: rounding only.
        assert J == pytest.approx(float(exact_cost(agent, noise, cost, lam, m0=m0)), rel=1e-10)


def test_frechet_derivative_matches_scipy() -> None:
    agent, _, _ = setup()
    lam, dt = 0.37, 0.01
    dPhi, dG = discrete_step_derivative(agent, np.array([[lam]]), dt)
    Abar = agent.closed_loop(lam)  # (2, 2) for a scalar lambda
    X = np.zeros((3, 3))
    X[:2, :2] = Abar * dt
    X[:2, 2:] = agent.B * dt
    E = np.zeros((3, 3))
    E[:2, :2] = -agent.B @ agent.gain(np.ones(1)) * dt  # dAbar/dlambda dt
    _, L = expm_frechet(X, E)
    # Two implementations of the same Fréchet derivative (Taylor vs Pade): ~1e-13 relative.
    np.testing.assert_allclose(dPhi[0], L[:2, :2], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(dG[0], L[:2, 2:], rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("m0", [None, [4.0, 0.0]])
def test_adjoint_gradient_matches_finite_differences(m0: list[float] | None) -> None:
    agent, noise, cost = setup()
    rng = np.random.default_rng(7)
    lam = 0.05 + 0.9 * rng.random(cost.n_steps)
    J, grad = time_varying_cost(agent, noise, cost, lam, m0=m0, gradient=True)
    assert grad is not None
    h = 1e-6
    for k in (0, 1, 17, 50, cost.n_steps - 1):
        e = np.zeros_like(lam)
        e[k] = h
        fd = (
            time_varying_cost(agent, noise, cost, lam + e, m0=m0)[0]
            - time_varying_cost(agent, noise, cost, lam - e, m0=m0)[0]
        ) / (2 * h)
        # Central differences: truncation ~h^2 J''' and rounding ~1e-16 J / h ~ 1e-9 of the
        # gradient's scale; 1e-6 relative (with an absolute floor) leaves room for both.
        assert grad[k] == pytest.approx(fd, rel=1e-6, abs=1e-6 * max(1.0, abs(J)))


def test_knot_gradient_through_interpolation() -> None:
    agent, noise, cost = setup()
    knots = knot_grid(cost.horizon_s, 20)
    Bm = interpolation_matrix(knots, np.arange(cost.n_steps) * cost.dt_s)
    theta = np.linspace(0.1, 0.5, 20)
    _, g = time_varying_cost(agent, noise, cost, Bm @ theta, gradient=True)
    assert g is not None
    gk = Bm.T @ g
    h = 1e-6
    e = np.zeros(20)
    e[3] = h
    fd = (
        time_varying_cost(agent, noise, cost, Bm @ (theta + e))[0]
        - time_varying_cost(agent, noise, cost, Bm @ (theta - e))[0]
    ) / (2 * h)
    assert gk[3] == pytest.approx(fd, rel=1e-6)  # as in the per-step check


@pytest.mark.parametrize("name", list(HUMAN_ROBOT_CONDITIONS))
@pytest.mark.parametrize("e0", [0.0, 3.0])
def test_time_varying_never_costs_more(name: str, e0: float) -> None:
    own, partner = HUMAN_ROBOT_CONDITIONS[name]
    p = paper_defaults().with_(own_bias_deg=own, partner_bias_deg=partner, horizon_s=2.0)
    s = optimal_schedule(p, n_knots=20, initial_error_deg=e0, maxiter=200)
    assert s.cost_time_varying <= s.cost_constant
    assert np.all((s.lambda_ >= 0.0) & (s.lambda_ <= 1.0))
    # The stage costs add up to the totals (same recursion; rounding only).
    total = np.sum(s.error_time_varying + s.effort_time_varying)
    assert total == pytest.approx(s.cost_time_varying, rel=1e-10)
    if e0 > 0:
        # An initial error is where a schedule pays: a stiff start removes it faster.
        assert s.reduction > 0.05 * s.cost_constant
        assert s.windows()["start"]["error"] > 0


def test_constant_optimum_with_initial_error_is_the_exact_optimum() -> None:
    p = paper_defaults().with_(own_bias_deg=7.01, partner_bias_deg=2.56, horizon_s=2.0)
    s = optimal_schedule(p, n_knots=20)
    ref_cost = float(
        exact_cost(
            LinearAgent.from_params(p.agent),
            NoiseModel.from_params(p.noise),
            p.cost,
            s.lambda_constant,
        )
    )
    assert s.cost_constant == pytest.approx(ref_cost, rel=1e-10)  # two evaluation orders


def test_interpolation_and_knots() -> None:
    k = knot_grid(20.0, 30)
    assert k[0] == 0.0 and k[-1] == 20.0 and np.all(np.diff(k) > 0)
    assert k[1] < 0.1  # cosine spacing resolves the first ~0.1 s
    u = knot_grid(20.0, 21, "uniform")
    np.testing.assert_allclose(np.diff(u), 1.0)
    B = interpolation_matrix(u, np.array([0.0, 0.5, 19.99, 20.0]))
    np.testing.assert_allclose(B.sum(axis=1), 1.0)
    np.testing.assert_allclose(B @ u, [0.0, 0.5, 19.99, 20.0])  # linear functions are exact


def test_stage_costs_sum_to_cost() -> None:
    agent, noise, cost = setup()
    lam = np.linspace(0.1, 0.4, cost.n_steps)
    err, eff = stage_costs(agent, noise, cost, lam, m0=[1.0, 0.0])
    J, _ = time_varying_cost(agent, noise, cost, lam, m0=[1.0, 0.0])
    assert np.sum(err + eff) == pytest.approx(J, rel=1e-12)


def test_bad_inputs() -> None:
    agent, noise, cost = setup()
    with pytest.raises(InputError, match="N = 100"):
        time_varying_cost(agent, noise, cost, np.ones(7))
    with pytest.raises(InputError, match="at least 2 knots"):
        knot_grid(1.0, 1)
    with pytest.raises(InputError, match="spacing"):
        knot_grid(1.0, 5, "log")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="one joint"):
        two = LinearAgent.from_matrices(inertia_kgm2=np.eye(2) * 0.008)
        time_varying_cost(two, noise, cost, np.ones(100))
