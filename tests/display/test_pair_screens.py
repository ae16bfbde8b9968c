"""A human-human session with the display: two windows, one per participant, under Xvfb."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from soie.cli import main
from soie.data.store import SessionStore

SID = "human-human-P01-P02"


def test_a_pair_session_opens_two_screens_and_records_both(xvfb: str, tmp_path: Path) -> None:
    store, out = tmp_path / "s", tmp_path / "x"
    args = ["session", "run", "--protocol", "human-human", "--participant", "P01",
            "--partner", "P02", "--store", str(store), "--trials", "2", "--display",
            "--window", "--screen", "0", "0", "--speed", "10", "--json"]  # fmt: skip
    assert main(args) == 0
    st = SessionStore(store)
    assert st.status(SID).completed_trials == 2
    for i in range(2):
        fr = st.read_trial_frames(SID, i)
        assert fr is not None
        # Both windows flipped during the trial: each screen's flips are there.
        assert set(fr["screen"]) == {1, 2}
        samples = st.read_trial(SID, i)
        row = st.planned(SID)[i]
        for screen in (1, 2):
            mine = fr[(fr["screen"] == screen) & (fr["phase"] == "trial")]
            assert len(mine) > 10
            # Each screen's cursor is its own participant's handle, sample for sample.
            own = samples[f"angle_deg_{screen}"].to_numpy()
            assert np.isin(mine["cursor_deg"].to_numpy(), own).all()
            # ... and the target in its own condition: the cloud (8 dots) when noisy.
            noisy = row[f"condition_{screen}"][0] == "N"
            assert (mine["n_dots"] == (8 if noisy else 0)).all()
    assert main(["session", "export", "--store", str(store), "--out", str(out),
                 "--protocol", "human-human"]) == 0  # fmt: skip
    frames = pd.read_parquet(out / "frames.parquet")
    assert set(frames["screen"]) == {1, 2}


def test_screen_takes_two_numbers_for_a_pair(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    args = ["session", "run", "--protocol", "human-human", "--participant", "P01",
            "--partner", "P02", "--store", str(tmp_path), "--display", "--screen", "1"]  # fmt: skip
    assert main(args) == 2
    assert "two numbers" in capsys.readouterr().err
