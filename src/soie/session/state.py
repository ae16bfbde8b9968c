"""The session's state machine: running, pausing after the current trial, paused, aborting.

One :class:`SessionMachine` per ``soie session run``; the runner asks it, between trials,
whether to go on (:meth:`SessionMachine.next_trial`), and reports each trial's end
(:meth:`SessionMachine.trial_ended`). Anyone may ask for a change: the experimenter (the
command line, later the console), the participant's screen (Esc) and the session itself
(a lost display). The states and the allowed moves:

=============  ===========================================  ===========================
state          meaning                                      moves
=============  ===========================================  ===========================
``running``    trials follow one another                    ``pause`` -> pausing;
                                                            ``abort`` -> aborting
``pausing``    the current trial ends, then the session     ``trial_ended`` -> paused;
               stops                                        ``resume`` -> running;
                                                            ``abort`` -> aborting
``paused``     no trial runs; the store holds every one     ``resume`` -> running;
               recorded so far                              ``abort`` -> aborting
``aborting``   the current trial is cut short, recorded     (final)
               as invalid, and the session stops
=============  ===========================================  ===========================

A participant's pause request (Esc on the screen) is not a pause: it is *pending*
(``SessionMachine.pending_request``) until the experimenter confirms it
(:meth:`SessionMachine.confirm_request`, which pauses) or dismisses it. The participant's
screen can never end a session by itself.

Every move is kept in ``SessionMachine.history`` (time, from, to, why), and
:attr:`SessionMachine.code` is the state's code on the live channel
(:data:`soie.data.live.SESSION_STATES`). The machine is thread-safe: a console's thread may
call it while the runner's thread runs a trial.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from soie._errors import InputError
from soie.data.live import SESSION_STATES

__all__ = ["STATES", "SessionMachine", "Transition"]

#: The states, in the order of their live-channel codes.
STATES: tuple[str, ...] = SESSION_STATES

_MOVES: dict[str, dict[str, str]] = {
    "pause": {"running": "pausing", "pausing": "pausing", "paused": "paused"},
    "trial_ended": {"pausing": "paused", "running": "running", "aborting": "aborting"},
    "resume": {"pausing": "running", "paused": "running", "running": "running"},
    "abort": {s: "aborting" for s in STATES},
}


@dataclass(frozen=True)
class Transition:
    """One move of the machine.

    Attributes
    ----------
    time_s : float
        ``time.time()`` of the move, s (Unix epoch).
    before, after : str
        The states.
    move : str
        ``pause``, ``trial_ended``, ``resume`` or ``abort``.
    reason : str
        Who or what asked for it (``"experimenter"``, ``"display lost"``, ...).
    """

    time_s: float
    before: str
    after: str
    move: str
    reason: str


class SessionMachine:
    """The state of one session run (module docstring).

    Parameters
    ----------
    on_change : callable, optional
        ``on_change(transition)`` after each move that changes the state (the runner
        publishes the new state on the live channel with it).
    """

    def __init__(self, on_change: Callable[[Transition], None] | None = None) -> None:
        self._state = "running"
        self._lock = threading.Lock()
        self._changed = threading.Condition(self._lock)
        self._on_change = on_change
        self.history: list[Transition] = []
        self.pending_request: str | None = None
        self.pause_reason: str | None = None

    @property
    def state(self) -> str:
        """The current state (a name of :data:`STATES`)."""
        return self._state

    @property
    def code(self) -> int:
        """The current state's code on the live channel."""
        return STATES.index(self._state)

    def _move(self, move: str, reason: str) -> str:
        with self._lock:
            before = self._state
            after = _MOVES[move].get(before)
            if after is None:
                raise InputError(f"a session that is {before} cannot {move.replace('_', ' ')}")
            self._state = after
            if move == "pause" and before == "running":
                self.pause_reason = reason
            if after == "running":
                self.pause_reason = None
            tr = Transition(time.time(), before, after, move, reason)
            if after != before:
                self.history.append(tr)
            self._changed.notify_all()
        if after != before and self._on_change is not None:
            self._on_change(tr)
        return after

    def pause(self, reason: str = "experimenter") -> str:
        """Pause after the current trial (at once between trials).

        Parameters
        ----------
        reason : str
            Who asked, for the record.

        Returns
        -------
        str
            The new state.
        """
        return self._move("pause", reason)

    def resume(self, reason: str = "experimenter") -> str:
        """Go on: a pausing session runs on, a paused one runs its next trial.

        Parameters
        ----------
        reason : str
            Who asked.

        Returns
        -------
        str
            The new state.
        """
        self.pending_request = None
        return self._move("resume", reason)

    def abort(self, reason: str = "experimenter") -> str:
        """Stop the session: the current trial is cut short and recorded invalid.

        Parameters
        ----------
        reason : str
            Who asked.

        Returns
        -------
        str
            ``"aborting"``.
        """
        return self._move("abort", reason)

    def trial_ended(self) -> str:
        """Report a trial's end: a pausing session is now paused.

        Returns
        -------
        str
            The new state.
        """
        return self._move("trial_ended", "trial ended")

    def request(self, what: str = "participant asked for a pause") -> None:
        """A request from the participant's screen, pending until confirmed or dismissed.

        Parameters
        ----------
        what : str
            The request's words, for the experimenter.
        """
        with self._lock:
            self.pending_request = what

    def confirm_request(self) -> str:
        """Confirm the pending request: pause after the current trial.

        Returns
        -------
        str
            The new state.

        Raises
        ------
        soie.InputError
            Nothing is pending.
        """
        what = self.pending_request
        if what is None:
            raise InputError("no pause request is pending")
        self.pending_request = None
        return self.pause(what)

    def dismiss_request(self) -> None:
        """Dismiss the pending request: the session runs on."""
        self.pending_request = None

    def next_trial(self) -> bool:
        """Whether the runner may start its next trial now (only when running)."""
        return self._state == "running"

    def wait_until_running(self, timeout_s: float) -> bool:
        """Block until the state is running (a resume) or aborting, or the timeout.

        Parameters
        ----------
        timeout_s : float
            Longest wait, s.

        Returns
        -------
        bool
            True when running.
        """
        with self._changed:
            self._changed.wait_for(
                lambda: self._state in ("running", "aborting"), timeout=timeout_s
            )
            return self._state == "running"
