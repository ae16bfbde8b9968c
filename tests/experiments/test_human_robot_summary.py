"""Tests for soie.experiments.human_robot_summary: summary.json and the paper's values."""

from __future__ import annotations

import pytest

from soie import paper
from soie.experiments.human_robot import HumanRobotResult
from soie.experiments.human_robot_sim import HumanRobotSettings
from soie.experiments.human_robot_summary import PAPER, summarise
from soie.experiments.protocol import ProtocolSpec

ART_TERMS = [
    "human_noise",
    "robot_noise",
    "controller",
    "human_noise:robot_noise",
    "human_noise:controller",
    "robot_noise:controller",
    "human_noise:robot_noise:controller",
]


def test_summary_keys_and_paper_values(short_cohort: HumanRobotResult) -> None:
    s = short_cohort.summary
    assert set(s["stiffness_Nm_per_rad"]) == {"SN", "SS", "NS", "NN"}
    assert set(s["robot_error_reduction_deg"]) == {"NS", "NN"}
    assert set(s["human_cost_difference"]) == {"NS", "NN"}
    assert set(s["wilcoxon"]["J_h"]) == {"SN", "SS", "NS", "NN"}
    assert [r["term"] for r in s["art_anova"]] == ART_TERMS
    assert all(set(r) == {"term", "F", "df1", "df2", "p_val"} for r in s["art_anova"])
    assert s["paper"] == PAPER
    assert s["paper"]["stiffness_Nm_per_rad"]["NS"] == 8.74
    assert s["participants"] == 3 and s["trials"] == 3 * 26
    assert s["hic_stiffness_Nm_per_rad"] == pytest.approx(s["stiffness_Nm_per_rad"]["SN"])


def test_paper_block_is_soie_paper_in_the_summary_layout() -> None:
    assert list(PAPER) == [
        "stiffness_Nm_per_rad",
        "hic_stiffness_Nm_per_rad",
        "robot_error_reduction_deg",
        "robot_error_reduction_p",
        "human_cost_p",
        "human_cost",
        "sharp_robot",
        "NS_effort",
        "participants",
    ]
    assert PAPER["stiffness_Nm_per_rad"] == paper.values("human_robot.soie_stiffness_Nm_per_rad")
    assert PAPER["human_cost_p"] == {"NS": 0.024, "NN": 0.019}
    assert PAPER["participants"] == 12
    assert PAPER["human_cost"] == paper.statement("human_robot.human_cost")


def test_summarise_is_what_the_run_wrote(
    short: tuple[HumanRobotSettings, ProtocolSpec], short_cohort: HumanRobotResult
) -> None:
    r = short_cohort
    again = summarise(
        r.trials,
        r.gains,
        r.analysis,
        r.calibration,
        participants=3,
        seed=5,
        quick=False,
        settings=short[0],
    )
    assert again == {k: v for k, v in r.summary.items() if k != "wall_time_s"}
