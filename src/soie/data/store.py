"""A session store that loses nothing: SQLite for the index, Parquet for each trial.

Layout of a store folder::

    DIR/store.sqlite        sessions, their planned trials, and the completed-trial index
    DIR/trials/<session>/<index>.parquet   one trial's time series
    DIR/trials/<session>/<index>.emg.parquet, .frames.parquet   its EMG, its display flips
    DIR/calibrations/<session>/v<version>.parquet   one calibration's data

A trial is recorded in two steps. Its Parquet file is written to a temp file, fsynced and
renamed into place; then one SQLite transaction inserts its row with the file's SHA-256
and size. Only a committed row counts as a completed trial. Killed at any moment
(SIGKILL included) the store holds every trial whose row committed, and a Parquet file
without a row (a kill between the rename and the commit) is an orphan that the next run
overwrites. ``trial_index`` is the primary key of the trial table, so a trial can never be
recorded twice; the checksum catches a file damaged after the fact.

A participant's calibration is recorded the same way
(:meth:`~soie.data.calibration_store.CalibrationRecords.record_calibration`: its data file
atomically, then its row with the fit and its quality in one commit), as
version 1, 2, ...; the highest committed version is the session's calibration, and the
older ones are kept.
"""

from __future__ import annotations

import contextlib
import json
import sqlite3
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from soie._errors import InputError
from soie._io import atomic_path
from soie.data.calibration_store import CalibrationRecords, file_sha256
from soie.data.control_store import CONTROL_SCHEMA, ControlRecords
from soie.data.trial_files import TRIAL_FILE_SUFFIXES, TRIAL_FILES_SCHEMA, TrialFiles

__all__ = ["SessionStatus", "SessionStore"]

_SCHEMA = """
CREATE TABLE IF NOT EXISTS sessions (
    session_id TEXT PRIMARY KEY,
    protocol TEXT NOT NULL,
    participant TEXT NOT NULL,
    seed INTEGER NOT NULL,
    created_unix REAL NOT NULL,
    settings_json TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS planned (
    session_id TEXT NOT NULL REFERENCES sessions(session_id),
    trial_index INTEGER NOT NULL,
    spec_json TEXT NOT NULL,
    PRIMARY KEY (session_id, trial_index)
);
CREATE TABLE IF NOT EXISTS trials (
    session_id TEXT NOT NULL REFERENCES sessions(session_id),
    trial_index INTEGER NOT NULL,
    path TEXT NOT NULL,
    sha256 TEXT NOT NULL,
    n_bytes INTEGER NOT NULL,
    n_rows INTEGER NOT NULL,
    measures_json TEXT NOT NULL,
    flags_json TEXT NOT NULL,
    recorded_unix REAL NOT NULL,
    PRIMARY KEY (session_id, trial_index)
);
CREATE TABLE IF NOT EXISTS calibrations (
    session_id TEXT NOT NULL REFERENCES sessions(session_id),
    version INTEGER NOT NULL,
    path TEXT NOT NULL,
    sha256 TEXT NOT NULL,
    n_rows INTEGER NOT NULL,
    fit_json TEXT NOT NULL,
    quality_json TEXT NOT NULL,
    reason TEXT NOT NULL,
    created_unix REAL NOT NULL,
    PRIMARY KEY (session_id, version)
);
"""


_sha256 = file_sha256


def _differences(
    stored: dict[str, Any], given: dict[str, Any], stored_settings: Any, given_settings: Any
) -> str:
    """'name: stored -> given' for every field and setting that differs, or ''."""
    given_settings = json.loads(json.dumps(given_settings, sort_keys=True))
    out = [f"{k}: {stored[k]!r} -> {given[k]!r}" for k in stored if stored[k] != given[k]]
    keys = sorted(set(stored_settings) | set(given_settings))
    out += [
        f"{k}: {stored_settings.get(k)!r} -> {given_settings.get(k)!r}"
        for k in keys
        if stored_settings.get(k) != given_settings.get(k)
    ]
    return "; ".join(out)


