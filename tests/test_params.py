"""Parameter objects: the paper's defaults and validation at construction."""

from __future__ import annotations

import math

import pytest

from soie import AgentParams, CostParams, InputError, NoiseParams, paper_defaults


def test_paper_defaults_are_table_one_and_methods() -> None:
    p = paper_defaults()
    # Table I and the Methods, SPEC §2.
    assert p.agent.inertia_kgm2 == 0.008
    assert p.agent.coupling_stiffness_Nm_per_rad == 17.32
    assert p.agent.coupling_damping_Nms_per_rad == 0.0
    assert (p.agent.stiffness_Nm_per_rad, p.agent.damping_Nms_per_rad) == (0.0, 0.0)
    assert p.agent.rho_s == 0.01
    assert (p.noise.own_std_deg, p.noise.partner_std_deg) == (0.05, 0.05)
    assert (p.cost.q_position, p.cost.q_velocity, p.cost.effort_weight) == (1.0, 0.01, 4.02)
    assert (p.cost.horizon_s, p.cost.dt_s, p.cost.n_steps) == (20.0, 0.01, 2000)
    assert (p.cost.lambda_min, p.cost.lambda_max) == (0.0, 1.0)


def test_with_changes_named_fields_and_rejects_unknown() -> None:
    p = paper_defaults().with_(own_bias_deg=7.01, inertia_kgm2=0.01, effort_weight=2.0)
    assert (p.noise.own_bias_deg, p.agent.inertia_kgm2, p.cost.effort_weight) == (7.01, 0.01, 2.0)
    with pytest.raises(InputError, match="unknown parameter 'own_bais_deg'"):
        paper_defaults().with_(own_bais_deg=1.0)


@pytest.mark.parametrize(
    ("factory", "match"),
    [
        (lambda: NoiseParams(own_std_deg=math.nan), "own_std_deg must be finite"),
        (
            lambda: NoiseParams(partner_std_deg=-0.1),
            r"partner_std_deg must be in \[0, 180\] deg, got -0.1",
        ),
        (lambda: NoiseParams(own_bias_deg=math.inf), "own_bias_deg must be finite"),
        (lambda: NoiseParams(motor_std_Nm="x"), "motor_std_Nm must be a number"),  # type: ignore[arg-type]
        (lambda: AgentParams(inertia_kgm2=0.0), r"inertia_kgm2 must be in \[1e-05, 1000\]"),
        (lambda: AgentParams(inertia_kgm2=-1.0), r"inertia_kgm2 must be in \[1e-05"),
        (lambda: AgentParams(rho_s=-0.01), r"rho_s must be in \[0, 10\] s"),
        (lambda: CostParams(dt_s=0.03), "must divide the horizon"),
        (lambda: CostParams(dt_s=0.0), "dt_s must be > 0"),
        (lambda: CostParams(lambda_min=1.0, lambda_max=0.5), "lambda_min .* must be below"),
        (lambda: CostParams(effort_weight=-4.02), r"effort_weight must be in \[0, 1e\+12\]"),
    ],
)
def test_bad_values_say_what_to_fix(factory, match: str) -> None:
    with pytest.raises(InputError, match=match):
        factory()


def test_parameters_are_frozen() -> None:
    p = paper_defaults()
    with pytest.raises(AttributeError):
        p.noise.own_bias_deg = 3.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("cls", "field", "bad", "good"),
    [
        (NoiseParams, "own_bias_deg", 180.5, -180.0),
        (NoiseParams, "partner_bias_deg", -1e200, 180.0),
        (NoiseParams, "own_std_deg", 181.0, 180.0),
        (NoiseParams, "motor_std_Nm", 1e200, 1e3),
        (AgentParams, "inertia_kgm2", 1e-300, 1e-5),
        (AgentParams, "coupling_stiffness_Nm_per_rad", 1e300, 1e5),
        (CostParams, "lambda_max", 1e9, 100.0),
        (CostParams, "effort_weight", 1e300, 1e12),
    ],
)
def test_parameters_keep_their_physical_range(cls, field, bad, good) -> None:
    with pytest.raises(InputError, match=rf"{field} must be in \["):
        cls(**{field: bad})
    assert getattr(cls(**{field: good}), field) == good
