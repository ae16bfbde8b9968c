"""Tests for soie.experiments.human_robot_sim: the batched trial simulation and its set-up."""

from __future__ import annotations

import dataclasses

import pandas as pd
import pytest

from soie._errors import InputError
from soie.experiments.human_robot import HumanRobotResult, run_human_robot
from soie.experiments.human_robot_sim import HumanRobotSettings, simulate_trials
from soie.experiments.protocol import ProtocolSpec, TrialSpec


def test_results_do_not_depend_on_batching(
    short: tuple[HumanRobotSettings, ProtocolSpec], short_cohort: HumanRobotResult
) -> None:
    settings, protocol = short
    small = dataclasses.replace(settings, chunk_trials=7)
    rechunked = run_human_robot(participants=3, seed=5, settings=small, protocol=protocol)
    pd.testing.assert_frame_equal(short_cohort.trials, rechunked.trials)


def test_samples_kept_are_the_last_trial_of_each_block(short_cohort: HumanRobotResult) -> None:
    kept = short_cohort.samples[["participant", "index"]].drop_duplicates()
    tr = short_cohort.trials.merge(kept, on=["participant", "index"])
    assert (tr["phase"] == "interaction").all()
    assert (tr["trial_in_block"] == tr["trial_in_block"].max()).all()
    # 3 participants x 8 blocks, 200 samples of 100 Hz over 2 s each.
    assert len(kept) == 3 * 8 and len(short_cohort.samples) == 3 * 8 * 200


def test_settings_and_inputs_are_checked(short: tuple[HumanRobotSettings, ProtocolSpec]) -> None:
    with pytest.raises(InputError, match="hic"):
        HumanRobotSettings(hic="max")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="samples"):
        HumanRobotSettings(samples="some")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="chunk_trials"):
        HumanRobotSettings(chunk_trials=0)
    with pytest.raises(InputError, match="robot_std_deg"):
        HumanRobotSettings(robot_std_deg=-1.0)
    with pytest.raises(InputError, match="no trials"):
        simulate_trials([], [], {}, settings=short[0])


def test_a_trial_needs_its_participant_and_robot_gains(
    short: tuple[HumanRobotSettings, ProtocolSpec], short_cohort: HumanRobotResult
) -> None:
    fields = {f.name for f in dataclasses.fields(TrialSpec)}
    row = short_cohort.trials.iloc[0]
    spec = TrialSpec(**{k: row[k] for k in fields})
    with pytest.raises(InputError, match="not given"):
        simulate_trials([], [spec], {}, settings=short[0])
