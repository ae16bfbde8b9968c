"""The files recorded beside a trial: its EMG and its display flips, committed with it.

Methods of :class:`soie.data.store.SessionStore` (a mixin, as
:class:`soie.data.calibration_store.CalibrationRecords`). A trial's EMG goes to
``<index>.emg.parquet`` (table ``trial_emg``), its flips to ``<index>.frames.parquet``
(table ``trial_frames``): each written atomically before the trial's row, and its row
inserted in the same transaction as the trial's, so a trial is recorded with all of its
files or with none.
"""

from __future__ import annotations

import sqlite3
from contextlib import AbstractContextManager
from pathlib import Path

import pandas as pd

from soie._errors import InputError
from soie._io import atomic_path
from soie.data.calibration_store import file_sha256

__all__ = ["TRIAL_FILES_SCHEMA", "TRIAL_FILE_SUFFIXES", "TrialFiles"]

#: The tables of the files beside a trial, and their file suffixes.
TRIAL_FILE_SUFFIXES: dict[str, str] = {
    "trial_emg": ".emg.parquet",
    "trial_frames": ".frames.parquet",
}
#: Their SQL.
TRIAL_FILES_SCHEMA = "".join(
    f"""
CREATE TABLE IF NOT EXISTS {table} (
    session_id TEXT NOT NULL REFERENCES sessions(session_id),
    trial_index INTEGER NOT NULL,
    path TEXT NOT NULL,
    sha256 TEXT NOT NULL,
    n_rows INTEGER NOT NULL,
    PRIMARY KEY (session_id, trial_index)
);"""
    for table in TRIAL_FILE_SUFFIXES
)


class TrialFiles:
    """The trial-file methods of :class:`soie.data.store.SessionStore`.

    Attributes
    ----------
    root : Path
        The store folder.
    """

    root: Path

    def _connect(self) -> AbstractContextManager[sqlite3.Connection]:
        raise NotImplementedError

    def write_trial_files(
        self, trial_path: Path, session_id: str, index: int, files: dict[str, pd.DataFrame]
    ) -> list[tuple[str, tuple[str, int, str, str, int]]]:
        """Write a trial's files atomically; the rows to insert with the trial's.

        Parameters
        ----------
        trial_path : Path
            The trial's Parquet file (the files go beside it).
        session_id : str
        index : int
        files : dict
            Table name (a key of :data:`TRIAL_FILE_SUFFIXES`) -> its data.

        Returns
        -------
        list of (str, tuple)
            ``(table, row)`` for each file.
        """
        rows = []
        for table, frame in files.items():
            path = trial_path.with_suffix(TRIAL_FILE_SUFFIXES[table])
            with atomic_path(path) as tmp:
                frame.to_parquet(tmp, index=False)
            rel = str(path.relative_to(self.root))
            rows.append((table, (session_id, int(index), rel, file_sha256(path), len(frame))))
        return rows

    def _read_trial_file(self, table: str, session_id: str, index: int) -> pd.DataFrame | None:
        with self._connect() as con:
            row = con.execute(
                f"SELECT e.path, e.sha256 FROM {table} e JOIN trials t USING "
                "(session_id, trial_index) WHERE session_id=? AND trial_index=?",
                (session_id, int(index)),
            ).fetchone()
        if row is None:
            return None
        path = self.root / row[0]
        if not path.exists() or file_sha256(path) != row[1]:
            what = "EMG" if table == "trial_emg" else "display frames"
            raise InputError(f"the {what} of trial {index} of session {session_id} is corrupt")
        return pd.read_parquet(path)

    def read_trial_emg(self, session_id: str, index: int) -> pd.DataFrame | None:
        """A recorded trial's EMG (on LSL's clock), checked; None when it has none.

        Parameters
        ----------
        session_id : str
            The session's id.
        index : int
            Trial index.

        Returns
        -------
        pandas.DataFrame or None
            ``lsl_time_s`` (s), ``emg_flexor_mV``, ``emg_extensor_mV`` (mV).
        """
        return self._read_trial_file("trial_emg", session_id, index)

    def read_trial_frames(self, session_id: str, index: int) -> pd.DataFrame | None:
        """A recorded trial's display flips, checked; None when it has none.

        Parameters
        ----------
        session_id : str
            The session's id.
        index : int
            Trial index.

        Returns
        -------
        pandas.DataFrame or None
            One row per flip: :data:`soie.data.frames.FRAME_COLUMNS`.
        """
        return self._read_trial_file("trial_frames", session_id, index)
