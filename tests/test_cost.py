"""The cost: the O(log N) doubling equals the per-step sum of the Methods."""

from __future__ import annotations

import numpy as np
import pytest

from soie import LinearAgent, NoiseModel, exact_cost, paper_defaults, propagate
from soie.cost import cost_from_moments
from soie.params import CostParams

P = paper_defaults()
AGENT = LinearAgent.from_params(P.agent)


@pytest.mark.parametrize(("nu", "mu"), [(0.0, 3.67), (7.01, 2.56), (0.0, 0.0), (3.0, 5.0)])
def test_doubling_equals_the_per_step_sum(nu: float, mu: float) -> None:
    noise = NoiseModel.create(own_bias_deg=nu, partner_bias_deg=mu)
    lam = np.array([0.0, 0.01, 0.11, 0.42, 1.0])
    mo = propagate(AGENT, noise, lam, dt_s=P.cost.dt_s, n_steps=P.cost.n_steps)
    loop = cost_from_moments(mo.mean, mo.cov, lam, P.cost)
    # Same arithmetic in another order: agreement to ~1e-12 relative.
    np.testing.assert_allclose(exact_cost(AGENT, noise, P.cost, lam), loop, rtol=1e-10)


def test_terminal_weight_and_initial_state() -> None:
    cost = CostParams(q_terminal_position=3.0, q_terminal_velocity=0.2)
    noise = NoiseModel.create(own_bias_deg=1.0, partner_bias_deg=2.0)
    lam = np.array([0.2, 0.7])
    m0 = np.array([2.0, -5.0])
    P0 = np.array([[0.3, 0.01], [0.01, 0.2]])
    mo = propagate(AGENT, noise, lam, dt_s=cost.dt_s, n_steps=cost.n_steps, m0=m0, P0=P0)
    loop = cost_from_moments(mo.mean, mo.cov, lam, cost)
    np.testing.assert_allclose(exact_cost(AGENT, noise, cost, lam, m0=m0, P0=P0), loop, rtol=1e-10)


def test_cost_parts_by_hand_for_a_short_horizon() -> None:
    # Two steps of 0.01 s, written out: J = sum_i m_i'Q m_i + tr(Q P_i) + N R lambda^2.
    cost = CostParams(horizon_s=0.02, dt_s=0.01)
    noise = NoiseModel.create(own_bias_deg=1.0, partner_bias_deg=2.0)
    lam = 0.3
    mo = propagate(AGENT, noise, lam, dt_s=0.01, n_steps=2)
    Q = np.diag([1.0, 0.01])
    by_hand = (
        sum(mo.mean[i] @ Q @ mo.mean[i] + np.trace(Q @ mo.cov[i]) for i in (1, 2))
        + 2 * 4.02 * lam**2
    )
    assert exact_cost(AGENT, noise, cost, lam)[()] == pytest.approx(by_hand, rel=1e-12)


def test_batch_over_conditions_and_lambdas_broadcasts() -> None:
    noise = NoiseModel.create(
        own_bias_deg=np.array([[0.0], [7.0]])[:, None, :], partner_bias_deg=3.0
    )
    lam = np.linspace(0, 1, 11)
    c = exact_cost(AGENT, noise, P.cost, lam)
    assert c.shape == (2, 11)
    single = exact_cost(
        AGENT, NoiseModel.create(own_bias_deg=7.0, partner_bias_deg=3.0), P.cost, lam
    )
    np.testing.assert_allclose(c[1], single, rtol=1e-13)
