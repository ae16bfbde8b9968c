"""The two-agent joint system: reductions to the one-agent model, symmetry, exact moments."""

from __future__ import annotations

import numpy as np
import pytest

from soie._errors import InputError
from soie.cost import exact_cost
from soie.joint import (
    Dyad,
    DyadMember,
    initial_moments,
    joint_system,
    two_agent_costs,
    two_agent_moments,
)
from soie.model import LinearAgent, NoiseModel
from soie.moments import propagate
from soie.params import AgentParams, CostParams, paper_defaults

SHORT = CostParams(horizon_s=2.0)  # 200 steps: fast, and the transients are all inside


def frozen_plant() -> AgentParams:
    """A plant of inertia 1e9 kg m^2, which does not move in 20 s.

    Its acceleration per Nm is 1e-12 of the robot's, so over a trial it drifts by ~1e-7 deg.
    That is far past the physical range the parameter objects keep, on purpose: the limit
    of an immovable partner is what the tests check, so the range check is stepped over.
    """
    plant = AgentParams()
    object.__setattr__(plant, "inertia_kgm2", 1e9)
    return plant


def frozen_partner_dyad(own_bias: float, haptic_std: float, cost: CostParams = SHORT) -> Dyad:
    return Dyad(
        own=DyadMember(sensing_bias_deg=own_bias, cost=cost),
        partner=DyadMember(agent=frozen_plant(), sensing_bias_deg=1.0, motor_std_Nm=0.3, cost=cost),
        haptic_std_deg=haptic_std,
    )


@pytest.mark.parametrize(
    ("own_bias", "partner_error", "haptic_std"), [(7.01, 2.56, 0.05), (0.0, 3.67, 0.2)]
)
def test_frozen_partner_reduces_to_one_agent_exactly(
    own_bias: float, partner_error: float, haptic_std: float
) -> None:
    # A partner that cannot move keeps its initial error mu = delta_mu for the whole trial,
    # and the haptic channel noise eps adds a fresh N(0, sigma_mu^2) sample per step, held:
    # exactly the one-agent haptic noise mu ~ N(delta_mu, sigma_mu^2) of the paper.
    dyad = frozen_partner_dyad(own_bias, haptic_std)
    m0 = np.array([0.0, partner_error, 0.0, 0.0])
    lam = np.linspace(0.0, 1.0, 11)
    j_own, _ = two_agent_costs(dyad, lam, 0.4, m0=m0)
    agent = LinearAgent.from_params(dyad.own.agent)
    noise = NoiseModel.create(
        own_bias_deg=own_bias,
        own_std_deg=0.05,
        partner_bias_deg=partner_error,
        partner_std_deg=haptic_std,
    )
    ref = exact_cost(agent, noise, SHORT, lam)
    # The partner's residual motion is O(1e-7) deg (see frozen_plant) against errors of O(1) deg.
    np.testing.assert_allclose(j_own, ref, rtol=1e-7)


def test_no_spring_decouples_into_two_one_agent_problems() -> None:
    # With k = 0 each agent is alone: its cost is the one-agent cost with H = 0, whatever
    # the other does.
    loose = AgentParams(coupling_stiffness_Nm_per_rad=0.0)
    dyad = Dyad(
        own=DyadMember(agent=loose, sensing_bias_deg=2.0, motor_std_Nm=0.1, cost=SHORT),
        partner=DyadMember(agent=loose, sensing_bias_deg=5.0, cost=SHORT),
        haptic_std_deg=0.0,
    )
    lam = np.linspace(0.05, 1.0, 7)
    j_own, j_partner = two_agent_costs(dyad, lam, 0.3)
    agent = LinearAgent.from_params(loose)
    own = exact_cost(
        agent,
        NoiseModel.create(own_bias_deg=2.0, partner_std_deg=0.0, motor_std_Nm=0.1),
        SHORT,
        lam,
    )
    partner = exact_cost(
        agent, NoiseModel.create(own_bias_deg=5.0, partner_std_deg=0.0), SHORT, 0.3
    )
    # Same closed form (exact_cost) on decoupled blocks: rounding only.
    np.testing.assert_allclose(j_own, own, rtol=1e-10)
    np.testing.assert_allclose(j_partner, np.full(7, partner), rtol=1e-10)


