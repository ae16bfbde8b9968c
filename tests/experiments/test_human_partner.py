"""The modelled human partner of the dyad reading (human-robot) and the claims' measures."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy import stats

from soie.experiments.human_partner import HumanPartner, partner_fixed_point
from soie.joint import two_agent_costs
from soie.params import HUMAN_ROBOT_CONDITIONS, paper_defaults
from soie.report.claims_measures import input_moves, solver_resolution, wilcoxon_floor


def test_the_partner_is_the_simulated_participant() -> None:
    from soie.sim.human import WristParams

    w, h = WristParams(), HumanPartner()
    # Table I / SPEC: the participant's wrist, R of Table I, sigma_zeta of SPEC §2b.
    assert (h.inertia_kgm2, h.wrist_stiffness_Nm_per_rad, h.wrist_damping_Nms_per_rad) == (
        w.inertia_kgm2,
        w.relaxed_stiffness_Nm_per_rad,
        w.relaxed_damping_Nms_per_rad,
    )
    assert h.effort_weight == 4.02
    # sqrt(1.28^2 0.035 + 0.064^2 0.00035): the relaxed hand's disturbance.
    assert h.motor_std_Nm == pytest.approx(math.sqrt(1.28**2 * 0.035 + 0.064**2 * 0.00035))
    d = h.dyad(paper_defaults().with_(own_bias_deg=7.01, partner_bias_deg=3.67))
    assert d.bias_sides == "same"
    assert d.partner.agent.stiffness_Nm_per_rad == 1.28 and d.own.agent.stiffness_Nm_per_rad == 0
    assert d.partner.cost.effort_weight == 4.02 and d.partner.sensing_bias_deg == 3.67
    assert d.partner.motor_std_Nm == h.motor_std_Nm and d.own.motor_std_Nm == 0.0


def test_the_fixed_point_is_each_agents_best_response() -> None:
    fp = partner_fixed_point("SS")
    assert fp.status == "converged" and not fp.degenerate
    own, mu = HUMAN_ROBOT_CONDITIONS["SS"]
    dyad = HumanPartner().dyad(paper_defaults().with_(own_bias_deg=own, partner_bias_deg=mu))
    # A direct scan of the robot's cost with the human held at its lambda (step 2e-3).
    grid = np.linspace(0.0, 1.2, 601)
    cost, _ = two_agent_costs(dyad, grid, np.full_like(grid, fp.partner_lambda))
    assert fp.robot_lambda == pytest.approx(grid[int(np.argmin(cost))], abs=2e-3)
    # and of the human's with the robot held at its own.
    _, cost_h = two_agent_costs(dyad, np.full_like(grid, fp.robot_lambda), grid)
    assert fp.partner_lambda == pytest.approx(grid[int(np.argmin(cost_h))], abs=2e-3)
    assert fp.robot_stiffness_Nm_per_rad == pytest.approx(fp.robot_lambda * 180 / math.pi)


def test_a_free_riding_partner_is_flagged_degenerate() -> None:
    # A human whose effort costs 1e5 times more stays within one final search step
    # (1e-4) of lambda = 0: at the bound. At R = 4.02 it does not.
    lazy = replace(HumanPartner(), effort_weight=4.02e5)
    fp = partner_fixed_point("SN", partner=lazy)
    assert fp.partner_lambda < 1e-4
    assert fp.degenerate and "bound" in fp.reason
    assert not partner_fixed_point("SN").degenerate


def test_wilcoxon_floor_is_scipys_smallest_exact_p_times_holm() -> None:
    # 12 paired differences all of one sign: scipy's exact two-sided p is 2 / 2^12.
    p = stats.wilcoxon(np.arange(1.0, 13.0), method="exact").pvalue
    assert p == pytest.approx(2 / 4096, rel=1e-12)
    assert wilcoxon_floor(12, 4) == pytest.approx(4 * p, rel=1e-12) == pytest.approx(0.001953125)
    assert wilcoxon_floor(4, 4) == 0.5 and wilcoxon_floor(2, 4) == 1.0


def test_input_moves_of_a_linear_function_are_its_slopes_times_the_spread() -> None:
    def f(x: dict[str, float]) -> dict[str, float]:
        return {"y": 3.0 * x["a"] - 2.0 * x["b"] + x["a"] ** 3}

    moves = input_moves(f, {"a": 1.0, "b": 5.0}, {"a": 0.1, "b": 0.2})
    # Half the central difference: a: (f(1.1) - f(0.9)) / 2 = 0.3 + (1.331 - 0.729) / 2.
    assert moves["y"] == pytest.approx([0.3 + 0.301, -0.4], rel=1e-12)


def test_solver_resolution_is_the_final_grid_step() -> None:
    c = paper_defaults().cost
    step = (c.lambda_max - c.lambda_min) / 100 * (2 / 20) ** 2
    assert solver_resolution(c) == pytest.approx(step * 180 / math.pi, rel=1e-12)
