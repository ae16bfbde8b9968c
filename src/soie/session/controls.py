"""The runner's side of the experimenter's controls, and the session's liveness record.

Every ``soie session run`` keeps, from its start to its end, a :class:`SessionControls`:

- a thread that beats the store's liveness record every
  :data:`soie.data.control_store.HEARTBEAT_S` (pid, state, live channel, trial, streams), so
  that a console can find the session and see that it is alive;
- the same thread reads the session's control channel (:class:`soie.data.control.ControlChannel`)
  every :data:`POLL_S` and acts on each control through the session's
  :class:`soie.session.state.SessionMachine`: pause (after the current trial), resume, abort
  (which also sets ``SessionControls.stop``, the stop flag the 1 kHz loop of a device
  trial is given, and ends a simulated trial's replay), invalidate (an annotation appended to
  the current trial once it is recorded). A control given in a state where it is not valid
  (:data:`soie.data.control.VALID_IN`) is refused. Each control, done or refused, is written
  to the store with its answer (:meth:`soie.data.control_store.ControlRecords.record_control`)
  and answered on the channel.

The runner asks :meth:`SessionControls.go_on` between trials: a session paused from a console
waits there (beating) until it is resumed or aborted; any other pause (the participant's
screen lost, a confirmed Esc) ends the run as before, to be resumed by running the command
again. Nothing here changes a trial: a session runs the same with or without a console.
"""

from __future__ import annotations

import threading
import time
from typing import Any

from soie.data.control import VALID_IN, ControlChannel, ControlMessage
from soie.data.control_store import HEARTBEAT_S
from soie.data.store import SessionStore
from soie.session.feed import SessionFeed

__all__ = ["ABORTED", "CONSOLE", "POLL_S", "SessionControls"]

#: How often the control channel is read, s.
POLL_S = 0.05
#: The pause reason of a control from a console starts with this.
CONSOLE = "console"
#: Why a trial cut short by an abort is invalid.
ABORTED = "aborted by the experimenter"


