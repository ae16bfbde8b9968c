"""The controls an experimenter sends a running session: their format and their channel.

Below both the session runner (:mod:`soie.session.controls`) and the console
(:mod:`soie.console`), so that neither imports the other.

Format
    A control is one JSON object, ``{"action": ..., "note": ...}``, with ``action`` one of
    :data:`CONTROL_ACTIONS` and ``note`` a string of at most :data:`NOTE_MAX` characters
    (:func:`parse_control` checks it). The sender adds its *console id*, the first 16 hex
    digits of the SHA-256 of its token (:func:`console_id`): the token itself is never
    written anywhere.
Validity
    A control is valid only in some session states (:data:`VALID_IN`, names of
    :data:`soie.data.live.SESSION_STATES`): pause while running, resume while pausing or
    paused, abort and invalidate in any state but aborting. The console enables its buttons
    by it, and the runner refuses a control given in another state.
Channel
    A folder of files in the store, ``DIR/control/<session>/``. The sender writes each
    control atomically (temp file, rename) as ``inbox/<ns>-<console>-<n>.json``
    (:meth:`ControlChannel.send`); the runner reads the inbox in name order (the sending
    time first), acts, and writes its answer, ``{"ok": bool, "message": str, "state": str}``,
    atomically as ``replies/<same name>`` before deleting the request
    (:meth:`ControlChannel.take`, :meth:`ControlChannel.answer`). The sender may wait for
    the answer (:meth:`ControlChannel.wait_reply`). Files, not a socket: nothing listens,
    either side may die at any moment without harming the other, and a request sent while
    the runner is between two polls is read at the next.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from soie._errors import InputError
from soie._io import atomic_path

__all__ = [
    "CONTROL_ACTIONS",
    "NOTE_MAX",
    "VALID_IN",
    "ControlChannel",
    "ControlMessage",
    "console_id",
    "parse_control",
    "valid_actions",
]

#: The controls, in the order the console shows them.
CONTROL_ACTIONS: tuple[str, ...] = ("pause", "resume", "abort", "invalidate")
#: Longest note, characters.
NOTE_MAX = 1000
#: The session states (:data:`soie.data.live.SESSION_STATES`) in which each control is valid.
VALID_IN: dict[str, frozenset[str]] = {
    "pause": frozenset({"running"}),
    "resume": frozenset({"pausing", "paused"}),
    "abort": frozenset({"running", "pausing", "paused"}),
    "invalidate": frozenset({"running", "pausing", "paused"}),
}
_counter = itertools.count()


def console_id(token: str) -> str:
    """The id of the console holding ``token``: 16 hex digits of its SHA-256.

    Parameters
    ----------
    token : str
        The console's secret token.
    """
    return hashlib.sha256(token.encode()).hexdigest()[:16]


def valid_actions(state: str) -> list[str]:
    """The controls valid in a session state, in :data:`CONTROL_ACTIONS` order.

    Parameters
    ----------
    state : str
        A session state (``running``, ``pausing``, ``paused``, ``aborting``) or anything
        else (no session: nothing is valid).
    """
    return [a for a in CONTROL_ACTIONS if state in VALID_IN[a]]


@dataclass(frozen=True)
class ControlMessage:
    """One control as sent.

    Attributes
    ----------
    action : str
        One of :data:`CONTROL_ACTIONS`.
    note : str
        The experimenter's note (may be empty).
    console : str
        The sender's :func:`console_id`.
    time_s : float
        When it was sent, ``time.time()``, s.
    """

    action: str
    note: str
    console: str
    time_s: float

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of the channel."""
        return {
            "action": self.action,
            "note": self.note,
            "console": self.console,
            "time_s": self.time_s,
        }


