"""Tests for soie.experiments.human_robot and human_analysis (simulated participants)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from soie._errors import InputError
from soie.experiments.human_analysis import analyse, condition_means, last_trials
from soie.experiments.human_robot import (
    PAPER,
    HumanRobotResult,
    HumanRobotSettings,
    SimulatedParticipant,
    robot_gains,
    run_human_robot,
)
from soie.experiments.protocol import Participant, ProtocolSpec, run_session
from soie.sim.population import draw_humans
from soie.sim.target import HUMAN_ROBOT_TARGET

ART_TERMS = [
    "human_noise",
    "robot_noise",
    "controller",
    "human_noise:robot_noise",
    "human_noise:controller",
    "robot_noise:controller",
    "human_noise:robot_noise:controller",
]
MEASURES = ["human_error_deg", "effort_Nm", "robot_error_deg", "prediction_error_deg"]

#: A short protocol for the determinism checks: 2 s trials, 2 solo + 8 x 3 trials.
SHORT = HumanRobotSettings(target=dataclasses.replace(HUMAN_ROBOT_TARGET, duration_s=2.0))
SHORT_PROTOCOL = ProtocolSpec(n_solo=2, trials_per_block=3, trial_s=2.0)


@pytest.fixture(scope="module")
def quick() -> HumanRobotResult:
    # The --quick run: 4 participants, the full protocol (90 trials of 20 s each).
    return run_human_robot(participants=12, seed=3, quick=True)


def test_robot_gains_are_the_soie_reference_values() -> None:
    g = robot_gains().set_index(["controller", "condition"])["stiffness_Nm_per_rad"]
    # SPEC §2 reference values of an independent implementation (4 significant digits).
    for cond, want in {"SN": 30.79, "SS": 23.96, "NS": 6.30, "NN": 8.95}.items():
        assert g[("SOIE", cond)] == pytest.approx(want, abs=0.006)
        # HIC is SN's SOIE stiffness in every condition (the paper's 40.93 Nm/rad).
        assert g[("HIC", cond)] == pytest.approx(g[("SOIE", "SN")])
    high = robot_gains(HumanRobotSettings(hic="map_max")).set_index(["controller", "condition"])
    # The map's maximum (own bias 0, partner bias 7 deg) is stiffer than SN's.
    assert high.loc[("HIC", "SN"), "stiffness_Nm_per_rad"] > g[("SOIE", "SN")]


def test_quick_run_has_the_protocol_counts(quick: HumanRobotResult) -> None:
    tr = quick.trials
    assert tr["participant"].nunique() == 4
    assert len(tr) == 4 * 90
    assert (tr.groupby("participant")["phase"].apply(lambda s: (s == "solo").sum()) == 10).all()
    assert set(tr["human_noise"]) == {"S", "N"} and set(tr["robot_noise"]) == {"S", "N"}
    for col in MEASURES:
        it = tr[tr["phase"] == "interaction"]
        assert np.all(np.isfinite(it[col])) and np.all(it[col] > 0)
    assert (tr["watchdog_trips"] == 0).all()


def test_start_gate_and_rest_between_trials(quick: HumanRobotResult) -> None:
    for _, s in quick.trials.groupby("participant"):
        s = s.sort_values("index")
        gaps = s["start_s"].to_numpy()[1:] - s["stop_s"].to_numpy()[:-1]
        # At least the 5 s rest, the wait for the cursor and the 3 s countdown.
        assert np.all(gaps >= 8.0 + s["centre_wait_s"].to_numpy()[1:] - 1e-9)


def test_summary_keys_and_paper_values(quick: HumanRobotResult, tmp_path: Path) -> None:
    s = quick.summary
    assert set(s["stiffness_Nm_per_rad"]) == {"SN", "SS", "NS", "NN"}
    assert set(s["robot_error_reduction_deg"]) == {"NS", "NN"}
    assert set(s["human_cost_difference"]) == {"NS", "NN"}
    assert set(s["wilcoxon"]["J_h"]) == {"SN", "SS", "NS", "NN"}
    assert [r["term"] for r in s["art_anova"]] == ART_TERMS
    assert all(set(r) == {"term", "F", "df1", "df2", "p_val"} for r in s["art_anova"])
    assert s["paper"] == PAPER
    assert s["paper"]["stiffness_Nm_per_rad"]["NS"] == 8.74
    paths = quick.save(tmp_path)
    for stem in (
        "fig4A_error_effort",
        "fig4B_human_cost",
        "fig4C_robot_error",
        "fig4D_prediction",
        "figS1_learning",
    ):
        assert paths[stem].stat().st_size > 1000
    back = pd.read_parquet(paths["trials"])
    assert len(back) == len(quick.trials)
    assert json.loads(paths["summary"].read_text())["participants"] == 4


def test_soie_lowers_the_robot_error_with_a_noisy_robot(quick: HumanRobotResult) -> None:
    # A physical consequence of the lower SOIE stiffness with a 7.01 deg bias: the robot is
    # pulled further towards the human (about 2 deg in NS with 12 participants).
    red = quick.summary["robot_error_reduction_deg"]
    assert red["NS"] > 0.5 and red["NN"] > 0.5


def test_analysis_uses_the_last_four_trials(quick: HumanRobotResult) -> None:
    lt = last_trials(quick.trials)
    assert (lt.groupby(["participant", "controller", "condition"]).size() == 4).all()
    assert set(lt["trial_in_block"]) == {6, 7, 8, 9}
    m = condition_means(quick.trials)
    assert len(m) == 4 * 8
    for col in ("human_error_deg_n", "effort_Nm_n"):
        g = m.groupby("participant")[col]
        np.testing.assert_allclose(g.min(), 0.0)
        np.testing.assert_allclose(g.max(), 1.0)
    np.testing.assert_allclose(m["J_h"], 0.7 * m["human_error_deg_n"] + 0.3 * m["effort_Nm_n"])
    assert set(quick.analysis.learning["measure"]) == {"human_error_deg", "effort_Nm"}
    with pytest.raises(InputError, match="lacks column"):
        analyse(quick.trials.drop(columns=["effort_Nm"]))


def test_same_seed_same_tables() -> None:
    a = run_human_robot(participants=3, seed=5, settings=SHORT, protocol=SHORT_PROTOCOL)
    b = run_human_robot(participants=3, seed=5, settings=SHORT, protocol=SHORT_PROTOCOL)
    pd.testing.assert_frame_equal(a.trials, b.trials)
    pd.testing.assert_frame_equal(a.samples, b.samples)
    c = run_human_robot(participants=3, seed=6, settings=SHORT, protocol=SHORT_PROTOCOL)
    assert not np.allclose(a.trials["human_error_deg"], c.trials["human_error_deg"])


def test_results_do_not_depend_on_batching() -> None:
    cohort = run_human_robot(participants=3, seed=5, settings=SHORT, protocol=SHORT_PROTOCOL)
    small = dataclasses.replace(SHORT, chunk_trials=7)
    rechunked = run_human_robot(participants=3, seed=5, settings=small, protocol=SHORT_PROTOCOL)
    pd.testing.assert_frame_equal(cohort.trials, rechunked.trials)
    # One participant run alone through the device interface, trials executed by it.
    from soie.experiments.human_robot import _gains_dict
    from soie.experiments.protocol import cohort_schedule, trial_specs

    h = draw_humans(3, seed=5)[1]
    dev = SimulatedParticipant(h, SHORT)
    assert isinstance(dev, Participant)
    specs = trial_specs(
        cohort_schedule(3, seed=5, spec=SHORT_PROTOCOL),
        _gains_dict(robot_gains(SHORT)),
        participant=1,
    )
    alone = run_session(dev, specs, spec=SHORT_PROTOCOL).trials
    assert alone is not None
    want = cohort.trials[cohort.trials["participant"] == 1].reset_index(drop=True)
    cols = ["index", "t0_s", "human_error_deg", "robot_error_deg", "effort_Nm", "start_s"]
    pd.testing.assert_frame_equal(alone[cols].reset_index(drop=True), want[cols])
    assert len(dev.scores) == len(specs)


def test_bad_arguments() -> None:
    with pytest.raises(InputError, match="participants"):
        run_human_robot(participants=1)
    with pytest.raises(InputError, match="make them equal"):
        run_human_robot(participants=2, settings=SHORT, protocol=ProtocolSpec())
    with pytest.raises(InputError, match="hic"):
        HumanRobotSettings(hic="max")  # type: ignore[arg-type]


@pytest.mark.slow
def test_full_run_matches_reported_directions(tmp_path: Path) -> None:
    r = run_human_robot(participants=12, seed=0)
    s = r.summary
    assert s["participants"] == 12 and s["trials"] == 1080
    assert s["human_cost_difference"]["NS"] < 0 and s["human_cost_difference"]["NN"] < 0
    assert s["wall_time_s"] < 60
    r.save(tmp_path)