class SessionControls:
    """The controls and the liveness record of one session run (module docstring).

    Parameters
    ----------
    store : SessionStore
        The session's store.
    session_id : str
        The session's id.
    feed : SessionFeed
        The session's live channel and state machine.
    streams : dict, optional
        The session's LSL stream names, for the liveness record (``emg``, ``markers``).

    Attributes
    ----------
    stop : threading.Event
        The stop flag: set by an abort; the runner gives it to a device trial's 1 kHz loop
        (:func:`soie.device.loop.run_loop`'s ``stop``).
    """

    def __init__(
        self,
        store: SessionStore,
        session_id: str,
        feed: SessionFeed,
        *,
        streams: dict[str, Any] | None = None,
    ) -> None:
        self.store = store
        self.session_id = session_id
        self.feed = feed
        self.machine = feed.machine
        self.channel = ControlChannel(store.root, session_id)
        self.streams = dict(streams or {})
        self.stop = threading.Event()
        self._pending: dict[int, list[ControlMessage]] = {}
        self._lock = threading.Lock()
        self._done = threading.Event()
        self._thread: threading.Thread | None = None
        self._cut = False

    # ------------------------------------------------------------------ lifetime
    def start(self) -> SessionControls:
        """Refuse what an earlier run left in the inbox, write the first heartbeat, then beat
        and poll from a thread."""
        # A control sent to an earlier run of this session (killed before it answered, or
        # a console that died before withdrawing it) is not for this one: an old abort
        # must not end a resumed session.
        for name, _, _ in self.channel.take():
            self.channel.answer(
                name, ok=False, message="sent to an earlier run of the session", state="idle"
            )
        self._beat(start=True)
        self._thread = threading.Thread(target=self._run, name="soie-controls", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop the thread; the liveness record says ``done``. Idempotent."""
        self._done.set()
        if self._thread is not None:
            self._thread.join(5.0)
            self._thread = None
            self._poll()  # a control sent at the very end is still answered
            self._beat(state="done")

    def __enter__(self) -> SessionControls:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _trial(self) -> int:
        return int(self.feed.writer.state_sample()["trial"])

    def _beat(self, *, state: str | None = None, start: bool = False) -> None:
        self.store.beat(
            self.session_id,
            state=state or self.machine.state,
            channel=self.feed.writer.name,
            trial=self._trial(),
            streams=self.streams,
            start=start,
        )

    def _run(self) -> None:
        last = 0.0
        while not self._done.wait(POLL_S):
            try:
                self._poll()
                if time.monotonic() - last >= HEARTBEAT_S:
                    self._beat()
                    last = time.monotonic()
            except Exception:  # a locked or full store must not end the session: retry
                time.sleep(POLL_S)

    # ------------------------------------------------------------------ controls
    def _poll(self) -> None:
        for name, msg, why in self.channel.take():
            if msg is None:
                self.channel.answer(name, ok=False, message=why, state=self.machine.state)
                continue
            ok, answer = self.apply(msg)
            self.channel.answer(name, ok=ok, message=answer, state=self.machine.state)

    def apply(self, msg: ControlMessage) -> tuple[bool, str]:
        """Carry out one control through the state machine, and record it in the store.

        Parameters
        ----------
        msg : soie.data.control.ControlMessage

        Returns
        -------
        ok : bool
            Whether it was carried out (False: refused in this state).
        answer : str
            What was done, or why not.
        """
        with self._lock:
            state = self.machine.state
            trial = self._trial()
            who = f"{CONSOLE} {msg.console}".strip()
            ok = state in VALID_IN[msg.action]
            if not ok:
                answer = f"cannot {msg.action} a session that is {state}"
            elif msg.action == "pause":
                self.machine.pause(who)
                answer = "pausing after the current trial"
            elif msg.action == "resume":
                self.machine.resume(who)
                answer = "running"
            elif msg.action == "abort":
                self.machine.abort(who)
                self.stop.set()
                answer = "aborting: the current trial is cut short and the session stops"
            elif trial < 0:
                ok, answer = False, "no trial to mark invalid yet"
            elif trial in self.store.completed(self.session_id):
                self._annotate(trial, msg)
                answer = f"trial {trial} marked invalid"
            else:
                self._pending.setdefault(trial, []).append(msg)
                answer = f"trial {trial} will be marked invalid when it is recorded"
            self.store.record_control(
                self.session_id,
                time_s=msg.time_s,
                action=msg.action,
                note=msg.note,
                console=msg.console,
                accepted=ok,
                answer=answer,
                trial=trial,
            )
        return ok, answer

    def _annotate(self, trial: int, msg: ControlMessage) -> None:
        self.store.annotate_invalid(
            self.session_id, trial, note=msg.note, console=msg.console, time_s=msg.time_s
        )

    # ------------------------------------------------------------------ the runner's side
    def go_on(self) -> bool:
        """Between trials: whether to run the next one; waits out a console's pause.

        Returns
        -------
        bool
            True when the session runs on; False when it stops (aborted, or paused by
            someone other than a console).
        """
        m = self.machine
        if m.state == "pausing":  # between trials a pause takes effect at once
            m.trial_ended()
        while m.state == "paused" and (m.pause_reason or "").startswith(CONSOLE):
            # The store first, then the live channel: whoever sees "paused" live finds the
            # store saying so too.
            self._beat()
            self.feed.publish(phase="paused", countdown_s=float("nan"))
            m.wait_until_running(HEARTBEAT_S)
        return m.next_trial()

    def trial_flags(self, flags: dict[str, Any]) -> dict[str, Any]:
        """A trial's flags, invalid when an abort cut it short.

        Parameters
        ----------
        flags : dict
            The trial's flags.
        """
        if not self.stop.is_set():
            return flags
        return flags | {"valid": False, "invalid_reason": ABORTED}

    def trial_recorded(self, index: int) -> None:
        """A trial was committed: append the invalid marks given while it ran.

        Parameters
        ----------
        index : int
            The trial's index.
        """
        with self._lock:
            for msg in self._pending.pop(index, []):
                self._annotate(index, msg)
        self._beat()
