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


def test_trials_one_call_at_a_time_learn_as_a_block_does(
    short: tuple[HumanRobotSettings, ProtocolSpec], short_cohort: HumanRobotResult
) -> None:
    # A session simulates one trial per call; with `felt` carried between the calls, each
    # trial's haptic estimate (and so its lambda) is the block's running mean, as in one call.
    from soie.experiments.protocol import CalibrationResult
    from soie.sim.population import draw_humans

    settings, _ = short
    fields = {f.name for f in dataclasses.fields(TrialSpec)}
    tr = short_cohort.trials
    block = tr[(tr["participant"] == 0) & (tr["block"] == 0)].sort_values("trial_in_block")
    specs = [TrialSpec(**{k: r[k] for k in fields}) for r in block.to_dict(orient="records")]
    human = draw_humans(3, seed=5)[0]
    # The calibration only maps EMG to effort, which is not compared here.
    cal = {0: CalibrationResult(flexor=human.flexor, extensor=human.extensor, duration_s=0.0)}
    felt: dict[tuple[int, int], list[tuple[float, float, float]]] = {}
    got = [
        simulate_trials({0: human}, [s], cal, settings=settings, felt=felt).trials.iloc[0]
        for s in specs
    ]
    for g, (_, want) in zip(got, block.iterrows(), strict=True):
        for col in ("haptic_std_estimate_deg", "human_lambda_star", "cocontraction_Nm"):
            assert g[col] == pytest.approx(want[col], rel=1e-8), col
    assert len(felt[(0, 0)]) == len(specs)
    # Without it every trial starts from the prior: the estimates are not the block's.
    alone = simulate_trials({0: human}, [specs[-1]], cal, settings=settings).trials.iloc[0]
    assert alone["haptic_std_estimate_deg"] != pytest.approx(
        block.iloc[-1]["haptic_std_estimate_deg"], rel=1e-3
    )


def test_a_participants_bits_do_not_depend_on_how_many_run_beside_it(
    short: tuple[HumanRobotSettings, ProtocolSpec],
) -> None:
    # Participant 3 of a 12-participant cohort, simulated alone and beside the 11 others in
    # one batch (trial j of every block together): each learns from its own trials and draws
    # from its own seeded streams, and the 1 kHz loop runs each trial on its own scalars,
    # so its rows (trials and samples) are the same bits.
    from soie.experiments.human_robot import gains_dict, robot_gains
    from soie.experiments.participant import SimulatedParticipant
    from soie.experiments.protocol import cohort_schedule, run_session, trial_specs
    from soie.sim.population import draw_humans

    settings, protocol = short
    humans = draw_humans(12, seed=3)
    schedule = cohort_schedule(12, seed=3, spec=protocol)
    gd = gains_dict(robot_gains(settings))
    specs, cals = [], {}
    for h in humans:
        mine = trial_specs(schedule, gd, participant=h.participant)
        session = run_session(SimulatedParticipant(h, settings), mine, spec=protocol, execute=False)
        cals[h.participant] = session.calibration
        specs.extend(mine)
    together = simulate_trials(humans, specs, cals, settings=settings)
    me = humans[3].participant
    alone = simulate_trials(
        [humans[3]], [t for t in specs if t.participant == me], {me: cals[me]}, settings=settings
    )

    def rows(df: pd.DataFrame) -> pd.DataFrame:
        return df[df["participant"] == me].reset_index(drop=True)

    assert len(rows(together.trials)) == len(alone.trials) > 0
    pd.testing.assert_frame_equal(rows(together.trials), alone.trials, check_exact=True)
    pd.testing.assert_frame_equal(rows(together.samples), alone.samples, check_exact=True)
