"""The participant's calibration is stored once, reused on resume, redone only on request."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pandas as pd
import pytest

from soie.cli import main
from soie.data.store import SessionStore
from soie.experiments.participant import SimulatedParticipant
from soie.session import recalibrate_session, run_session

SID = "human-robot-P02"


def _quick(store: Path, **kw: Any) -> Any:
    kw.setdefault("trials", 6)
    return run_session(store, "P02", speed=0, quick=True, seed=5, **kw)


def _no_calibration(self: Any, protocol: Any) -> Any:
    raise AssertionError("the calibration was recomputed")


def test_a_resume_reuses_the_stored_calibration_bit_for_bit(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    ref = _quick(tmp_path / "ref")
    assert (ref.calibration_version, ref.calibration_reused) == (1, False)

    class Stop(Exception):
        pass

    def stop_after_2(spec: Any, outcome: Any) -> None:
        if spec.index == 1:
            raise Stop

    with pytest.raises(Stop):
        _quick(tmp_path / "cut", on_trial=stop_after_2)
    st = SessionStore(tmp_path / "cut")
    first = st.calibration(SID)
    assert first is not None and first["version"] == 1 and first["n_rows"] > 0
    assert set(first["quality"]) == {"flexor", "extensor"}
    assert 0.5 < first["quality"]["flexor"]["r2"] <= 1.0
    assert st.status(SID).calibrated
    monkeypatch.setattr(SimulatedParticipant, "calibrate", _no_calibration)
    again = _quick(tmp_path / "cut")
    assert (again.calibration_version, again.calibration_reused) == (1, True)
    assert again.to_dict()["calibration_reused"] is True
    assert st.calibrations(SID) == [first]
    a = SessionStore(tmp_path / "ref")
    assert a.calibration(SID)["fit"] == first["fit"]  # type: ignore[index]
    for i in range(6):
        pd.testing.assert_frame_equal(a.read_trial(SID, i), st.read_trial(SID, i), check_exact=True)
    pd.testing.assert_frame_equal(a.trial_table(SID), st.trial_table(SID), check_exact=True)


def test_a_killed_session_resumes_without_recalibrating(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: Any
) -> None:
    # The state a SIGKILL after the calibration's commit leaves: a calibration, no trials.
    store = tmp_path / "s"
    with pytest.raises(KeyboardInterrupt):

        def kill(*a: Any, **k: Any) -> Any:
            raise KeyboardInterrupt

        monkeypatch.setattr(SessionStore, "record_trial", kill)
        _quick(store)
    monkeypatch.undo()
    st = SessionStore(store)
    assert st.completed(SID) == set() and st.calibration(SID) is not None
    monkeypatch.setattr(SimulatedParticipant, "calibrate", _no_calibration)
    argv = ["session", "run", "--store", str(store), "--participant", "P02", "--seed", "5"]
    argv += ["--quick", "--trials", "6", "--speed", "0"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "calibration v1: reused from the store" in out
    assert main(["session", "status", "--store", str(store), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["sessions"][0]["calibrated"] is True
    assert d["sessions"][0]["complete"] is True


def test_status_shows_uncalibrated_and_recalibrate_keeps_the_old(
    tmp_path: Path, capsys: Any
) -> None:
    store = tmp_path / "s"
    st = SessionStore(store)
    st.open_session(
        SID,
        protocol="human-robot",
        participant="P02",
        seed=5,
        planned=[{"index": 0}],
        settings={},
    )
    assert not st.status(SID).calibrated
    _quick(tmp_path / "r")
    before = SessionStore(tmp_path / "r").calibration(SID)
    argv = ["session", "recalibrate", "--store", str(tmp_path / "r"), "--participant", "P02"]
    assert main([*argv, "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["version"] == 2 and d["versions"] == [1, 2]
    cals = SessionStore(tmp_path / "r").calibrations(SID)
    assert cals[0] == before and cals[1]["reason"] == "recalibrate"
    assert main(argv) == 0
    assert "calibration v3 stored (kept: v1, v2)" in capsys.readouterr().out
    res = _quick(tmp_path / "r", trials=6)
    assert res.recorded == [] and res.calibration_version is None
    with pytest.raises(Exception, match="no session"):
        recalibrate_session(tmp_path / "r", "P03")