def test_costs_match_the_step_by_step_moments() -> None:
    # The power-sum closed form against propagate() over the joint 4-D system.
    dyad = Dyad.from_params(
        paper_defaults().with_(own_bias_deg=7.01, partner_bias_deg=3.67, horizon_s=1.0)
    )
    m0 = np.array([1.0, -0.5, 0.0, 2.0])
    j_own, j_partner = two_agent_costs(dyad, 0.2, 0.6, m0=m0)
    mom = two_agent_moments(dyad, 0.2, 0.6, m0=m0)
    m, P = mom.mean[1:], mom.cov[1:]
    N = dyad.own.cost.n_steps
    err_own = np.sum(m[:, 0] ** 2 + P[:, 0, 0] + 0.01 * (m[:, 2] ** 2 + P[:, 2, 2]))
    err_partner = np.sum(m[:, 1] ** 2 + P[:, 1, 1] + 0.01 * (m[:, 3] ** 2 + P[:, 3, 3]))
    # Two summation orders of the same exact map: rounding only.
    assert j_own == pytest.approx(err_own + N * 4.02 * 0.2**2, rel=1e-10)
    assert j_partner == pytest.approx(err_partner + N * 4.02 * 0.6**2, rel=1e-10)


def test_joint_system_sums_to_exact_cost_of_the_two_joint_agent() -> None:
    # With equal weights, the two members' costs add up to exact_cost of the joint agent.
    dyad = Dyad.from_params(
        paper_defaults().with_(own_bias_deg=1.0, partner_bias_deg=2.0, horizon_s=1.0)
    )
    agent, noise = joint_system(dyad)
    lam = np.array([[0.1, 0.7], [0.5, 0.5]])
    j_own, j_partner = two_agent_costs(dyad, lam[:, 0], lam[:, 1])
    ref = exact_cost(agent, noise, dyad.own.cost, lam)
    np.testing.assert_allclose(j_own + j_partner, ref, rtol=1e-12)  # same arithmetic, reordered


@pytest.mark.parametrize("sides", ["opposite", "same"])
def test_symmetric_agents_give_symmetric_costs(sides: str) -> None:
    dyad = Dyad(
        own=DyadMember(sensing_bias_deg=3.0, motor_std_Nm=0.1),
        partner=DyadMember(sensing_bias_deg=3.0, motor_std_Nm=0.1),
        bias_sides=sides,  # type: ignore[arg-type]
    )
    a, b = np.meshgrid(np.linspace(0, 1, 5), np.linspace(0, 1, 5), indexing="ij")
    j_own, j_partner = two_agent_costs(dyad, a, b)
    # Swapping the agents (and, for "opposite", negating the frame) maps the system onto
    # itself: J_own(a, b) = J_partner(b, a) up to rounding.
    np.testing.assert_allclose(j_own, j_partner.T, rtol=1e-9)


def test_moments_agree_with_propagate_on_joint_system() -> None:
    dyad = Dyad.from_params(paper_defaults().with_(own_bias_deg=1.0, horizon_s=0.5))
    agent, noise = joint_system(dyad)
    a = two_agent_moments(dyad, 0.3, 0.4)
    b = propagate(agent, noise, np.array([0.3, 0.4]), dt_s=0.01, n_steps=50)
    np.testing.assert_array_equal(a.mean, b.mean)  # the same call underneath


def test_bad_inputs_are_one_line_errors() -> None:
    with pytest.raises(InputError, match="share one spring"):
        Dyad(partner=DyadMember(agent=AgentParams(coupling_stiffness_Nm_per_rad=5.0)))
    with pytest.raises(InputError, match="bias_sides"):
        Dyad(bias_sides="left")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="shapes"):
        two_agent_costs(Dyad(), 0.1, 0.1, m0=[1.0, 2.0])
    with pytest.raises(InputError, match=r"sensing_std_deg must be in \[0, 180\]"):
        DyadMember(sensing_std_deg=-0.1)
    with pytest.raises(InputError, match="sensing_bias_deg must be finite"):
        DyadMember(sensing_bias_deg=float("nan"))
    with pytest.raises(InputError, match=r"haptic_std_deg must be in \[0, 180\]"):
        Dyad(haptic_std_deg=-1.0)


def test_initial_moments_default_to_zero() -> None:
    m, P = initial_moments()
    assert m.shape == (4,) and P.shape == (4, 4)
    assert not m.any() and not P.any()
    m, _ = initial_moments([1.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(m, [1.0, 2.0, 3.0, 4.0])
