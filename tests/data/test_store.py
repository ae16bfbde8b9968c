"""The session store: atomic, checksummed, never the same trial twice."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from soie import InputError
from soie.data.store import SessionStore

PLAN = [{"block": b, "condition": c} for b in range(2) for c in ("SN", "NS")]


def frame(i: int) -> pd.DataFrame:
    t = np.arange(0, 1, 0.01)
    return pd.DataFrame({"time_s": t, "angle_deg": np.sin(t + i)})


def test_record_resume_and_status(tmp_path) -> None:
    st = SessionStore(tmp_path)
    st.open_session("p01", protocol="demo", participant="p01", seed=3, planned=PLAN)
    assert st.next_trial("p01") == 0
    st.record_trial("p01", 0, frame(0), measures={"error_rms_deg": 1.5})
    st.record_trial("p01", 1, frame(1))
    again = SessionStore(tmp_path)
    again.open_session("p01", protocol="demo", participant="p01", seed=3, planned=PLAN)
    s = again.status("p01")
    assert (s.completed_trials, s.expected_trials, s.duplicates, s.corrupt, s.next_trial) == (
        2,
        4,
        0,
        0,
        2,
    )
    pd.testing.assert_frame_equal(again.read_trial("p01", 1), frame(1))
    table = again.trial_table("p01")
    assert list(table["trial_index"]) == [0, 1] and table.loc[0, "error_rms_deg"] == 1.5
    assert table.loc[0, "condition"] == "SN"


def test_a_trial_is_never_recorded_twice(tmp_path) -> None:
    st = SessionStore(tmp_path)
    st.open_session("s", protocol="demo", participant="s", seed=0, planned=PLAN)
    st.record_trial("s", 0, frame(0))
    with pytest.raises(InputError, match="already recorded"):
        st.record_trial("s", 0, frame(0))


def test_resume_with_other_settings_is_refused(tmp_path) -> None:
    st = SessionStore(tmp_path)
    st.open_session("s", protocol="demo", participant="s", seed=0, planned=PLAN)
    with pytest.raises(InputError, match=r"other settings \(seed: 0 -> 1\)"):
        st.open_session("s", protocol="demo", participant="s", seed=1, planned=PLAN)
    with pytest.raises(InputError, match="another trial plan"):
        st.open_session("s", protocol="demo", participant="s", seed=0, planned=PLAN[:2])


def test_corrupt_and_orphan_files_are_counted(tmp_path) -> None:
    st = SessionStore(tmp_path)
    st.open_session("s", protocol="demo", participant="s", seed=0, planned=PLAN)
    st.record_trial("s", 0, frame(0))
    st.record_trial("s", 1, frame(1))
    path = st.trial_path("s", 1)
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    # A file renamed into place whose row never committed (a kill in between).
    frame(2).to_parquet(st.trial_path("s", 2))
    s = st.status("s")
    assert (s.completed_trials, s.corrupt, s.orphans, s.next_trial) == (2, 1, 1, 2)
    with pytest.raises(InputError, match="corrupt"):
        st.read_trial("s", 1)
    # Resuming overwrites the orphan with the real trial.
    st.record_trial("s", 2, frame(2))
    assert st.status("s").orphans == 0


def test_not_a_store(tmp_path) -> None:
    (tmp_path / "store.sqlite").write_bytes(b"garbage" * 100)
    with pytest.raises(InputError, match="not a soie store"):
        SessionStore(tmp_path)
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(InputError, match="not a folder"):
        SessionStore(f)
