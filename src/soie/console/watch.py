"""What the console watches: the store, the session's live channel and its LSL streams.

A :class:`SessionWatch` runs one thread that

- reads the store's liveness record every :data:`LIVENESS_S`
  (:meth:`soie.data.control_store.ControlRecords.liveness`: the session with the newest
  heartbeat), and opens that session's live channel (:class:`soie.data.live.LiveReader`),
  again whenever another session starts; with no live session it shows the store's last
  state;
- samples the live channel every :data:`SAMPLE_S` (100 Hz), keeping each new state sample
  (a new ``cycle``) of the last :data:`KEEP_S` in a ring: what the traces draw;
- reads the store's counts, controls and device-link flags every :data:`STORE_S`.

The session's LSL streams are watched by :class:`soie.console.streams.LslWatch`: its EMG
stream (named in the liveness record) and the marker stream. Nothing here writes to the
session: the console's controls go through :class:`soie.data.control.ControlChannel`.
"""

from __future__ import annotations

import collections
import math
import threading
import time
from typing import Any

from soie.console.streams import LslWatch
from soie.data.control import valid_actions
from soie.data.live import LiveReader, phase_name, state_name
from soie.data.store import SessionStore
from soie.data.streams import MARKER_STREAM_NAME

__all__ = ["KEEP_S", "LIVENESS_S", "SAMPLE_S", "STORE_S", "TRACE_FIELDS", "SessionWatch"]

#: The live channel's sampling period, s.
SAMPLE_S = 0.01
#: How often the liveness record is read, s.
LIVENESS_S = 0.25
#: How often the store's counts are read, s.
STORE_S = 0.5
#: History kept for the traces, s.
KEEP_S = 10.0
#: The traces: live-channel field -> name in a ``samples`` message.
TRACE_FIELDS: dict[str, str] = {
    "target_deg": "target_deg",
    "robot_deg": "robot_deg",
    "human_deg": "human_deg",
    "torque_Nm": "torque_Nm",
    "lambda_": "lambda",
}
_LOG_MAX = 200


def _num(x: Any) -> float | None:
    """A JSON number, or None for NaN and infinities."""
    v = float(x)
    return v if math.isfinite(v) else None


