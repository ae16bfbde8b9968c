"""Tests of the simulated robot-robot experiment (quick grid; the full run is marked slow)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from soie import paper
from soie._errors import InputError
from soie.cli import sim_commands
from soie.equilibrium import fixed_points
from soie.experiments import run_robot_robot
from soie.experiments.robot_robot import FULL_BIASES_DEG, PAPER_VALUES, RobotRobotResult
from soie.impedance_map import impedance_map
from soie.params import paper_defaults
from soie.readings import DEFAULT_MOTOR_STD_NM, dyad_of


@pytest.fixture(scope="module")
def quick() -> RobotRobotResult:
    return run_robot_robot(seed=0, quick=True)


@pytest.fixture(scope="module")
def quick_bare() -> RobotRobotResult:
    """The setup without a disturbance: no hand, no motor noise (the earlier default)."""
    return run_robot_robot(seed=0, quick=True, hand=False, motor_std_Nm=0.0)


def test_quick_grid_and_columns(quick: RobotRobotResult) -> None:
    t = quick.trials
    assert len(t) == 27
    assert set(t["controller"]) == {"soie", "high", "low"}
    assert sorted(set(t["bias_1_deg"])) == [0.0, 3.0, 7.0]
    for col in (
        "error_rms_deg",
        "effort_rms_Nm",
        "pearson_r",
        "snr_db",
        "delay_s",
        "prediction_rms_deg",
        "torque_abs_r",
        "lambda_1",
        "lambda_2",
    ):
        assert t[col].notna().all(), col
    # Gains: SOIE from the map for (own, partner), constant high / low its max / min.
    m = quick.impedance_map
    soie = t[t["controller"] == "soie"]
    np.testing.assert_allclose(soie["lambda_1"], m.lookup(soie["bias_1_deg"], soie["bias_2_deg"]))
    np.testing.assert_allclose(soie["lambda_2"], m.lookup(soie["bias_2_deg"], soie["bias_1_deg"]))
    assert (t.loc[t["controller"] == "high", ["lambda_1", "lambda_2"]] == m.lambda_max).all().all()
    assert (t.loc[t["controller"] == "low", ["lambda_1", "lambda_2"]] == m.lambda_min).all().all()
    # Long-format time series: 2 robots x 1000 samples (100 Hz, 10 s) per trial.
    assert len(quick.timeseries) == 27 * 2 * 1000
    assert (t["saturated_steps"] == 0).all() and (t["watchdog_trips"] == 0).all()


def test_summary_keys(quick: RobotRobotResult) -> None:
    s = quick.summary
    assert s["trials"] == 27
    for name in ("pearson_r", "snr_db", "delay_s", "effort_rms_Nm", "error_rms_deg"):
        assert set(s[name]) == {"soie", "high", "low"}
    assert set(s["ttest"]) == {"effort_rms_Nm", "error_rms_deg"}
    assert set(s["ttest"]["effort_rms_Nm"]) == {"soie_vs_low", "soie_vs_high"}
    assert set(s["error_diff_vs_noise_diff_r"]) == {"low", "high"}
    assert s["paper"] == PAPER_VALUES
    assert s["paper"]["pearson_r"] == paper.values("robot_robot.pearson_r")
    assert s["paper"]["ttest"] == paper.statement("robot_robot.ttest")


def test_measures_directions(quick_bare: RobotRobotResult) -> None:
    s = quick_bare.summary
    # Physically guaranteed by the gains: the spring stretches less the softer the robots.
    assert s["effort_rms_Nm"]["low"] < s["effort_rms_Nm"]["soie"] < s["effort_rms_Nm"]["high"]
    # SOIE gives the less noisy robot the stiffer gain, so the pair sits nearer the better
    # estimate: lower summed error than both constants. Checked robust over seeds 0-5
    # (4.35 vs 6.67 / 6.79 deg, the noise being 0.05 deg).
    e = s["error_rms_deg"]
    assert e["soie"] < e["low"] and e["soie"] < e["high"]
    # Error difference grows with the noise difference (r 0.955-0.958 on seeds 0-5).
    assert s["error_diff_vs_noise_diff_r"]["low"] > 0.9
    assert s["error_diff_vs_noise_diff_r"]["high"] > 0.9
    # The SPEC §4 caveat: the decoded target eta~ + tau/K contains the target itself, so
    # with 0.05 deg noise its correlation is ~1 and its delay ~0 for every controller.
    for k in ("soie", "high", "low"):
        assert s["pearson_r"][k] > 0.99
        assert abs(s["delay_s"][k]) < 0.01


def test_same_seed_same_table_other_seed_differs() -> None:
    a = run_robot_robot(seed=3, biases_deg=[0.0, 7.0])
    b = run_robot_robot(seed=3, biases_deg=[0.0, 7.0])
    pd.testing.assert_frame_equal(a.trials, b.trials)
    c = run_robot_robot(seed=4, biases_deg=[0.0, 7.0])
    assert not np.array_equal(a.trials["snr_db"], c.trials["snr_db"])


def test_trial_does_not_depend_on_the_batch() -> None:
    small = run_robot_robot(seed=1, biases_deg=[7.0], controllers=["soie"]).trials
    big = run_robot_robot(seed=1, biases_deg=[0.0, 7.0]).trials
    row = big[
        (big["bias_1_deg"] == 7.0) & (big["bias_2_deg"] == 7.0) & (big["controller"] == "soie")
    ]
    cols = [c for c in small.columns if c != "trial"]
    pd.testing.assert_frame_equal(
        small[cols].reset_index(drop=True), row[cols].reset_index(drop=True)
    )


def test_cli_writes_outputs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command")
    sim_commands.register(sub)
    args = parser.parse_args(
        ["robot-robot", "--out", str(tmp_path / "rr"), "--quick", "--seed", "2"]
    )
    assert args.handler(args) == 0
    out = tmp_path / "rr"
    for name in (
        "trials.parquet",
        "timeseries.parquet",
        "summary.json",
        "fig2a_impedance_map.png",
        "fig2b_effort.png",
        "fig2c_decoded_target.png",
        "fig2d_error_difference.png",
        "fig2e_prediction.png",
    ):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["trials"] == 27
    assert summary["settings"]["seed"] == 2
    assert len(pd.read_parquet(out / "trials.parquet")) == 27
    assert "27 trials" in capsys.readouterr().out


def test_bad_input() -> None:
    with pytest.raises(InputError, match="seed"):
        run_robot_robot(seed=-1)
    with pytest.raises(InputError, match="biases_deg"):
        run_robot_robot(biases_deg=[])
    with pytest.raises(InputError, match="controller kind"):
        run_robot_robot(quick=True, controllers=["stiff"])


@pytest.mark.slow
def test_full_run_has_every_condition_once_per_controller() -> None:
    # Its speed (<= 10 s) is a benchmark: `soie bench --suite sim`, robot_robot_192_s.
    r = run_robot_robot(seed=0)
    assert r.summary["trials"] == 192
    counts = r.trials.groupby(["controller", "bias_1_deg", "bias_2_deg"]).size()
    assert len(counts) == 192 and (counts == 1).all()
    eff = r.summary["effort_rms_Nm"]
    assert eff["low"] < eff["soie"] < eff["high"]


def test_summary_names_the_reading_the_hand_and_the_motor_noise(quick: RobotRobotResult) -> None:
    s = quick.summary
    assert s["reading"] == "paper" and s["hand"] is True
    assert s["motor_std_Nm"] == DEFAULT_MOTOR_STD_NM
    assert s["settings"]["hands"] == [False, True] and s["settings"]["hand_handle"] == 2
    assert "paper reading's impedance map" in s["constant_low_high"]
    assert "constant_low_high" in s["definitions"]
    # The map's model is given the plant's motor noise.
    m = quick.impedance_map
    assert m.params is not None and m.params.noise.motor_std_Nm == DEFAULT_MOTOR_STD_NM


def test_without_a_disturbance_the_map_is_the_papers(quick_bare: RobotRobotResult) -> None:
    full = np.asarray(FULL_BIASES_DEG)
    np.testing.assert_array_equal(
        quick_bare.impedance_map.lambda_, impedance_map(full, full).lambda_
    )
    assert quick_bare.summary["settings"]["hands"] == [False, False]
    assert quick_bare.summary["motor_std_Nm"] == 0.0


def test_the_disturbance_changes_the_trials_not_their_streams(
    quick: RobotRobotResult, quick_bare: RobotRobotResult
) -> None:
    # Same t0 (same streams: the motor noise is drawn after the sensing noise) ...
    np.testing.assert_array_equal(quick.trials["t0_s"], quick_bare.trials["t0_s"])
    # ... different errors.
    assert not np.allclose(quick.trials["error_rms_deg_2"], quick_bare.trials["error_rms_deg_2"])


def test_constant_low_and_high_are_the_same_readings_extremes() -> None:
    r = run_robot_robot(seed=0, biases_deg=[0.0, 7.0], reading="plant")
    m = r.impedance_map
    assert m.reading == "plant" and r.summary["reading"] == "plant"
    t = r.trials
    assert (t.loc[t["controller"] == "high", ["lambda_1", "lambda_2"]] == m.lambda_max).all().all()
    assert (t.loc[t["controller"] == "low", ["lambda_1", "lambda_2"]] == m.lambda_min).all().all()
    assert f"{m.lambda_max:.6g}" in r.summary["constant_low_high"]
    with pytest.raises(InputError, match="reading"):
        run_robot_robot(biases_deg=[0.0], impedance_map=m, reading="paper")
    with pytest.raises(InputError, match="motor_std_Nm"):
        run_robot_robot(biases_deg=[0.0], motor_std_Nm=-1.0)
    with pytest.raises(InputError, match="reading"):
        run_robot_robot(biases_deg=[0.0], reading="plants")


def test_dyad_reading_gains_come_from_the_fixed_points() -> None:
    r = run_robot_robot(seed=0, biases_deg=[1.0, 6.0], reading="dyad", controllers=["soie"])
    m = r.impedance_map
    assert m.reading == "dyad"
    params = paper_defaults().with_(motor_std_Nm=DEFAULT_MOTOR_STD_NM)
    fp = fixed_points(dyad_of(params), [1.0], [6.0])
    row = r.trials[(r.trials["bias_1_deg"] == 1.0) & (r.trials["bias_2_deg"] == 6.0)]
    assert row["lambda_1"].item() == pytest.approx(fp.lam[0, 0], abs=1e-6)
    assert row["lambda_2"].item() == pytest.approx(fp.lam[0, 1], abs=1e-6)


def test_cli_takes_reading_hand_and_motor_noise(tmp_path: Path) -> None:
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command")
    sim_commands.register(sub)
    out = tmp_path / "rr"
    argv = ["robot-robot", "--out", str(out), "--quick", "--reading", "plant", "--no-hand"]
    args = parser.parse_args([*argv, "--motor-std", "0.1"])
    assert args.handler(args) == 0
    s = json.loads((out / "summary.json").read_text())
    assert (s["reading"], s["hand"], s["motor_std_Nm"]) == ("plant", False, 0.1)
    args = parser.parse_args(["robot-robot", "--out", str(out)])
    assert (args.reading, args.hand, args.motor_std) == ("paper", True, DEFAULT_MOTOR_STD_NM)