def parse_control(obj: Any, *, console: str = "", time_s: float | None = None) -> ControlMessage:
    """Check a control's JSON object and make it a message.

    Parameters
    ----------
    obj : Any
        The decoded JSON: ``{"action": str, "note": str}`` (``note`` optional).
    console : str
        The sender's console id.
    time_s : float, optional
        The sending time (now by default), s.

    Returns
    -------
    ControlMessage

    Raises
    ------
    soie.InputError
        Not an object, an unknown action, a note that is not a string or too long, or
        another key.
    """
    if not isinstance(obj, dict):
        raise InputError('a control is a JSON object {"action": ..., "note": ...}')
    extra = sorted(set(obj) - {"action", "note"})
    if extra:
        raise InputError(f"a control has only action and note, not {', '.join(extra)}")
    action = obj.get("action")
    if action not in CONTROL_ACTIONS:
        raise InputError(f"action must be one of {', '.join(CONTROL_ACTIONS)}, got {action!r}")
    note = obj.get("note", "")
    if not isinstance(note, str):
        raise InputError("note must be a string")
    if len(note) > NOTE_MAX:
        raise InputError(f"note is longer than {NOTE_MAX} characters")
    return ControlMessage(
        str(action), note, str(console), time.time() if time_s is None else float(time_s)
    )


class ControlChannel:
    """The control folder of one session in a store (module docstring).

    Parameters
    ----------
    root : path
        The store folder.
    session_id : str
        The session's id.
    """

    def __init__(self, root: str | Path, session_id: str) -> None:
        self.folder = Path(root) / "control" / session_id
        self.inbox = self.folder / "inbox"
        self.replies = self.folder / "replies"

    def send(self, msg: ControlMessage) -> str:
        """Write a control into the inbox; returns its name (for :meth:`wait_reply`).

        Parameters
        ----------
        msg : ControlMessage
        """
        self.inbox.mkdir(parents=True, exist_ok=True)
        name = f"{time.time_ns():020d}-{msg.console or 'local'}-{os.getpid()}-{next(_counter)}"
        with atomic_path(self.inbox / f"{name}.json") as tmp:
            tmp.write_text(json.dumps(msg.to_dict()))
        return name

    def take(self) -> list[tuple[str, ControlMessage | None, str]]:
        """The controls waiting in the inbox, oldest first.

        Returns
        -------
        list of (str, ControlMessage or None, str)
            Name, message (None when the file is not a valid control) and, for an invalid
            one, why.
        """
        if not self.inbox.is_dir():
            return []
        out: list[tuple[str, ControlMessage | None, str]] = []
        for path in sorted(self.inbox.glob("*.json")):
            try:
                d = json.loads(path.read_text())
                msg = parse_control(
                    {k: d[k] for k in ("action", "note") if k in d},
                    console=str(d.get("console", "")),
                    time_s=float(d.get("time_s", time.time())),
                )
                out.append((path.stem, msg, ""))
            except (OSError, ValueError, TypeError, InputError) as exc:
                out.append((path.stem, None, str(exc)))
        return out

    def answer(self, name: str, *, ok: bool, message: str, state: str) -> None:
        """Write the answer to request ``name``, then remove the request.

        Parameters
        ----------
        name : str
            The request's name.
        ok : bool
            Whether it was carried out.
        message : str
            What was done, or why not.
        state : str
            The session's state after it.
        """
        self.replies.mkdir(parents=True, exist_ok=True)
        with atomic_path(self.replies / f"{name}.json") as tmp:
            tmp.write_text(json.dumps({"ok": ok, "message": message, "state": state}))
        (self.inbox / f"{name}.json").unlink(missing_ok=True)

    def wait_reply(self, name: str, timeout_s: float = 3.0) -> dict[str, Any] | None:
        """Wait for the runner's answer to request ``name`` (None: none in time).

        Parameters
        ----------
        name : str
            What :meth:`send` returned.
        timeout_s : float
            Longest wait, s.
        """
        path = self.replies / f"{name}.json"
        deadline = time.monotonic() + timeout_s
        while True:
            if path.is_file():
                try:
                    reply: dict[str, Any] = json.loads(path.read_text())
                except (OSError, ValueError):
                    reply = {}
                if reply:
                    path.unlink(missing_ok=True)
                    return reply
            if time.monotonic() >= deadline:
                return None
            time.sleep(0.02)

    def withdraw(self, name: str) -> bool:
        """Remove an unanswered request; False when the runner already took it.

        Parameters
        ----------
        name : str
            What :meth:`send` returned.
        """
        try:
            (self.inbox / f"{name}.json").unlink()
        except FileNotFoundError:
            return False
        return True
