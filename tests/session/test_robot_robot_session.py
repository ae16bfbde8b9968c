"""``soie session run --protocol robot-robot``: the plan, kill and resume, export, analysis.

The simulated trials are the simulated experiment's (``soie robot-robot``) trial by trial:
each condition draws from its own stream (``trial_seed``), so a session's measures match the
batch's for the same seed, and a killed and resumed session is bit for bit the uninterrupted
one.
"""

from __future__ import annotations

import math
import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from soie.cli import main
from soie.data.store import SessionStore
from soie.experiments.robot_robot import run_robot_robot
from soie.session.robot_robot import analyse_robot_robot, plan_robot_robot

SEED = 5
SID = "robot-robot-R01"


def _args(store: Path, *extra: str) -> list[str]:
    return [
        "session",
        "run",
        "--protocol",
        "robot-robot",
        "--store",
        str(store),
        "--quick",
        "--hand",
        "--seed",
        str(SEED),
        *extra,
    ]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    src = str(Path(__file__).resolve().parents[2] / "src")
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    return env


def test_the_plan_is_fixed_by_the_seed_and_has_every_trial_once() -> None:
    a = plan_robot_robot(seed=3)
    assert a.planned == plan_robot_robot(seed=3).planned
    b = plan_robot_robot(seed=4)
    assert [p["trial"] for p in a.planned] != [p["trial"] for p in b.planned]
    # The paper's 192 trials: 8 x 8 bias conditions x 3 controllers, each exactly once.
    keys = {(p["bias_1_deg"], p["bias_2_deg"], p["controller"]) for p in a.planned}
    assert len(a.planned) == len(keys) == 192
    assert sorted(p["trial"] for p in a.planned) == list(range(192))
    assert [p["index"] for p in a.planned] == list(range(192))


def test_the_gains_are_the_simulated_experiments() -> None:
    """Each trial's lambdas equal those of soie robot-robot's table for that trial."""
    plan = plan_robot_robot(seed=0, quick=True)
    sim = run_robot_robot(seed=0, quick=True).trials.set_index("trial")
    for p in plan.planned:
        row = sim.loc[p["trial"]]
        assert (row["controller"], row["bias_1_deg"], row["bias_2_deg"]) == (
            p["controller"],
            p["bias_1_deg"],
            p["bias_2_deg"],
        )
        assert p["lambda_1"] == row["lambda_1"] and p["lambda_2"] == row["lambda_2"]


def test_a_resume_with_other_settings_names_each(tmp_path: Path, capsys: Any) -> None:
    store = tmp_path / "s"
    assert main([*_args(store, "--trials", "2"), "--json"]) == 0
    capsys.readouterr()
    bad = [a for a in _args(store, "--trials", "3", "--reading", "plant") if a != "--hand"]
    bad[bad.index(str(SEED))] = "6"
    assert main(bad) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err
    for part in (
        "seed: 5 -> 6",
        "hand: True -> False",
        "reading: 'paper' -> 'plant'",
        "trials: 2 -> 3",
    ):
        assert part in err, err


def _wait_lines(proc: subprocess.Popen[str], n: int, timeout_s: float) -> int:
    assert proc.stdout is not None
    got = 0
    deadline = time.monotonic() + timeout_s
    while got < n and time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stdout], [], [], 0.05)
        if not ready:
            if proc.poll() is not None:
                break
            continue
        line = proc.stdout.readline()
        if not line:
            break
        got += "recorded" in line
    return got


