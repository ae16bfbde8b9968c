"""Session status and export: counts, the analysis-ready tables, damaged trials left out."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd

from soie.data.store import SessionStore
from soie.experiments.human_analysis import _REQUIRED
from soie.session import export_sessions, run_session, session_status

STATUS_KEYS = {"completed_trials", "expected_trials", "duplicates", "corrupt"}


def _quick(store: Path, **kw: Any) -> Any:
    kw.setdefault("trials", 13)
    return run_session(store, "P02", speed=0, quick=True, seed=5, **kw)


def test_status_export_and_corruption(tmp_path: Path) -> None:
    store = tmp_path / "s"
    _quick(store, trials=14)
    run_session(store, "P05", speed=0, quick=True, seed=5, trials=11)
    d = session_status(store)
    assert STATUS_KEYS <= set(d) and len(d["sessions"]) == 2
    assert (d["completed_trials"], d["expected_trials"], d["corrupt"]) == (25, 25, 0)
    one = session_status(store, participant_id="P05")
    assert one["session_id"] == "human-robot-P05" and one["complete"] is True
    out = export_sessions(store, tmp_path / "out")
    assert (out["trials"], out["skipped_corrupt"], out["samples"]) == (25, 0, 2500)
    trials = pd.read_parquet(tmp_path / "out" / "trials.parquet")
    assert set(_REQUIRED) <= set(trials.columns)
    for col in ("participant", "session_id", "index", "block", "human_noise", "robot_noise"):
        assert col in trials.columns
    assert sorted(trials["participant"].unique()) == ["P02", "P05"]
    means = pd.read_csv(tmp_path / "out" / "condition_means.csv")
    assert {"participant", "controller", "condition", "J_h"} <= set(means.columns)
    samples = pd.read_parquet(tmp_path / "out" / "samples.parquet")
    assert len(samples) == trials["n_samples"].sum()
    # Damage one trial's file: status reports it, export leaves it out.
    st = SessionStore(store)
    path = st.trial_path("human-robot-P02", 3)
    path.write_bytes(path.read_bytes()[:-10] + b"0123456789")
    assert session_status(store, participant_id="P02")["corrupt"] == 1
    out2 = export_sessions(store, tmp_path / "out2")
    assert (out2["trials"], out2["skipped_corrupt"]) == (24, 1)