@dataclass(frozen=True)
class SessionStatus:
    """What a store holds for one session.

    Attributes
    ----------
    session_id : str
        The session's id.
    completed_trials : int
        Trials with a committed row.
    expected_trials : int
        Trials planned for the session.
    duplicates : int
        Trial indices recorded more than once (0 unless the store was edited by hand).
    corrupt : int
        Recorded trials whose file is missing or whose checksum or size differs.
    orphans : int
        Trial files without a committed row (an interrupted write; redone on resume).
    next_trial : int or None
        The first planned trial not yet completed.
    calibrated : bool
        Whether the session's calibration is recorded.
    invalid : int
        Recorded trials that are invalid, by their flags or an experimenter's annotation
        (:meth:`~soie.data.control_store.ControlRecords.invalid_trials`).
    """

    session_id: str
    completed_trials: int
    expected_trials: int
    duplicates: int
    corrupt: int
    orphans: int
    next_trial: int | None
    calibrated: bool = False
    invalid: int = 0

    def to_dict(self) -> dict[str, Any]:
        """The JSON keys of ``soie session status --json``."""
        return {
            "session_id": self.session_id,
            "completed_trials": self.completed_trials,
            "expected_trials": self.expected_trials,
            "duplicates": self.duplicates,
            "corrupt": self.corrupt,
            "orphans": self.orphans,
            "next_trial": self.next_trial,
            "complete": self.next_trial is None,
            "calibrated": self.calibrated,
            "invalid": self.invalid,
        }