def _kill_and_resume(
    cmd: list[str],
    store: Path,
    kills: int,
    rng: np.random.Generator,
    first: tuple[float, float],
    sid: str = SID,
) -> list[dict[str, Any]]:
    """SIGKILL ``cmd`` at seeded moments, check the store after each, then finish it.

    The first kill falls uniform(first) s after the start; each later one after the run
    has recorded 1 to 3 trials, plus uniform(0, 0.05) s (inside a trial or its write).
    """
    points = []
    for i in range(kills):
        proc = subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=_env(), text=True
        )
        after = 0
        if i == 0:
            delay = float(rng.uniform(*first))
        else:
            after = int(rng.integers(1, 4))
            delay = float(rng.uniform(0.0, 0.05))
            _wait_lines(proc, after, 120.0)
        finished = False
        try:
            proc.wait(delay)
            finished = True
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGKILL)
            proc.wait(30)
        err = proc.communicate(timeout=30)[1]
        assert not finished or proc.returncode == 0, err
        point: dict[str, Any] = {"after": after, "delay_s": round(delay, 3), "done": finished}
        if (store / "store.sqlite").exists() and sid in SessionStore(store).sessions():
            st = SessionStore(store).status(sid).to_dict()
            # A prefix of the plan, each trial once, each file intact.
            assert st["duplicates"] == 0 and st["corrupt"] == 0, st
            assert st["next_trial"] in (st["completed_trials"], None), st
            point["completed"] = st["completed_trials"]
        points.append(point)
        if finished:
            break
    final = subprocess.run(cmd, capture_output=True, text=True, env=_env(), timeout=600)
    assert final.returncode == 0, final.stderr
    return points


def test_sigkill_and_resume_is_the_uninterrupted_session(tmp_path: Path, capsys: Any) -> None:
    ref = tmp_path / "reference"
    assert main([*_args(ref), "--json"]) == 0
    capsys.readouterr()
    store = tmp_path / "killed"
    cmd = [sys.executable, "-m", "soie", *_args(store)]
    points = _kill_and_resume(cmd, store, 3, np.random.default_rng(31), (0.5, 3.0))
    a, b = SessionStore(ref), SessionStore(store)
    st = b.status(SID)
    assert st.completed_trials == st.expected_trials == 27
    assert st.duplicates == st.corrupt == st.orphans == 0
    assert b.planned(SID) == a.planned(SID)
    pd.testing.assert_frame_equal(a.trial_table(SID), b.trial_table(SID), check_exact=True)
    for i in range(27):
        pd.testing.assert_frame_equal(a.read_trial(SID, i), b.read_trial(SID, i), check_exact=True)
    with capsys.disabled():
        print(f"\nkill points: {points}")


