"""What a session store keeps for a console: liveness, controls, invalid-trial annotations.

Mixed into :class:`soie.data.store.SessionStore`. Three tables:

``liveness``
    One row per session: the process that runs it (``pid``, ``host``), when it started,
    its *heartbeat* (``time.time()`` of its newest beat, every
    :data:`HEARTBEAT_S`), its state (a session state of :data:`soie.data.live.SESSION_STATES`,
    or ``done`` once the run ended), the name of its live channel
    (:class:`soie.data.live.LiveReader`), the trial it is at and its streams (JSON: the EMG
    stream's name, the marker stream's). A console reads it to find and watch the session;
    a heartbeat older than :data:`STALE_S` means nobody runs the session any more.
``controls``
    One row per control received (:mod:`soie.data.control`): its time, action, note, the
    id of the console that sent it (a hash of its token), whether it was carried out and
    the answer, the trial it concerned. Only appended.
``annotations``
    One row per trial marked invalid by the experimenter: the trial, the note, the console,
    the time. Only appended: a committed trial's row and file are never rewritten, and a
    trial is invalid when its own flags say so (``valid`` false) or an annotation does.
"""

from __future__ import annotations

import json
import os
import socket
import sqlite3
import time
from contextlib import AbstractContextManager
from typing import Any

__all__ = ["CONTROL_SCHEMA", "HEARTBEAT_S", "STALE_S", "ControlRecords"]

#: Beat period of a running session's liveness record, s.
HEARTBEAT_S = 0.5
#: A heartbeat older than this is a session nobody runs, s.
STALE_S = 3.0

#: The tables' SQL.
CONTROL_SCHEMA = """
CREATE TABLE IF NOT EXISTS liveness (
    session_id TEXT PRIMARY KEY REFERENCES sessions(session_id),
    pid INTEGER NOT NULL,
    host TEXT NOT NULL,
    started_unix REAL NOT NULL,
    heartbeat_unix REAL NOT NULL,
    state TEXT NOT NULL,
    channel TEXT NOT NULL,
    trial INTEGER NOT NULL,
    streams_json TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS controls (
    session_id TEXT NOT NULL REFERENCES sessions(session_id),
    time_unix REAL NOT NULL,
    action TEXT NOT NULL,
    note TEXT NOT NULL,
    console_id TEXT NOT NULL,
    accepted INTEGER NOT NULL,
    answer TEXT NOT NULL,
    trial INTEGER NOT NULL
);
CREATE TABLE IF NOT EXISTS annotations (
    session_id TEXT NOT NULL REFERENCES sessions(session_id),
    trial_index INTEGER NOT NULL,
    kind TEXT NOT NULL,
    note TEXT NOT NULL,
    console_id TEXT NOT NULL,
    time_unix REAL NOT NULL
);
"""


