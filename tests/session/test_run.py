"""Experiment sessions: recording, resume, pacing and the CLI contract (sim and UDP)."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from soie._errors import InputError
from soie.cli import main
from soie.data.store import SessionStore
from soie.session import run_session

STATUS_KEYS = {"completed_trials", "expected_trials", "duplicates", "corrupt"}


def run_cli(capsys: Any, *argv: str) -> tuple[int, str, str]:
    try:
        rc = main(list(argv))
    except SystemExit as exc:  # argparse usage errors
        rc = int(exc.code or 0)
    out, err = capsys.readouterr()
    return rc, out, err


def _quick(store: Path, **kw: Any) -> Any:
    kw.setdefault("trials", 13)
    return run_session(store, "P02", speed=0, quick=True, seed=5, **kw)


def test_an_interrupted_session_resumes_to_the_same_data(tmp_path: Path) -> None:
    ref = _quick(tmp_path / "ref")
    assert ref.status.next_trial is None and ref.recorded == list(range(13)) and ref.marked == 0

    class Stop(Exception):
        pass

    def stop_after_5(spec: Any, outcome: Any) -> None:
        if spec.index == 4:
            raise Stop

    with pytest.raises(Stop):
        _quick(tmp_path / "cut", on_trial=stop_after_5)
    st = SessionStore(tmp_path / "cut").status("human-robot-P02")
    assert (st.completed_trials, st.next_trial, st.expected_trials) == (5, 5, 13)
    again = _quick(tmp_path / "cut")
    assert again.already_done == 5 and again.recorded == list(range(5, 13))
    a, b = SessionStore(tmp_path / "ref"), SessionStore(tmp_path / "cut")
    sid = "human-robot-P02"
    assert a.planned(sid) == b.planned(sid)
    # Per-trial seed streams: the resumed trials are bit for bit the uninterrupted ones.
    pd.testing.assert_frame_equal(a.trial_table(sid), b.trial_table(sid), check_exact=True)
    for i in range(13):
        pd.testing.assert_frame_equal(a.read_trial(sid, i), b.read_trial(sid, i), check_exact=True)
    # A complete session is left alone.
    done = _quick(tmp_path / "cut")
    assert done.recorded == [] and done.status.next_trial is None


def test_an_orphan_and_a_stale_temp_file_are_redone(tmp_path: Path) -> None:
    store = tmp_path / "s"
    _quick(store, trials=3)
    st = SessionStore(store)
    sid = "human-robot-P02"
    ref = st.read_trial(sid, 2)
    # What a kill leaves: a file renamed into place but never committed, and a temp file.
    with st._connect() as con:
        con.execute("DELETE FROM trials WHERE session_id=? AND trial_index=2", (sid,))
    folder = st.trial_path(sid, 2).parent
    (folder / ".00002.parquet.junk.tmp").write_bytes(b"half")
    assert st.status(sid).orphans == 1
    res = _quick(store, trials=3)
    assert res.recorded == [2]
    s = st.status(sid)
    assert (s.orphans, s.corrupt, s.duplicates, s.completed_trials) == (0, 0, 0, 3)
    assert not list(folder.glob(".*.tmp"))
    pd.testing.assert_frame_equal(st.read_trial(sid, 2), ref, check_exact=True)


def test_other_settings_are_refused_on_resume(tmp_path: Path) -> None:
    _quick(tmp_path, trials=2)
    with pytest.raises(InputError, match="other settings"):
        _quick(tmp_path, trials=3)
    with pytest.raises(InputError, match="other settings"):
        run_session(tmp_path, "P02", speed=0, quick=True, seed=6, trials=2)
    with pytest.raises(InputError, match="other settings"):
        run_session(tmp_path, "P02", speed=0, seed=5, trials=2)


def test_speed_paces_the_session(tmp_path: Path) -> None:
    speed = 200.0
    tic = time.perf_counter()
    res = run_session(tmp_path, "P03", speed=speed, quick=True, trials=2)
    wall = time.perf_counter() - tic
    table = SessionStore(tmp_path).trial_table(res.session_id)
    # The last trial ends at stop_s of session time (calibration included): at 200 times
    # real time the run cannot be shorter than stop_s / 200 (sleeps only ever run late).
    assert wall >= table["stop_s"].iloc[-1] / speed
    with pytest.raises(InputError, match="speed"):
        run_session(tmp_path / "x", "P03", speed=-1.0)


def test_cli_contract(tmp_path: Path, capsys: Any) -> None:
    store = str(tmp_path / "s")
    rc, out, err = run_cli(
        capsys,
        "session",
        "run",
        "--protocol",
        "human-robot",
        "--participant",
        "P01",
        "--store",
        store,
        "--device",
        "sim",
        "--speed",
        "0",
        "--seed",
        "2",
        "--quick",
        "--trials",
        "3",
        "--json",
    )
    assert rc == 0, err
    d = json.loads(out)
    assert STATUS_KEYS <= set(d) and d["completed_trials"] == 3 and d["recorded_now"] == 3
    rc, out, _ = run_cli(
        capsys, "session", "status", "--store", store, "--participant", "P01", "--json"
    )
    assert rc == 0 and STATUS_KEYS <= set(json.loads(out))
    rc, out, _ = run_cli(capsys, "session", "status", "--store", store, "--json")
    assert rc == 0 and json.loads(out)["expected_trials"] == 3
    rc, out, _ = run_cli(capsys, "session", "status", "--store", store)
    assert rc == 0 and "3/3 trials" in out
    rc, out, _ = run_cli(
        capsys, "session", "export", "--store", store, "--out", str(tmp_path / "o"), "--json"
    )
    assert rc == 0 and json.loads(out)["trials"] == 3
    assert (tmp_path / "o" / "trials.csv").exists()


@pytest.mark.parametrize(
    "argv",
    [
        ["session", "status", "--store", "{missing}", "--json"],
        ["session", "export", "--store", "{missing}", "--out", "{tmp}/o"],
        ["session", "run", "--participant", "P01", "--store", "{tmp}/s", "--device", "usb"],
        ["session", "run", "--participant", "P99", "--store", "{tmp}/s"],
        ["session", "run", "--participant", "P01", "--store", "{tmp}/s", "--speed", "-1"],
        ["session", "run", "--participant", "P01", "--store", "{tmp}/s", "--speed", "nan"],
        ["session", "run", "--participant", "P01", "--store", "{tmp}/s", "--trials", "0"],
        ["session", "run", "--participant", "P01", "--store", "{tmp}/s", "--trials", "91"],
        ["session", "run", "--participant", "P01", "--store", "{tmp}/s", "--protocol", "x"],
        ["session", "run", "--store", "{tmp}/s"],
        ["session", "status", "--store", "{tmp}/s", "--participant", "P07"],
    ],
)
def test_cli_errors_are_one_line_and_exit_2(tmp_path: Path, capsys: Any, argv: list[str]) -> None:
    (tmp_path / "s").mkdir()
    SessionStore(tmp_path / "s")  # an empty store, for the status of an unknown participant
    args = [a.format(missing=tmp_path / "nope", tmp=tmp_path) for a in argv]
    rc, _, err = run_cli(capsys, *args)
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and err.startswith("soie: error:")


def test_session_over_udp_records_and_marks(tmp_path: Path, capsys: Any) -> None:
    from soie.session.soak import LoopbackRig

    store = tmp_path / "s"
    with LoopbackRig(seed=4) as rig:
        rc, out, err = run_cli(
            capsys,
            "session",
            "run",
            "--participant",
            "P01",
            "--store",
            str(store),
            "--device",
            rig.url,
            "--speed",
            "0",
            "--quick",
            "--trials",
            "2",
            "--json",
        )
        served = rig.finish()["server"]
    assert rc == 0, err
    assert json.loads(out)["completed_trials"] == 2
    assert served["resets"] == 2  # one per trial
    st = SessionStore(store)
    table = st.trial_table("human-robot-P01")
    for col in ("flag_device_fault", "flag_watchdog_trips", "flag_link_lost", "valid_fraction"):
        assert col in table.columns
    assert table["effort_Nm"].isna().all()  # no EMG on this link
    ts = st.read_trial("human-robot-P01", 0)
    for col in ("time_s", "seq", "valid", "tripped", "robot_deg", "target_deg", "command_Nm"):
        assert col in ts.columns
    # A 1 s trial at 1 kHz: 1000 deadlines, each a cycle unless the machine skipped it (a
    # real-time loop beside another test worker on 2 cores has kept only 560); at least 300,
    # as in the soak test. The 100 Hz record is cycles 0, 10, 20, ...: exactly one sample per
    # 10 cycles run.
    row = table.set_index("index").loc[0]
    cycles, missed = int(row["flag_cycles"]), int(row["flag_missed_deadlines"])
    assert cycles + missed == 1000 and cycles >= 300
    assert len(ts) == -(-cycles // 10)
    assert (table["n_samples"] == -(-table["flag_cycles"] // 10)).all()
    # The record spans the whole trial, in time order: sample i is cycle 10 i, which starts
    # at or after its deadline, 10 i periods or more from the loop's start (skipped
    # deadlines only push it later); so the last, within 10 cycles of the loop's last, at
    # 990 periods or more less the deadlines skipped.
    t = ts["time_s"].to_numpy()
    assert np.all(np.diff(t) > 0) and t[0] >= 0
    assert np.all(t >= 0.01 * np.arange(len(t)) - 1e-9)
    assert t[-1] >= 0.001 * (990 - missed) - 1e-9
    valid = ts["valid"].to_numpy()
    assert valid.mean() > 0.5
    assert ts.loc[~valid, "robot_deg"].isna().all()  # nothing recorded from bad data
    # A session made with one kind of device is not resumed with another.
    rc, _, err = run_cli(
        capsys,
        "session",
        "run",
        "--participant",
        "P01",
        "--store",
        str(store),
        "--speed",
        "0",
        "--quick",
        "--trials",
        "2",
    )
    assert rc == 2 and "other settings" in err
