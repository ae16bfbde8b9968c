"""``soie session run --protocol human-human``: a pair's plan, kill and resume, export, analysis.

On ``sim`` each trial is the simulated experiment's trial of that pair (P01 and P02 are
pair 0 of ``simulate_human_human``), drawn from the participants' own streams, with the
block's learning replayed from the recorded trials: a killed and resumed session is bit
for bit the uninterrupted one.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from soie.cli import main
from soie.data.store import SessionStore
from soie.experiments.human_human_dyad import BLOCKS, DyadSettings, simulate_human_human
from soie.fit.human_data import validate_human_data
from soie.session.human_human import plan_human_human
from soie.session.human_human_tables import analyse_human_human, participant_trials

SEED = 2
SID = "human-human-P01-P02"


def _args(store: Path, *extra: str) -> list[str]:
    return [
        "session",
        "run",
        "--protocol",
        "human-human",
        "--participant",
        "P01",
        "--partner",
        "P02",
        "--store",
        str(store),
        "--seed",
        str(SEED),
        *extra,
    ]


def test_the_plan_is_four_blocks_of_ten_in_a_seeded_order() -> None:
    a = plan_human_human("P01", "P02", seed=3)
    assert a.planned == plan_human_human("P01", "P02", seed=3).planned
    assert len(a.planned) == 40
    order = [a.planned[10 * k]["block"] for k in range(4)]
    assert sorted(order) == sorted(BLOCKS)
    for k, block in enumerate(order):
        rows = a.planned[10 * k : 10 * k + 10]
        assert [r["trial_in_block"] for r in rows] == list(range(10))
        # self-partner conditions: in block SN partner 0 is in SN and partner 1 in NS
        assert all(r["condition_1"] == block and r["condition_2"] == block[::-1] for r in rows)
    orders = {
        tuple(plan_human_human("P01", "P02", seed=s).planned[10 * k]["block"] for k in range(4))
        for s in range(6)
    }
    assert len(orders) > 1  # the seed sets the order


def test_the_cli_refuses_a_missing_partner_and_other_settings(tmp_path: Path, capsys: Any) -> None:
    store = tmp_path / "s"
    assert main([a for a in _args(store) if a not in ("--partner", "P02")]) == 2
    assert "--partner" in capsys.readouterr().err
    # Four trials end to end on the simulated device, both calibrations first.
    assert main([*_args(store, "--trials", "4"), "--json"]) == 0
    st = SessionStore(store)
    assert st.status(SID).completed_trials == 4
    assert [c["reason"] for c in st.calibrations(SID)] == ["first P01", "first P02"]
    capsys.readouterr()
    assert main(_args(store, "--trials", "5")) == 2
    err = capsys.readouterr().err
    assert "trials: 4 -> 5" in err and "\n" not in err.strip()


def test_sigkill_and_resume_is_the_uninterrupted_session(tmp_path: Path, capsys: Any) -> None:
    from test_robot_robot_session import _kill_and_resume

    ref = tmp_path / "reference"
    assert main([*_args(ref, "--trials", "12"), "--json"]) == 0
    capsys.readouterr()
    store = tmp_path / "killed"
    cmd = [sys.executable, "-m", "soie", *_args(store, "--trials", "12")]
    points = _kill_and_resume(cmd, store, 3, np.random.default_rng(5), (0.5, 3.0), sid=SID)
    a, b = SessionStore(ref), SessionStore(store)
    st = b.status(SID)
    assert st.completed_trials == st.expected_trials == 12
    assert st.duplicates == st.corrupt == st.orphans == 0
    assert b.planned(SID) == a.planned(SID)
    pd.testing.assert_frame_equal(a.trial_table(SID), b.trial_table(SID), check_exact=True)
    for i in range(12):
        pd.testing.assert_frame_equal(a.read_trial(SID, i), b.read_trial(SID, i), check_exact=True)
    assert len(b.calibrations(SID)) == 2  # made once each, kept over the kills
    with capsys.disabled():
        print(f"\nkill points: {points}")


@pytest.mark.slow
def test_sigkill_and_resume_over_the_udp_dyad_server(tmp_path: Path) -> None:
    from test_robot_robot_session import _kill_and_resume

    from soie.device.two_handles import SimDyadServer
    from soie.sim.target import HUMAN_ROBOT_TARGET

    store = tmp_path / "udp"
    with SimDyadServer(target=HUMAN_ROBOT_TARGET, max_seconds=300) as srv:
        cmd = [sys.executable, "-m", "soie", *_args(store, "--trials", "2", "--device", srv.url)]
        _kill_and_resume(cmd, store, 2, np.random.default_rng(4), (23.0, 26.0), sid=SID)
    st = SessionStore(store).status(SID)
    assert st.completed_trials == st.expected_trials == 2
    assert st.duplicates == st.corrupt == st.orphans == 0
    planned = SessionStore(store).planned(SID)
    assert planned == plan_human_human("P01", "P02", seed=SEED, trials=2).planned
    table = SessionStore(store).trial_table(SID)
    assert table["trial_index"].tolist() == [0, 1]
    assert (table["n_samples"] == -(-table["flag_cycles"] // 10)).all()


def test_export_and_analysis_are_the_simulated_experiments(tmp_path: Path, capsys: Any) -> None:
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
                "human-human",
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
        "block",
        "trial_in_block",
        "participant_1",
        "participant_2",
        "condition_1",
        "condition_2",
        "error_deg_1",
        "error_deg_2",
        "cocontraction_Nm_1",
        "cocontraction_Nm_2",
        "calibration_version_1",
        "calibration_version_2",
        "flag_device_fault",
    ):
        assert col in trials, col
    samples = pd.read_parquet(out / "samples.parquet")
    assert len(samples) == 40 * 2000
    for col in ("target_deg", "angle_deg_1", "angle_deg_2", "interaction_torque_Nm_2"):
        assert col in samples
    data = validate_human_data(pd.read_csv(out / "human_data.csv"), where="human_data.csv")
    assert data["condition"].tolist() == list(BLOCKS) and (data["n"] == 2).all()
    assert (
        main(
            [
                "analyse",
                "--trials",
                str(out / "trials.parquet"),
                "--out",
                str(tmp_path / "a"),
                "--protocol",
                "human-human",
                "--json",
            ]
        )
        == 0
    )
    capsys.readouterr()
    # The session is pair 0 of the simulated experiment for the same seed: every
    # participant's trial equals it up to the rounding of a batch of 8 against 1
    # (1e-9, far inside any Monte Carlo standard error), hence its table too.
    sim = simulate_human_human(seed=SEED, settings=replace(DyadSettings(), pairs=2)).trials
    mine = participant_trials(trials)
    m = mine.merge(
        sim[sim["pair"] == 0], on=["block", "trial_in_block", "partner"], suffixes=("", "_sim")
    )
    assert len(m) == 80
    np.testing.assert_allclose(m["error_deg"], m["error_deg_sim"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(m["cocontraction_Nm"], m["cocontraction_Nm_sim"], rtol=0, atol=1e-9)
    got = pd.DataFrame(analyse_human_human(trials)["table"]).set_index("condition")
    from soie.experiments.human_human_dyad import condition_table

    want = condition_table(sim[sim["pair"] == 0], 4).set_index("condition")
    for c in ("error_mean_deg", "cocontraction_mean_Nm"):
        np.testing.assert_allclose(got[c], want[c], rtol=0, atol=1e-9)