class SessionStore(CalibrationRecords, TrialFiles, ControlRecords):
    """An embedded, crash-safe store of experiment sessions (see the module docstring).

    Parameters
    ----------
    root : path
        The store folder; created if missing.
    """

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        if self.root.exists() and not self.root.is_dir():
            raise InputError(f"--store {self.root} exists and is not a folder")
        self.root.mkdir(parents=True, exist_ok=True)
        self.db_path = self.root / "store.sqlite"
        try:
            with self._connect() as con:
                con.executescript(_SCHEMA + TRIAL_FILES_SCHEMA + CONTROL_SCHEMA)
        except sqlite3.DatabaseError as exc:
            raise InputError(
                f"{self.db_path} is not a soie store ({exc}): use another --store"
            ) from None

    @contextlib.contextmanager
    def _connect(self) -> Iterator[sqlite3.Connection]:
        con = sqlite3.connect(self.db_path, timeout=30.0, isolation_level=None)
        try:
            # WAL and synchronous=FULL: a committed row survives a kill or a power cut.
            con.execute("PRAGMA journal_mode=WAL")
            con.execute("PRAGMA synchronous=FULL")
            con.execute("PRAGMA foreign_keys=ON")
            yield con
        finally:
            con.close()

    # ------------------------------------------------------------------ sessions
    def open_session(
        self,
        session_id: str,
        *,
        protocol: str,
        participant: str,
        seed: int,
        planned: Sequence[dict[str, Any]],
        settings: dict[str, Any] | None = None,
    ) -> None:
        """Create a session with its planned trials, or check an existing one matches.

        Resuming with other settings (another seed, protocol or plan) is refused: the
        randomised order of a session is fixed when it is first created.

        Parameters
        ----------
        session_id : str
            The session's id.
        protocol : str
            Name of the experiment protocol.
        participant : str
            The participant's id.
        seed : int
            Seed of the session's randomised trial order.
        planned : sequence of dict
            One JSON-serialisable spec per planned trial, in trial order.
        settings : dict, optional
            Further JSON-serialisable settings that a resume must match; empty by default.

        Raises
        ------
        InputError
            When the session exists with other settings or another plan.
        """
        # Temp files of a write that was killed before its rename are never data.
        for stale in (self.root / "trials" / session_id).glob(".*.tmp"):
            stale.unlink(missing_ok=True)
        plan_json = [json.dumps(p, sort_keys=True) for p in planned]
        settings_json = json.dumps(settings or {}, sort_keys=True)
        with self._connect() as con:
            row = con.execute(
                "SELECT protocol, participant, seed, settings_json FROM sessions "
                "WHERE session_id=?",
                (session_id,),
            ).fetchone()
            if row is not None:
                differ = _differences(
                    {"protocol": row[0], "participant": row[1], "seed": int(row[2])},
                    {"protocol": protocol, "participant": participant, "seed": int(seed)},
                    json.loads(row[3]),
                    settings or {},
                )
                if differ:
                    raise InputError(
                        f"session {session_id} exists with other settings ({differ}): "
                        "resume with the same command or use a new --store"
                    )
                stored = [
                    r[0]
                    for r in con.execute(
                        "SELECT spec_json FROM planned WHERE session_id=? ORDER BY trial_index",
                        (session_id,),
                    )
                ]
                if stored != plan_json:
                    raise InputError(
                        f"session {session_id} has another trial plan: use a new --store"
                    )
                return
            con.execute("BEGIN IMMEDIATE")
            con.execute(
                "INSERT INTO sessions VALUES (?, ?, ?, ?, ?, ?)",
                (session_id, protocol, participant, int(seed), time.time(), settings_json),
            )
            con.executemany(
                "INSERT INTO planned VALUES (?, ?, ?)",
                [(session_id, i, s) for i, s in enumerate(plan_json)],
            )
            con.execute("COMMIT")

    def sessions(self) -> list[str]:
        """Session ids in the store."""
        with self._connect() as con:
            return [
                r[0] for r in con.execute("SELECT session_id FROM sessions ORDER BY created_unix")
            ]

    def planned(self, session_id: str) -> list[dict[str, Any]]:
        """The planned trial specs, in order.

        Parameters
        ----------
        session_id : str
            The session's id.

        Returns
        -------
        list of dict
            One spec per planned trial; an unknown session raises
            :class:`~soie.InputError`.
        """
        with self._connect() as con:
            rows = con.execute(
                "SELECT spec_json FROM planned WHERE session_id=? ORDER BY trial_index",
                (session_id,),
            ).fetchall()
        if not rows:
            raise InputError(f"no session {session_id!r} in {self.root}: check --participant")
        return [json.loads(r[0]) for r in rows]

    def completed(self, session_id: str) -> set[int]:
        """Indices of the committed trials.

        Parameters
        ----------
        session_id : str
            The session's id.

        Returns
        -------
        set of int
            Trial indices with a committed row (empty for an unknown session).
        """
        with self._connect() as con:
            return {
                int(r[0])
                for r in con.execute(
                    "SELECT trial_index FROM trials WHERE session_id=?", (session_id,)
                )
            }

    def next_trial(self, session_id: str) -> int | None:
        """The first planned trial without a committed row, or None when complete.

        Parameters
        ----------
        session_id : str
            The session's id.

        Returns
        -------
        int or None
            The trial index, or None when every planned trial is recorded.
        """
        done = self.completed(session_id)
        for i in range(len(self.planned(session_id))):
            if i not in done:
                return i
        return None

    def session_settings(self, session_id: str) -> dict[str, Any]:
        """A session's stored seed, participant, protocol and settings.

        Parameters
        ----------
        session_id : str
            The session's id.

        Returns
        -------
        dict
            ``protocol``, ``participant``, ``seed`` and ``settings`` (a dict); an unknown
            session raises :class:`~soie.InputError`.
        """
        with self._connect() as con:
            row = con.execute(
                "SELECT protocol, participant, seed, settings_json FROM sessions "
                "WHERE session_id=?",
                (session_id,),
            ).fetchone()
        if row is None:
            raise InputError(f"no session {session_id!r} in {self.root}: check --participant")
        return {
            "protocol": row[0],
            "participant": row[1],
            "seed": int(row[2]),
            "settings": json.loads(row[3]),
        }

    # ------------------------------------------------------------------ trials
    def trial_path(self, session_id: str, index: int) -> Path:
        """Where trial ``index``'s Parquet file lives.

        Parameters
        ----------
        session_id : str
            The session's id.
        index : int
            Trial index (0-based, in plan order).

        Returns
        -------
        Path
            ``root/trials/<session_id>/<index:05d>.parquet`` (it may not exist yet).
        """
        return self.root / "trials" / session_id / f"{index:05d}.parquet"

    def record_trial(
        self,
        session_id: str,
        index: int,
        timeseries: pd.DataFrame,
        *,
        measures: dict[str, Any] | None = None,
        flags: dict[str, Any] | None = None,
        emg: pd.DataFrame | None = None,
        frames: pd.DataFrame | None = None,
    ) -> None:
        """Record one completed trial: the file atomically, then its row in one commit.

        Parameters
        ----------
        session_id : str
            The session's id.
        index : int
            Trial index (0-based, in plan order); a recorded index raises
            :class:`~soie.InputError`.
        timeseries : pandas.DataFrame
            The trial's time series, written to Parquet without its index.
        measures : dict, optional
            Per-trial measures (numbers), stored as JSON.
        flags : dict, optional
            Per-trial flags, stored as JSON; they appear as ``flag_<name>`` columns of
            :meth:`trial_table`.
        emg : pandas.DataFrame, optional
            The trial's EMG on LSL's clock (``<index>.emg.parquet``, committed with the
            trial's row; :meth:`~soie.data.trial_files.TrialFiles.read_trial_emg`).
        frames : pandas.DataFrame, optional
            The display's flips during the trial (``<index>.frames.parquet``, committed
            with the trial's row; :meth:`~soie.data.trial_files.TrialFiles.read_trial_frames`).
        """
        if index in self.completed(session_id):
            raise InputError(f"trial {index} of session {session_id} is already recorded")
        path = self.trial_path(session_id, index)
        with atomic_path(path) as tmp:
            timeseries.to_parquet(tmp, index=False)
        digest = _sha256(path)
        beside = {"trial_emg": emg, "trial_frames": frames}
        rows = self.write_trial_files(
            path, session_id, index, {k: v for k, v in beside.items() if v is not None}
        )
        with self._connect() as con:
            con.execute("BEGIN IMMEDIATE")
            for table, row in rows:
                con.execute(f"INSERT OR REPLACE INTO {table} VALUES (?, ?, ?, ?, ?)", row)
            con.execute(
                "INSERT INTO trials VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    session_id,
                    int(index),
                    str(path.relative_to(self.root)),
                    digest,
                    path.stat().st_size,
                    len(timeseries),
                    json.dumps(measures or {}, sort_keys=True, default=float),
                    json.dumps(flags or {}, sort_keys=True, default=str),
                    time.time(),
                ),
            )
            con.execute("COMMIT")

    def read_trial(self, session_id: str, index: int) -> pd.DataFrame:
        """A recorded trial's time series, checked against its checksum.

        Parameters
        ----------
        session_id : str
            The session's id.
        index : int
            Trial index (0-based, in plan order).

        Returns
        -------
        pandas.DataFrame
            The time series; a trial not recorded, or whose file is missing or does not
            match its SHA-256, raises :class:`~soie.InputError`.
        """
        with self._connect() as con:
            row = con.execute(
                "SELECT path, sha256 FROM trials WHERE session_id=? AND trial_index=?",
                (session_id, int(index)),
            ).fetchone()
        if row is None:
            raise InputError(f"trial {index} of session {session_id} is not recorded")
        path = self.root / row[0]
        if not path.exists() or _sha256(path) != row[1]:
            raise InputError(
                f"trial {index} of session {session_id} is corrupt: its file does not match"
            )
        return pd.read_parquet(path)

    def trial_table(self, session_id: str) -> pd.DataFrame:
        """One row per recorded trial: index, planned spec, measures and flags.

        Parameters
        ----------
        session_id : str
            The session's id.

        Returns
        -------
        pandas.DataFrame
            Columns ``session_id``, ``trial_index``, ``n_samples``, the planned spec's
            keys, the measures and ``flag_<name>`` for each flag.
        """
        plan = self.planned(session_id)
        with self._connect() as con:
            rows = con.execute(
                "SELECT trial_index, measures_json, flags_json, n_rows FROM trials "
                "WHERE session_id=? ORDER BY trial_index",
                (session_id,),
            ).fetchall()
        recs = []
        for idx, mj, fj, n_rows in rows:
            rec: dict[str, Any] = {
                "session_id": session_id,
                "trial_index": int(idx),
                "n_samples": int(n_rows),
            }
            rec.update(plan[int(idx)])
            rec.update(json.loads(mj))
            rec.update({f"flag_{k}": v for k, v in json.loads(fj).items()})
            recs.append(rec)
        return pd.DataFrame(recs)

    def status(self, session_id: str) -> SessionStatus:
        """Counts of completed, expected, duplicate, corrupt and orphan trials.

        Parameters
        ----------
        session_id : str
            The session's id.

        Returns
        -------
        SessionStatus
            The counts and the next trial to run.
        """
        expected = len(self.planned(session_id))
        with self._connect() as con:
            rows = con.execute(
                "SELECT trial_index, path, sha256, n_bytes FROM trials WHERE session_id=?",
                (session_id,),
            ).fetchall()
        indices = [int(r[0]) for r in rows]
        duplicates = len(indices) - len(set(indices))
        corrupt = 0
        for _, rel, digest, n_bytes in rows:
            p = self.root / rel
            if not p.exists() or p.stat().st_size != n_bytes or _sha256(p) != digest:
                corrupt += 1
        recorded = {str(self.root / r[1]) for r in rows}
        folder = self.root / "trials" / session_id
        found = folder.glob("*.parquet") if folder.exists() else iter(())
        beside = tuple(TRIAL_FILE_SUFFIXES.values())
        files = {str(p) for p in found if not p.name.endswith(beside)}
        orphans = len(files - recorded)
        done = set(indices)
        nxt = next((i for i in range(expected) if i not in done), None)
        return SessionStatus(
            session_id=session_id,
            completed_trials=len(done),
            expected_trials=expected,
            duplicates=duplicates,
            corrupt=corrupt,
            orphans=orphans,
            next_trial=nxt,
            calibrated=self.calibration(session_id) is not None,
            invalid=len(self.invalid_trials(session_id)),
        )