class ControlRecords:
    """The liveness, control and annotation methods of :class:`soie.data.store.SessionStore`."""

    def _connect(self) -> AbstractContextManager[sqlite3.Connection]:
        raise NotImplementedError

    # ------------------------------------------------------------------ liveness
    def beat(
        self,
        session_id: str,
        *,
        state: str,
        channel: str = "",
        trial: int = -1,
        streams: dict[str, Any] | None = None,
        start: bool = False,
    ) -> None:
        """Write this process's liveness record of a session (its heartbeat: now).

        Parameters
        ----------
        session_id : str
            The session's id (it must exist).
        state : str
            The session's state, or ``"done"``.
        channel : str
            The live channel's segment name.
        trial : int
            The trial the session is at (-1: none).
        streams : dict, optional
            The session's LSL stream names (JSON).
        start : bool
            A new run: its start time is now (otherwise the record's is kept).
        """
        now = time.time()
        with self._connect() as con:
            row = con.execute(
                "SELECT started_unix FROM liveness WHERE session_id=?", (session_id,)
            ).fetchone()
            started = now if start or row is None else float(row[0])
            con.execute(
                "INSERT OR REPLACE INTO liveness VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    session_id,
                    os.getpid(),
                    socket.gethostname(),
                    started,
                    now,
                    state,
                    channel,
                    int(trial),
                    json.dumps(streams or {}, sort_keys=True),
                ),
            )

    def liveness(self, session_id: str | None = None) -> dict[str, Any] | None:
        """A session's liveness record (the newest heartbeat's without an id), or None.

        Parameters
        ----------
        session_id : str, optional
            The session; None: the session with the newest heartbeat.

        Returns
        -------
        dict or None
            ``session_id``, ``pid``, ``host``, ``started_unix``, ``heartbeat_unix``,
            ``state``, ``channel``, ``trial``, ``streams`` and ``alive`` (a heartbeat newer
            than :data:`STALE_S` and not ``done``).
        """
        sql = "SELECT * FROM liveness "
        sql += "WHERE session_id=?" if session_id else "ORDER BY heartbeat_unix DESC LIMIT 1"
        with self._connect() as con:
            row = con.execute(sql, (session_id,) if session_id else ()).fetchone()
        if row is None:
            return None
        keys = ("session_id", "pid", "host", "started_unix", "heartbeat_unix", "state")
        out: dict[str, Any] = dict(zip(keys, row[:6], strict=True))
        out.update(channel=row[6], trial=int(row[7]), streams=json.loads(row[8]))
        out["alive"] = out["state"] != "done" and time.time() - out["heartbeat_unix"] < STALE_S
        return out

    # ------------------------------------------------------------------ controls
    def record_control(
        self,
        session_id: str,
        *,
        time_s: float,
        action: str,
        note: str,
        console: str,
        accepted: bool,
        answer: str,
        trial: int = -1,
    ) -> None:
        """Append one control to the session's record.

        Parameters
        ----------
        session_id : str
            The session's id.
        time_s : float
            When it was sent, ``time.time()``, s.
        action, note, console : str
            The control (:class:`soie.data.control.ControlMessage`).
        accepted : bool
            Whether the runner carried it out.
        answer : str
            What was done, or why not.
        trial : int
            The trial it concerned (-1: none).
        """
        with self._connect() as con:
            con.execute(
                "INSERT INTO controls VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (session_id, time_s, action, note, console, int(accepted), answer, int(trial)),
            )

    def controls(self, session_id: str) -> list[dict[str, Any]]:
        """The session's controls in the order received.

        Parameters
        ----------
        session_id : str
            The session's id.

        Returns
        -------
        list of dict
            ``time_unix``, ``action``, ``note``, ``console_id``, ``accepted``, ``answer``,
            ``trial``.
        """
        with self._connect() as con:
            rows = con.execute(
                "SELECT time_unix, action, note, console_id, accepted, answer, trial "
                "FROM controls WHERE session_id=? ORDER BY rowid",
                (session_id,),
            ).fetchall()
        keys = ("time_unix", "action", "note", "console_id", "accepted", "answer", "trial")
        return [dict(zip(keys, (*r[:4], bool(r[4]), r[5], int(r[6])), strict=True)) for r in rows]

    # ------------------------------------------------------------------ annotations
    def annotate_invalid(
        self, session_id: str, trial: int, *, note: str, console: str, time_s: float
    ) -> None:
        """Append an annotation: trial ``trial`` is invalid (its record stays as it is).

        Parameters
        ----------
        session_id : str
            The session's id.
        trial : int
            The trial's index.
        note : str
            Why.
        console : str
            The console id that marked it.
        time_s : float
            When, s.
        """
        with self._connect() as con:
            con.execute(
                "INSERT INTO annotations VALUES (?, ?, 'invalid', ?, ?, ?)",
                (session_id, int(trial), note, console, time_s),
            )

    def annotations(self, session_id: str) -> list[dict[str, Any]]:
        """The session's annotations in order (``trial_index``, ``kind``, ``note``, ...).

        Parameters
        ----------
        session_id : str
            The session's id.
        """
        with self._connect() as con:
            rows = con.execute(
                "SELECT trial_index, kind, note, console_id, time_unix FROM annotations "
                "WHERE session_id=? ORDER BY rowid",
                (session_id,),
            ).fetchall()
        keys = ("trial_index", "kind", "note", "console_id", "time_unix")
        return [dict(zip(keys, r, strict=True)) for r in rows]

    def invalid_trials(self, session_id: str) -> set[int]:
        """Recorded trials that are invalid: by their flags or by an annotation.

        Parameters
        ----------
        session_id : str
            The session's id.
        """
        with self._connect() as con:
            rows = con.execute(
                "SELECT trial_index, flags_json FROM trials WHERE session_id=?", (session_id,)
            ).fetchall()
            marked = {
                int(r[0])
                for r in con.execute(
                    "SELECT trial_index FROM annotations WHERE session_id=? AND kind='invalid'",
                    (session_id,),
                )
            }
        done = {int(i) for i, _ in rows}
        flagged = {int(i) for i, fj in rows if json.loads(fj).get("valid", True) is False}
        return flagged | (marked & done)

    def control_view(self, session_id: str) -> dict[str, Any]:
        """What ``soie session status --json`` adds: ``paused``, ``aborted``, ``controls``.

        ``paused``: the session's run is paused (its liveness record says so and its
        heartbeat is fresh). ``aborted``: an abort was carried out in this session.

        Parameters
        ----------
        session_id : str
            The session's id.
        """
        live = self.liveness(session_id)
        ctl = self.controls(session_id)
        return {
            "paused": bool(live and live["alive"] and live["state"] == "paused"),
            "aborted": any(c["action"] == "abort" and c["accepted"] for c in ctl),
            "controls": ctl,
        }
