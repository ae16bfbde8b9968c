"""The display's record of every flip: the ``soie-display`` stream's channels and its spool.

The participant's screen (:mod:`soie.display.window`) writes one record per flip, both on
the LSL stream :data:`DISPLAY_STREAM_NAME` (type ``Display``, irregular rate, double
precision, stamped with the flip's time on LSL's clock; channels :data:`DISPLAY_CHANNELS`)
and, appended at once, to a spool file of fixed-size records (:data:`FRAME_DTYPE`) that
the session reads back after each trial (:func:`read_frames`): a flip survives the
display's death the moment it is written.

A flip is *dropped* when it comes more than 1.5 frame periods after the one before it
(:data:`DROPPED_PERIODS`).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "DISPLAY_CHANNELS",
    "DISPLAY_STREAM_NAME",
    "DROPPED_PERIODS",
    "FRAME_COLUMNS",
    "FRAME_DTYPE",
    "N_DOT_CHANNELS",
    "frames_frame",
    "read_frames",
]

#: The LSL stream of the flips.
DISPLAY_STREAM_NAME = "soie-display"
#: Dot angles carried per flip (the cloud's 8; NaN beyond ``n_dots``).
N_DOT_CHANNELS = 8
#: A flip more than this many frame periods after the previous one is dropped.
DROPPED_PERIODS = 1.5
#: One flip (the spool's records).
FRAME_DTYPE = np.dtype(
    [
        ("frame", "i8"),  # the display's flip counter since it started
        ("flip_time_s", "f8"),  # LSL clock right after the flip
        ("trial", "i8"),  # the trial shown (-1: none)
        ("phase", "i8"),  # soie.data.live.PHASES code
        ("target_shown_deg", "f8"),  # NaN when hidden
        ("cursor_deg", "f8"),
        ("n_dots", "i8"),
        ("dot_angles_deg", "f8", (N_DOT_CHANNELS,)),
        ("dropped", "i8"),
        ("state_stamp_s", "f8"),  # stamp of the live sample this flip showed
        ("cycle", "i8"),  # its cycle
        ("frame_in_phase", "i8"),
    ]
)
#: The LSL channels, in order (the dot angles are dot0_deg ... dot7_deg).
DISPLAY_CHANNELS: tuple[str, ...] = (
    "frame",
    "trial",
    "phase",
    "target_shown_deg",
    "cursor_deg",
    "n_dots",
    *(f"dot{i}_deg" for i in range(N_DOT_CHANNELS)),
    "dropped",
    "state_stamp_s",
)
#: Columns of a trial's frames in the store and in ``frames.parquet`` (with the session
#: and the trial in front there).
FRAME_COLUMNS: tuple[str, ...] = (
    "frame",
    "flip_time_s",
    "phase",
    "target_shown_deg",
    "cursor_deg",
    "n_dots",
    "dot_angles_deg",
    "dropped",
    "shown_trial",
    "state_stamp_s",
)


def read_frames(path: str | Path, start: int = 0) -> tuple[np.ndarray, int]:
    """The whole records of a spool file from record ``start``.

    Parameters
    ----------
    path : path
        The spool file.
    start : int
        First record to read.

    Returns
    -------
    records : ndarray of FRAME_DTYPE
        The whole records written so far (a record being written is left for later).
    next_start : int
        The record to start the next read at.
    """
    p = Path(path)
    if not p.is_file():
        return np.zeros(0, FRAME_DTYPE), start
    size = FRAME_DTYPE.itemsize
    with p.open("rb") as fh:
        fh.seek(start * size)
        data = fh.read()
    n = len(data) // size
    return np.frombuffer(data[: n * size], FRAME_DTYPE).copy(), start + n


def frames_frame(records: np.ndarray) -> pd.DataFrame:
    """Flip records as a table of :data:`FRAME_COLUMNS` (``phase`` by name).

    Parameters
    ----------
    records : ndarray of FRAME_DTYPE, shape (n_flips,)
        One record per flip (as :func:`read_frames` gives them).

    Returns
    -------
    pandas.DataFrame
        One row per flip; ``dot_angles_deg`` a list of ``n_dots`` floats, ``dropped`` bool.
    """
    import pandas as pd  # lazily: the display process writes records, not tables

    from soie.data.live import phase_name

    n_dots = records["n_dots"].astype(int)
    return pd.DataFrame(
        {
            "frame": records["frame"].astype(np.int64),
            "flip_time_s": records["flip_time_s"],
            "phase": [phase_name(int(c)) for c in records["phase"]],
            "target_shown_deg": records["target_shown_deg"],
            "cursor_deg": records["cursor_deg"],
            "n_dots": n_dots,
            "dot_angles_deg": [
                [float(x) for x in row[:k]]
                for row, k in zip(records["dot_angles_deg"], n_dots, strict=True)
            ],
            "dropped": records["dropped"].astype(bool),
            # the trial the session was in when the flip was drawn (-1: the calibration)
            "shown_trial": records["trial"].astype(np.int64),
            "state_stamp_s": records["state_stamp_s"],
        }
    )
