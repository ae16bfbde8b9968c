"""Tests for soie.experiments.human_robot (the run, simulated participants) and human_analysis."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from soie._errors import InputError
from soie.experiments.human_analysis import analyse, condition_means, last_trials
from soie.experiments.human_robot import (
    HumanRobotResult,
    HumanRobotSettings,
    gains_dict,
    robot_gains,
    run_human_robot,
)
from soie.experiments.protocol import ProtocolSpec

MEASURES = ["human_error_deg", "effort_Nm", "robot_error_deg", "prediction_error_deg"]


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


def test_gains_dict_is_the_gains_table_by_controller_and_condition() -> None:
    g = robot_gains()
    d = gains_dict(g)
    assert set(d) == {(c, k) for c in ("SOIE", "HIC") for k in ("SN", "SS", "NS", "NN")}
    row = g[(g["controller"] == "SOIE") & (g["condition"] == "NS")].iloc[0]
    assert d[("SOIE", "NS")] == (row["stiffness_Nm_per_rad"], row["damping_Nms_per_rad"])


def test_save_writes_the_tables_and_the_summary_last(
    quick: HumanRobotResult, tmp_path: Path
) -> None:
    paths = quick.save(tmp_path)
    assert list(paths) == [
        "trials",
        "condition_means",
        "gains",
        "calibration",
        "learning_check",
        "samples",
        "summary",
    ]
    assert not list(tmp_path.glob("*.png"))  # figures only when given (soie.figures)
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


def test_same_seed_same_tables(
    short: tuple[HumanRobotSettings, ProtocolSpec], short_cohort: HumanRobotResult
) -> None:
    settings, protocol = short
    a = short_cohort
    b = run_human_robot(participants=3, seed=5, settings=settings, protocol=protocol)
    pd.testing.assert_frame_equal(a.trials, b.trials)
    pd.testing.assert_frame_equal(a.samples, b.samples)
    c = run_human_robot(participants=3, seed=6, settings=settings, protocol=protocol)
    assert not np.allclose(a.trials["human_error_deg"], c.trials["human_error_deg"])


def test_bad_arguments(short: tuple[HumanRobotSettings, ProtocolSpec]) -> None:
    with pytest.raises(InputError, match="participants"):
        run_human_robot(participants=1)
    with pytest.raises(InputError, match="make them equal"):
        run_human_robot(participants=2, settings=short[0], protocol=ProtocolSpec())
    with pytest.raises(InputError, match="hic"):
        HumanRobotSettings(hic="max")  # type: ignore[arg-type]


@pytest.mark.slow
def test_full_run_matches_reported_directions(tmp_path: Path) -> None:
    r = run_human_robot(participants=12, seed=0)
    s = r.summary
    assert s["participants"] == 12 and s["trials"] == 1080
    assert s["human_cost_difference"]["NS"] < 0 and s["human_cost_difference"]["NN"] < 0
    # Its speed is a benchmark, not a test: `soie bench --suite sim`, human_robot_12_s.
    r.save(tmp_path)
