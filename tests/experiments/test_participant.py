"""Tests for soie.experiments.participant: the simulated participant behind the protocol."""

from __future__ import annotations

import pandas as pd
import pytest

from soie._errors import InputError
from soie.experiments.human_robot import HumanRobotResult, gains_dict, robot_gains
from soie.experiments.human_robot_sim import HumanRobotSettings
from soie.experiments.participant import SimulatedParticipant
from soie.experiments.protocol import (
    Participant,
    ProtocolSpec,
    cohort_schedule,
    run_session,
    trial_specs,
)
from soie.sim.population import draw_humans


def test_one_participant_alone_gives_its_cohort_trials(
    short: tuple[HumanRobotSettings, ProtocolSpec], short_cohort: HumanRobotResult
) -> None:
    # One participant run alone through the device interface, trials executed by it.
    settings, protocol = short
    h = draw_humans(3, seed=5)[1]
    dev = SimulatedParticipant(h, settings)
    assert isinstance(dev, Participant)
    specs = trial_specs(
        cohort_schedule(3, seed=5, spec=protocol),
        gains_dict(robot_gains(settings)),
        participant=1,
    )
    alone = run_session(dev, specs, spec=protocol).trials
    assert alone is not None
    cohort = short_cohort.trials
    want = cohort[cohort["participant"] == 1].reset_index(drop=True)
    cols = ["index", "t0_s", "human_error_deg", "robot_error_deg", "effort_Nm", "start_s"]
    pd.testing.assert_frame_equal(alone[cols].reset_index(drop=True), want[cols])
    assert len(dev.scores) == len(specs)


def test_trials_need_a_calibration_and_the_gate_a_probability(
    short: tuple[HumanRobotSettings, ProtocolSpec],
) -> None:
    h = draw_humans(2, seed=0)[0]
    with pytest.raises(InputError, match="countdown_failure"):
        SimulatedParticipant(h, short[0], countdown_failure=1.0)
    with pytest.raises(InputError, match="calibrate the participant"):
        SimulatedParticipant(h, short[0]).run_trials([])