@pytest.mark.slow
def test_sigkill_and_resume_over_the_udp_dyad_server(tmp_path: Path) -> None:
    """Over UDP: the plan equals the in-process one and every trial is recorded once."""
    from soie.device.two_handles import SimDyadServer

    store = tmp_path / "udp"
    with SimDyadServer(hand=True, max_seconds=300) as srv:
        cmd = [sys.executable, "-m", "soie", *_args(store, "--trials", "3", "--device", srv.url)]
        _kill_and_resume(cmd, store, 2, np.random.default_rng(3), (13.0, 16.0))
    st = SessionStore(store).status(SID)
    assert st.completed_trials == st.expected_trials == 3
    assert st.duplicates == st.corrupt == st.orphans == 0
    planned = SessionStore(store).planned(SID)
    assert planned == plan_robot_robot(seed=SEED, quick=True, hand=True, trials=3).planned
    table = SessionStore(store).trial_table(SID)
    assert table["trial_index"].tolist() == [0, 1, 2]
    # One sample per ten control cycles run (a loaded machine skips deadlines: fewer cycles).
    assert (table["n_samples"] == -(-table["flag_cycles"] // 10)).all()
    assert (table["flag_cycles"] > 0).all()


def test_export_columns_and_the_analysis_match_the_simulated_experiment(
    tmp_path: Path, capsys: Any
) -> None:
    store, out = tmp_path / "s", tmp_path / "x"
    assert main([*_args(store), "--json"]) == 0
    assert (
        main(
            [
                "session",
                "export",
                "--store",
                str(store),
                "--out",
                str(out),
                "--protocol",
                "robot-robot",
                "--json",
            ]
        )
        == 0
    )
    trials = pd.read_parquet(out / "trials.parquet")
    for col in (
        "participant",
        "session_id",
        "index",
        "trial",
        "controller",
        "bias_1_deg",
        "bias_2_deg",
        "lambda_1",
        "lambda_2",
        "reading",
        "hand",
        "error_rms_deg",
        "effort_rms_Nm",
        "pearson_r",
        "snr_db",
        "delay_s",
        "flag_device_fault",
    ):
        assert col in trials, col
    samples = pd.read_parquet(out / "samples.parquet")
    assert len(samples) == 27 * 1000
    for col in ("target_deg", "angle_deg_1", "angle_deg_2", "decoded_target_deg_2"):
        assert col in samples
    assert (
        main(
            [
                "analyse",
                "--trials",
                str(out / "trials.parquet"),
                "--out",
                str(tmp_path / "a"),
                "--protocol",
                "robot-robot",
                "--json",
            ]
        )
        == 0
    )
    capsys.readouterr()
    for stem in ("fig2a_impedance_map", "fig2b_effort", "fig2c_decoded_target",
                 "fig2d_error_difference", "fig2e_prediction"):  # fmt: skip
        assert (tmp_path / "a" / f"{stem}.png").is_file(), stem
    got = analyse_robot_robot(trials)
    sim = run_robot_robot(seed=SEED, quick=True, hand=True)
    want = sim.summary
    t = sim.trials
    # Fig. 2's per-controller means against the simulated experiment's for the same seed,
    # within 3 standard errors of the difference of two means of n = 9 trials each
    # (SE = sqrt(2 s^2 / n), s the across-trial std of the simulated experiment). The
    # session draws each condition from the same stream, so the difference is in fact
    # rounding only; 3 SE is the Monte Carlo bound the comparison is entitled to.
    for name in ("error_rms_deg", "effort_rms_Nm", "pearson_r", "snr_db", "delay_s"):
        for c in ("soie", "high", "low"):
            s = float(t.loc[t["controller"] == c, name].std(ddof=1))
            se = math.sqrt(2 * s * s / 9)
            assert abs(got[name][c] - want[name][c]) <= 3 * se + 1e-12, (name, c)
            # and, since the streams are the same, rounding only: a regression that moved
            # a mean by far less than an SE would still show here (measured: <= 1e-14).
            np.testing.assert_allclose(got[name][c], want[name][c], rtol=1e-9, atol=1e-12)
    for name in ("effort_rms_Nm", "error_rms_deg"):
        for k in ("soie_vs_low", "soie_vs_high"):
            assert got["ttest"][name][k]["n"] == want["ttest"][name][k]["n"] == 9


def test_the_full_session_gives_fig2s_measures(tmp_path: Path) -> None:
    """All 192 trials on sim against soie robot-robot's batch for the same seed."""
    from soie.session.robot_robot import run_robot_robot_session

    res = run_robot_robot_session(tmp_path, seed=1, hand=True)
    assert res.status.completed_trials == 192
    got = analyse_robot_robot(SessionStore(tmp_path).trial_table(res.session_id))
    sim = run_robot_robot(seed=1, hand=True)
    t = sim.trials
    # Within 3 SE of the difference of two means of n = 64 trials each, SE = sqrt(2 s^2 / n)
    # with s the simulated experiment's across-trial std of that controller.
    for name in ("error_rms_deg", "effort_rms_Nm", "pearson_r", "snr_db", "delay_s"):
        for c in ("soie", "high", "low"):
            s = float(t.loc[t["controller"] == c, name].std(ddof=1))
            assert abs(got[name][c] - sim.summary[name][c]) <= 3 * math.sqrt(2 * s * s / 64), (
                name,
                c,
            )
    for name in ("effort_rms_Nm", "error_rms_deg"):
        for k in ("soie_vs_low", "soie_vs_high"):
            a, b = got["ttest"][name][k], sim.summary["ttest"][name][k]
            assert a["n"] == b["n"] == 64
            # The paired t statistic of the same 64 pairs (rounding only).
            assert abs(a["t"] - b["t"]) <= 1e-6 * max(1.0, abs(b["t"]))


def test_flags_of_other_protocols_are_refused(tmp_path: Path, capsys: Any) -> None:
    assert main([*_args(tmp_path), "--cohort", "6"]) == 2
    assert "--cohort goes with" in capsys.readouterr().err
    assert main([*_args(tmp_path), "--display"]) == 2
    assert "--display" in capsys.readouterr().err
