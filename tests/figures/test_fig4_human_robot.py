"""Smoke tests of soie.figures.fig4_human_robot: Fig. 4 and S1 drawn from a human-robot run."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from soie.experiments.human_robot import HumanRobotResult, run_human_robot
from soie.experiments.human_robot_sim import HumanRobotSettings
from soie.experiments.protocol import ProtocolSpec
from soie.figures.fig4_human_robot import NOT_FROM_TRIALS, figures, trial_figures
from soie.sim.target import HUMAN_ROBOT_TARGET

STEMS = [
    "fig4A_error_effort",
    "fig4B_human_cost",
    "fig4C_robot_error",
    "fig4D_prediction",
    "figS1_learning",
]
#: 2 s trials, 2 solo + 8 x 3 interaction trials.
SHORT = HumanRobotSettings(target=dataclasses.replace(HUMAN_ROBOT_TARGET, duration_s=2.0))
SHORT_PROTOCOL = ProtocolSpec(n_solo=2, trials_per_block=3, trial_s=2.0)


@pytest.fixture(scope="module")
def result() -> HumanRobotResult:
    return run_human_robot(participants=3, seed=5, settings=SHORT, protocol=SHORT_PROTOCOL)


def test_figures_and_save(result: HumanRobotResult, tmp_path: Path) -> None:
    figs = figures(result)
    assert list(figs) == STEMS
    assert len(figs["fig4A_error_effort"].axes) == 4  # one per condition
    assert len(figs["figS1_learning"].axes) == 4  # error and cocontraction x SOIE and HIC
    paths = result.save(tmp_path, figures=figs)
    for stem in STEMS:
        assert paths[stem].stat().st_size > 1000
    assert list(paths)[-1] == "summary"


def test_prediction_panel_says_when_no_samples_were_kept(result: HumanRobotResult) -> None:
    bare = dataclasses.replace(result, samples=result.samples.iloc[:0])
    fig = figures(bare)["fig4D_prediction"]
    assert "no samples kept" in fig.axes[0].texts[0].get_text()


def test_trial_figures_draw_what_a_trial_table_holds(result: HumanRobotResult) -> None:
    figs = trial_figures(result.trials, result.analysis)
    assert list(figs) == [s for s in STEMS if s not in NOT_FROM_TRIALS]
    assert set(NOT_FROM_TRIALS) <= set(STEMS)
    title = figs["fig4A_error_effort"].texts[0].get_text()
    assert "3 participants" in title and "SIMULATED" not in title
    assert len(figs["figS1_learning"].axes) == 4
    # without EMG co-contraction, S1 shows the error row only
    bare = result.trials.drop(columns=["emg_cocontraction_Nm"])
    s1 = trial_figures(bare, result.analysis)["figS1_learning"]
    assert len(s1.axes) == 2
    assert "error over trials" in s1.texts[0].get_text()
