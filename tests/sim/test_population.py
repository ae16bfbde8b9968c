"""Tests for soie.sim.population: drawing participants, their variation and seed streams."""

from __future__ import annotations

import pytest

from soie._errors import InputError
from soie.sim.population import HumanPopulation, draw_humans


def test_participants_do_not_depend_on_cohort_size() -> None:
    a = draw_humans(3, seed=9)
    b = draw_humans(7, seed=9)
    assert a[2] == b[2]
    assert a[0] != a[1]
    assert draw_humans(2, seed=9) == draw_humans(2, seed=9)


def test_no_spread_gives_typical_participant() -> None:
    pop = HumanPopulation(
        effort_weight_spread=0.0,
        bias_spread=0.0,
        relaxed_spread=0.0,
        gain_spread=0.0,
        motor_noise_spread=0.0,
        lag_spread=0.0,
        learning_spread=0.0,
        emg_spread=0.0,
    )
    h = draw_humans(2, seed=0, population=pop)
    assert h[0].hyper == pop.hyper
    assert h[0].wrist == pop.wrist
    assert h[0].flexor.a == pytest.approx(20.0)


def test_population_checks_its_numbers() -> None:
    with pytest.raises(InputError, match="emg_gain_Nm_per_mV must be > 0"):
        HumanPopulation(emg_gain_Nm_per_mV=0.0)
    with pytest.raises(InputError, match="bias_spread must be >= 0"):
        HumanPopulation(bias_spread=-0.1)
    with pytest.raises(InputError, match="break_probability"):
        HumanPopulation(break_probability=1.5)
    with pytest.raises(InputError, match="number of participants"):
        draw_humans(-1)