class SessionWatch:
    """The console's model of the session in a store (module docstring).

    Parameters
    ----------
    store : SessionStore
        The store.
    lsl : bool
        Watch the session's LSL streams (EMG, markers).
    """

    def __init__(self, store: SessionStore, *, lsl: bool = True) -> None:
        self.store = store
        self.lsl = lsl
        self._lock = threading.Lock()
        self._done = threading.Event()
        self.samples: collections.deque[tuple[float, dict[str, float]]] = collections.deque()
        self.live: dict[str, Any] | None = None
        self.sample: dict[str, Any] = {}
        self.back: dict[str, Any] = {}
        self.counts: dict[str, Any] = {}
        self.planned: list[dict[str, Any]] = []
        self.link: dict[str, int] = {}
        self.log: collections.deque[dict[str, Any]] = collections.deque(maxlen=_LOG_MAX)
        self._reader: LiveReader | None = None
        self._emg: LslWatch | None = None
        self._markers: LslWatch | None = None
        self._marker_at = -math.inf
        self._last_state = ""
        self._emg_status = ""
        self._n_controls = 0
        self._sid: str | None = None
        self._seen: set[int] | None = None
        self._thread = threading.Thread(target=self._run, name="console-watch", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ the thread
    def close(self) -> None:
        """Stop watching; close the channel and the stream watches."""
        self._done.set()
        self._thread.join(3.0)
        for w in (self._emg, self._markers):
            if w is not None:
                w.close()
        if self._reader is not None:
            self._reader.close()

    def _run(self) -> None:
        t_live = t_store = 0.0
        while not self._done.wait(SAMPLE_S):
            now = time.monotonic()
            try:
                if now - t_live >= LIVENESS_S:
                    t_live = now
                    self._read_liveness()
                if now - t_store >= STORE_S:
                    t_store = now
                    self._read_store()
                self._read_channel()
            except Exception as exc:  # a store being written, a channel going away
                self.note("warning", f"console: {type(exc).__name__}: {exc}")
                time.sleep(0.2)

    def note(self, kind: str, text: str) -> None:
        """Add a line to the log.

        Parameters
        ----------
        kind : {"marker", "warning", "info", "control"}
        text : str
        """
        with self._lock:
            self.log.append({"time_unix": time.time(), "kind": kind, "text": text})

    def _read_liveness(self) -> None:
        live = self.store.liveness()
        channel = live["channel"] if live and live["alive"] else ""
        current = self._reader.name if self._reader is not None else ""
        if channel != current:
            if self._reader is not None:
                self._reader.close()
                self._reader = None
            if channel:
                try:
                    self._reader = LiveReader(channel)
                    self.note("info", f"attached to session {live['session_id'] if live else ''}")
                except Exception:
                    self._reader = None
        if live and live["session_id"] != (self.live or {}).get("session_id"):
            self.planned = self.store.planned(live["session_id"])
        if live and self.lsl:
            emg = str((live.get("streams") or {}).get("emg") or "")
            name = emg.split(":", 1)[1] if emg.startswith("lsl:") else ""
            if name and (self._emg is None or self._emg.name != name):
                self._emg = LslWatch(name, "emg", keep_s=KEEP_S)
            markers = (live.get("streams") or {}).get("markers") or MARKER_STREAM_NAME
            if name and self._markers is None and live["alive"]:  # markers come with EMG
                self._markers = LslWatch(str(markers), "markers")
        state = live["state"] if live else "none"
        if live and state != self._last_state:
            if self._last_state:
                self.note("info", f"session {state}")
            self._last_state = state
        with self._lock:
            self.live = live

    def _read_store(self) -> None:
        live = self.live
        if live is None:
            return
        sid = live["session_id"]
        if sid != self._sid:  # another session: its own log from now on
            self._sid, self._n_controls, self._seen = sid, 0, None
        st = self.store.status(sid).to_dict()
        ctl = self.store.controls(sid)
        for c in ctl[self._n_controls :]:
            verdict = "done" if c["accepted"] else "refused"
            note = f" ({c['note']})" if c["note"] else ""
            self.note("control", f"{c['action']}{note}: {verdict}: {c['answer']}")
        self._n_controls = len(ctl)
        link: dict[str, int] = {}
        table = self.store.trial_table(sid)
        for col in table.columns if not table.empty else ():
            key = str(col)
            if key.startswith("flag_link_") or key == "flag_watchdog_trips":
                link[key[5:]] = int(table[col].fillna(0).astype(float).sum())
        self._log_trials(table)
        with self._lock:
            self.counts = st
            self.link = link

    def _log_trials(self, table: Any) -> None:
        """A line per trial recorded since the watch began; a warning for a bad one."""
        rows = table.to_dict(orient="records") if not table.empty else []
        done = {int(r["trial_index"]) for r in rows}
        if self._seen is None:  # what was there before is not news
            self._seen = done
            return
        for r in rows:
            i = int(r["trial_index"])
            if i in self._seen:
                continue
            self._seen.add(i)
            if r.get("flag_valid") in (False,):  # a numpy or a Python bool
                self.note("warning", f"trial {i + 1} invalid: {r.get('flag_invalid_reason')}")
            elif r.get("flag_device_fault") in (True,):
                self.note("warning", f"trial {i + 1} recorded: device fault")
            else:
                self.note("info", f"trial {i + 1} recorded")

    def _read_channel(self) -> None:
        self._read_streams()
        reader = self._reader
        if reader is None:
            return
        s = reader.state_sample()
        back = reader.back_sample()
        with self._lock:
            self.back = back
            if s["cycle"] != self.sample.get("cycle") and s["cycle"] >= 0:
                stamp = float(s["stamp_s"])
                self.samples.append((stamp, {k: float(s[k]) for k in TRACE_FIELDS}))
                while self.samples and self.samples[0][0] < stamp - KEEP_S:
                    self.samples.popleft()
            self.sample = s

    def _read_streams(self) -> None:
        if self._markers is not None:
            for stamp, text in self._markers.markers_since(self._marker_at):
                self._marker_at = stamp
                self.note("marker", text)
        if self._emg is not None:
            status = self._emg.health()["status"]
            if status != self._emg_status:
                if status == "lost" or (status == "present" and self._emg_status == "lost"):
                    self.note("warning", f"EMG stream {self._emg.name}: {status}")
                self._emg_status = status

    # ------------------------------------------------------------------ views
    def state(self) -> dict[str, Any]:
        """The session view: the keys of ``GET /api/state``.

        Returns
        -------
        dict
            ``session_id``, ``participant``, ``phase``, ``trial_index``, ``trials_total``,
            ``block``, ``controller``, ``condition``, ``countdown_s``, ``store`` (completed,
            expected, invalid, corrupt), ``streams`` (one health row per stream), and
            ``state``, ``alive``, ``recording``, ``valid_actions``, ``log``.
        """
        with self._lock:
            live, s, back = self.live, dict(self.sample), dict(self.back)
            counts, link, log = dict(self.counts), dict(self.link), list(self.log)
        alive = bool(live and live["alive"])
        state = live["state"] if live else "none"
        if alive and s:
            state = state_name(int(s["session_state"]))
        trial = int(s["trial"]) if alive and s else int(live["trial"]) if live else -1
        spec = self.planned[trial] if 0 <= trial < len(self.planned) else {}
        phase = phase_name(int(s["phase"])) if alive and s else ("done" if live else "none")
        return {
            "session_id": live["session_id"] if live else None,
            "participant": spec.get("participant_id") or (live or {}).get("session_id"),
            "phase": phase,
            "trial_index": trial if trial >= 0 else None,
            "trials_total": counts.get("expected_trials", len(self.planned) or None),
            "block": spec.get("block"),
            "controller": spec.get("controller"),
            "condition": spec.get("condition"),
            "countdown_s": _num(s["countdown_s"]) if alive and s else None,
            "store": {
                "completed": counts.get("completed_trials", 0),
                "expected": counts.get("expected_trials", 0),
                "invalid": counts.get("invalid", 0),
                "corrupt": counts.get("corrupt", 0),
            },
            "streams": self._streams(alive, back, link),
            "state": state,
            "alive": alive,
            "recording": alive and state in ("running", "pausing"),
            "valid_actions": valid_actions(state) if alive else [],
            "log": log[-50:],
        }

    def _streams(
        self, alive: bool, back: dict[str, Any], link: dict[str, int]
    ) -> list[dict[str, Any]]:
        rows: list[dict[str, Any]] = []
        if self._emg is not None:
            h = self._emg.health()
            rows.append({"stream": "emg"} | {k: _clean(v) for k, v in h.items()})
        else:
            rows.append({"stream": "emg", "name": None, "status": "none"})
        device: dict[str, Any] = {"stream": "device", "status": "link" if link else "sim"}
        for k in ("link_lost", "link_malformed", "link_late", "watchdog_trips"):
            device[k.removeprefix("link_")] = int(link.get(k, 0))
        rows.append(device)
        if alive and int(back.get("pid", 0)) > 0:
            closed = bool(back.get("closed"))
            rows.append(
                {
                    "stream": "display",
                    "status": "lost" if closed else "present",
                    "frames": int(back.get("frames", 0)),
                    "dropped": int(back.get("dropped", 0)),
                    "refresh_hz": _num(back.get("refresh_hz", math.nan)),
                }
            )
        else:
            rows.append({"stream": "display", "status": "none"})
        return rows

    def samples_since(self, stamp_s: float, emg_s: float = -math.inf) -> dict[str, Any]:
        """The ``samples`` message: the trace samples newer than ``stamp_s``.

        Parameters
        ----------
        stamp_s : float
            LSL clock, s (``-inf``: all kept).
        emg_s : float
            The same for the EMG envelopes, s.

        Returns
        -------
        dict
            ``type`` (``"samples"``), ``t`` (stamps, s) and one list per trace
            (:data:`TRACE_FIELDS`), plus ``emg`` (``t``, ``flexor``, ``extensor``) when
            there is EMG; ``last`` and ``emg_last`` are the newest stamps sent.
        """
        with self._lock:
            rows = [r for r in self.samples if r[0] > stamp_s]
        out: dict[str, Any] = {"type": "samples", "t": [r[0] for r in rows]}
        for k, name in TRACE_FIELDS.items():
            out[name] = [_num(r[1][k]) for r in rows]
        out["last"] = rows[-1][0] if rows else _num(stamp_s)
        if self._emg is not None:
            env = self._emg.envelope_since(emg_s)
            out["emg"] = {
                "t": [e[0] for e in env],
                "flexor": [e[1] for e in env],
                "extensor": [e[2] for e in env],
            }
            out["emg_last"] = env[-1][0] if env else _num(emg_s)
        return out


def _clean(v: Any) -> Any:
    return _num(v) if isinstance(v, float) else v
