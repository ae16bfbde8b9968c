"""The calibration records of a session store: each version's data file, fit and quality.

Mixed into :class:`soie.data.store.SessionStore`. A calibration is recorded like a trial:
its data (one row per sample) is written to
``DIR/calibrations/<session>/v<version>.parquet`` atomically (temp file, fsync, rename),
then one SQLite transaction inserts its row with the fit, its quality and the file's
SHA-256. Only a committed row counts; a later version never replaces an earlier one, and
the highest committed version is the session's calibration.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
import time
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Any

import pandas as pd

from soie._errors import InputError
from soie._io import atomic_path

__all__ = ["CalibrationRecords", "file_sha256"]


def file_sha256(path: Path) -> str:
    """The SHA-256 of a file, hex.

    Parameters
    ----------
    path : Path
        The file.
    """
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


class CalibrationRecords:
    """The calibration methods of :class:`soie.data.store.SessionStore`.

    Attributes
    ----------
    root : Path
        The store folder.
    """

    root: Path

    def _connect(self) -> AbstractContextManager[sqlite3.Connection]:
        raise NotImplementedError

    def record_calibration(
        self,
        session_id: str,
        data: pd.DataFrame,
        *,
        fit: dict[str, Any],
        quality: dict[str, Any] | None = None,
        reason: str = "",
    ) -> int:
        """Record a new version of a session's calibration: its data file, then its row.

        Parameters
        ----------
        session_id : str
            The session's id (it must exist).
        data : pandas.DataFrame
            The calibration's recording (one row per sample), written to Parquet.
        fit : dict
            The fit (JSON-serialisable; floats are kept exactly).
        quality : dict, optional
            The fit's quality (R^2, RMSE, holds used ...), JSON-serialisable.
        reason : str
            Why it was made (``"first"``, ``"recalibrate"``).

        Returns
        -------
        int
            The new version number (1 for the first).
        """
        with self._connect() as con:
            if (
                con.execute("SELECT 1 FROM sessions WHERE session_id=?", (session_id,)).fetchone()
                is None
            ):
                raise InputError(f"no session {session_id!r} in {self.root}: check --participant")
            row = con.execute(
                "SELECT MAX(version) FROM calibrations WHERE session_id=?", (session_id,)
            ).fetchone()
        version = int(row[0] or 0) + 1
        path = self.root / "calibrations" / session_id / f"v{version:03d}.parquet"
        with atomic_path(path) as tmp:
            data.to_parquet(tmp, index=False)
        digest = file_sha256(path)
        with self._connect() as con:
            con.execute("BEGIN IMMEDIATE")
            con.execute(
                "INSERT INTO calibrations VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    session_id,
                    version,
                    str(path.relative_to(self.root)),
                    digest,
                    len(data),
                    json.dumps(fit, sort_keys=True),
                    json.dumps(quality or {}, sort_keys=True, default=float),
                    str(reason),
                    time.time(),
                ),
            )
            con.execute("COMMIT")
        return version

    def calibrations(self, session_id: str) -> list[dict[str, Any]]:
        """Every recorded calibration of a session, oldest first.

        Parameters
        ----------
        session_id : str
            The session's id.

        Returns
        -------
        list of dict
            ``version``, ``fit``, ``quality``, ``reason``, ``created_unix``, ``n_rows`` and
            ``path`` (relative to the store) of each; empty when none.
        """
        with self._connect() as con:
            rows = con.execute(
                "SELECT version, fit_json, quality_json, reason, created_unix, n_rows, path "
                "FROM calibrations WHERE session_id=? ORDER BY version",
                (session_id,),
            ).fetchall()
        return [
            {
                "version": int(r[0]),
                "fit": json.loads(r[1]),
                "quality": json.loads(r[2]),
                "reason": r[3],
                "created_unix": float(r[4]),
                "n_rows": int(r[5]),
                "path": r[6],
            }
            for r in rows
        ]

    def calibration(self, session_id: str) -> dict[str, Any] | None:
        """The session's calibration: its latest version, or None when none is recorded.

        Parameters
        ----------
        session_id : str
            The session's id.

        Returns
        -------
        dict or None
            As one entry of :meth:`calibrations`.
        """
        cals = self.calibrations(session_id)
        return cals[-1] if cals else None

    def read_calibration_data(self, session_id: str, version: int) -> pd.DataFrame:
        """A recorded calibration's data, checked against its checksum.

        Parameters
        ----------
        session_id : str
            The session's id.
        version : int
            The calibration's version.

        Returns
        -------
        pandas.DataFrame
            Raises :class:`~soie.InputError` when missing or corrupt.
        """
        with self._connect() as con:
            row = con.execute(
                "SELECT path, sha256 FROM calibrations WHERE session_id=? AND version=?",
                (session_id, int(version)),
            ).fetchone()
        if row is None:
            raise InputError(f"calibration v{version} of session {session_id} is not recorded")
        path = self.root / row[0]
        if not path.exists() or file_sha256(path) != row[1]:
            raise InputError(f"calibration v{version} of session {session_id} is corrupt")
        return pd.read_parquet(path)
