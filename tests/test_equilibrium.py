"""Two-agent SOIE: best responses, the fixed-point iteration and its reports."""

from __future__ import annotations

import numpy as np
import pytest

from soie._errors import InputError
from soie.equilibrium import best_response, fixed_point, fixed_point_map
from soie.joint import Dyad, DyadMember
from soie.optimize import optimal_impedance
from soie.params import AgentParams, paper_defaults
from soie.responses import detect_cycle


def frozen_plant() -> AgentParams:
    """A plant of inertia 1e9 kg m^2, which does not move in 20 s.

    Its acceleration per Nm is 1e-12 of the robot's, so over a trial it drifts by ~1e-7 deg.
    That is far past the physical range the parameter objects keep, on purpose: the limit
    of an immovable partner is what the tests check, so the range check is stepped over.
    """
    plant = AgentParams()
    object.__setattr__(plant, "inertia_kgm2", 1e9)
    return plant


def test_frozen_partner_best_response_is_the_one_agent_optimum() -> None:
    # Same equivalence through the optimiser: the best response to a frozen partner whose
    # error is delta_mu is lambda* of optimal_impedance for (delta_nu, delta_mu).
    dyad = Dyad(
        own=DyadMember(sensing_bias_deg=7.01),
        partner=DyadMember(agent=frozen_plant(), sensing_bias_deg=1.0, motor_std_Nm=0.3),
        haptic_std_deg=0.05,
    )
    m0 = np.array([0.0, 2.56, 0.0, 0.0])
    lam, _ = best_response(dyad, 0.3, m0=m0)
    ref = optimal_impedance(paper_defaults().with_(own_bias_deg=7.01, partner_bias_deg=2.56))
    # Both searches refine to ~1e-8 in lambda; the frozen partner perturbs the cost ~1e-8.
    assert lam == pytest.approx(ref.lambda_, abs=1e-6)
    assert round(ref.stiffness_Nm_per_rad, 2) == 6.30


@pytest.mark.parametrize("sides", ["opposite", "same"])
def test_symmetric_agents_give_symmetric_fixed_points(sides: str) -> None:
    dyad = Dyad(
        own=DyadMember(sensing_bias_deg=3.0, motor_std_Nm=0.1),
        partner=DyadMember(sensing_bias_deg=3.0, motor_std_Nm=0.1),
        bias_sides=sides,  # type: ignore[arg-type]
    )
    fp = fixed_point(dyad, relaxation=0.7)
    assert fp.converged
    # The Jacobi sweep treats both alike; both searches resolve lambda to ~1e-8.
    assert fp.lambda_self == pytest.approx(fp.lambda_partner, abs=1e-6)


def test_fixed_point_is_a_mutual_best_response() -> None:
    dyad = Dyad.from_params(
        paper_defaults().with_(own_bias_deg=2.0, partner_bias_deg=1.0), partner_motor_std_Nm=0.2
    )
    fp = fixed_point(dyad, relaxation=0.7, tol=1e-7)
    assert fp.converged and fp.status == "converged"
    br_own, _ = best_response(dyad, fp.lambda_partner, who="own")
    br_partner, _ = best_response(dyad, fp.lambda_self, who="partner")
    # Converged means max |BR - lambda| < tol = 1e-7.
    assert br_own == pytest.approx(fp.lambda_self, abs=1e-7)
    assert br_partner == pytest.approx(fp.lambda_partner, abs=1e-7)
    assert fp.history.shape == (fp.iterations + 1, 2)
    d = fp.to_dict()
    for key in ("lambda_self", "lambda_partner", "iterations", "converged", "lambda_one_agent"):
        assert key in d


def test_fixed_partner_gives_one_best_response() -> None:
    dyad = Dyad.from_params(paper_defaults().with_(own_bias_deg=7.01, partner_bias_deg=2.56))
    fp = fixed_point(dyad, fix_partner=0.5)
    assert fp.partner_fixed and fp.iterations == 1 and fp.lambda_partner == 0.5
    assert fp.lambda_self == pytest.approx(best_response(dyad, 0.5)[0], abs=1e-12)


def test_max_iterations_is_reported() -> None:
    # Without motor noise the iteration creeps towards lambda = 0 (see the module notes):
    # two rounds do not converge.
    dyad = Dyad.from_params(paper_defaults().with_(own_bias_deg=7.01, partner_bias_deg=2.56))
    fp = fixed_point(dyad, max_iter=2)
    assert not fp.converged and fp.status == "max_iterations" and fp.iterations == 2


def test_cycle_detection() -> None:
    two = np.array([[0.1, 0.2], [0.5, 0.6]] * 6)
    assert detect_cycle(two, 1e-6) == 2
    three = np.array([[0.1, 0.2], [0.5, 0.6], [0.3, 0.1]] * 6)
    assert detect_cycle(three, 1e-6) == 3
    drift = np.linspace(0, 1e-3, 40)[:, None] * np.ones(2)  # slow monotone: no cycle
    assert detect_cycle(drift, 1e-6) == 0


def test_map_matches_single_fixed_points() -> None:
    dyad = Dyad.from_params(paper_defaults().with_(horizon_s=2.0), partner_motor_std_Nm=0.2)
    fm = fixed_point_map([0.0, 4.0], [1.0, 3.0], dyad, relaxation=0.7, grid_points=41)
    assert fm.lambda_self.shape == (2, 2)
    for i, a in enumerate([0.0, 4.0]):
        for j, p in enumerate([1.0, 3.0]):
            one = Dyad(
                own=DyadMember(sensing_bias_deg=a, cost=dyad.own.cost),
                partner=DyadMember(sensing_bias_deg=p, motor_std_Nm=0.2, cost=dyad.own.cost),
            )
            fp = fixed_point(one, relaxation=0.7, grid_points=41)
            # The same iteration, batched or not: identical up to rounding in the searches.
            assert fm.lambda_self[i, j] == pytest.approx(fp.lambda_self, abs=1e-9)
            assert fm.status[i, j] == fp.status


def test_bad_inputs_are_one_line_errors() -> None:
    with pytest.raises(InputError, match="relaxation"):
        fixed_point(Dyad(), relaxation=0.0)
    with pytest.raises(InputError, match="tol must be > 0"):
        fixed_point(Dyad(), tol=0.0)
    with pytest.raises(InputError, match="max_iter must be >= 1"):
        fixed_point(Dyad(), max_iter=0)
    with pytest.raises(InputError, match="other lambda must be finite"):
        best_response(Dyad(), float("inf"))
    with pytest.raises(InputError, match="who"):
        best_response(Dyad(), 0.1, who="both")  # type: ignore[arg-type]
