"""The live session state: the newest per-cycle sample in shared memory, and a back channel.

A session publishes, once per control cycle, what a participant's screen or an
experimenter's console needs to draw it: the stamp (LSL clock, ``pylsl.local_clock``),
the target, the robot's and the human's handle angles, the interaction torque, lambda, the
protocol phase and its countdown, the trial with its visual condition and dot seed, the
session's state and, during the calibration, the requested and the measured torque. The
channel is named :data:`LIVE_CHANNEL` (``soie-live``); one shared-memory segment per
session, named ``soie-live-<pid>-<n>`` by the writer (:class:`LiveWriter`) and opened by
name by any number of readers (:class:`LiveReader`), in this process or another.

Layout (version :data:`LIVE_VERSION`)
    One ``multiprocessing.shared_memory.SharedMemory`` block holding three records,
    each behind its own sequence counter (a *seqlock*):

    - the **state**, written by the session (:data:`STATE_DTYPE`, the fields above);
    - the **trial's dots**, written by the session once per trial before its first cycle
      (:data:`DOTS_MAX` spawns of angle, angular velocity and vertical offset; the dots the
      participant sees are :class:`soie.sim.visual.CloudTrials` built from them);
    - the **back channel**, written by the display (:data:`BACK_DTYPE`): its process id,
      frames and dropped frames so far, its measured refresh, the stamp of its last flip and
      of the state sample that flip showed, and a *pause request* counter that Esc raises
      (the session writes it only to reset it before a display starts, and to mark a lost
      one closed once its process is ended).

    A writer makes the counter odd, writes the record, makes it even. A reader copies the
    record between two reads of the counter and keeps the copy only if both reads agree and
    are even, so a torn sample is never returned; it never waits on the writer (no lock): if
    a write is in flight at every one of a few tries, it returns the last whole copy this
    reader took, however old. A record is tens of bytes and a write takes microseconds, so
    a retry is rare.
    Counters are 64-bit, read and written with aligned stores (x86 and ARM64 keep them
    whole); CPython executes the writes in program order.

Phases and session states are small integers (:data:`PHASES`, :data:`SESSION_STATES`);
:func:`phase_name` and :func:`state_name` turn them back into names. The channel carries
nothing that names the robot's controller: a participant's screen cannot show it.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import os
import time
from collections.abc import Mapping
from multiprocessing import resource_tracker, shared_memory
from typing import Any

import numpy as np

from soie._errors import InputError

__all__ = [
    "BACK_DTYPE",
    "DOTS_MAX",
    "LIVE_CHANNEL",
    "LIVE_VERSION",
    "PHASES",
    "SESSION_STATES",
    "STATE_DTYPE",
    "VISUALS",
    "LiveReader",
    "LiveWriter",
    "clock_s",
    "phase_code",
    "phase_name",
    "state_name",
]

#: The channel's name (the shared-memory segment's prefix).
LIVE_CHANNEL = "soie-live"
#: Version of the layout below; a reader refuses another.
LIVE_VERSION = 1
#: The protocol's phases, by code (index): what the screen draws.
PHASES: tuple[str, ...] = (
    "idle",
    "calibration",
    "rest",
    "gate",
    "countdown",
    "trial",
    "score",
    "condition_change",
    "paused",
    "done",
)
#: The session states of :class:`soie.session.state.SessionMachine`, by code.
SESSION_STATES: tuple[str, ...] = ("running", "pausing", "paused", "aborting")
#: The visual feedback of a trial, by code: none (a solo trial's target is the disk too).
VISUALS: tuple[str, ...] = ("none", "sharp", "noisy")
#: Most dot spawns a trial can carry (a 20 s trial of the paper's cloud needs 209).
DOTS_MAX = 1024

#: One state sample. Angles in deg, torques in Nm, times in s; ``nan`` where unknown.
STATE_DTYPE = np.dtype(
    [
        ("stamp_s", "f8"),  # LSL clock of the sample
        ("cycle", "i8"),  # the session's cycle counter (monotonic)
        ("target_deg", "f8"),
        ("robot_deg", "f8"),
        ("human_deg", "f8"),  # the participant's handle: the cursor
        ("torque_Nm", "f8"),  # the measured interaction torque
        ("lambda_", "f8"),  # the trial's impedance parameter (dimensionless)
        ("phase", "i8"),  # a code of PHASES
        ("countdown_s", "f8"),  # time left in the phase's countdown, s
        ("trial", "i8"),  # the trial's index in the session (-1: none)
        ("trial_time_s", "f8"),  # time from the trial's start, s
        ("trial_duration_s", "f8"),
        ("solo", "i8"),  # 1 in a solo trial
        ("visual", "i8"),  # a code of VISUALS
        ("dot_seed", "i8"),  # SeedSequence(dot_seed, spawn_key=dot_key) drew the dots
        ("dot_key0", "i8"),
        ("dot_key1", "i8"),
        ("dot_key2", "i8"),
        ("session_state", "i8"),  # a code of SESSION_STATES
        ("requested_Nm", "f8"),  # calibration: the requested torque (signed: + flexion)
        ("measured_Nm", "f8"),  # calibration: the device's measured torque
        ("score_deg", "f8"),  # the last trial's RMS tracking error, deg
        ("centre_tolerance_deg", "f8"),  # the start gate's half-width, deg
        ("display_stop", "i8"),  # 1: the display closes its window and exits
    ]
)
#: The display's back channel.
BACK_DTYPE = np.dtype(
    [
        ("pid", "i8"),
        ("frames", "i8"),
        ("dropped", "i8"),
        ("refresh_hz", "f8"),
        ("flip_stamp_s", "f8"),  # LSL clock of the last flip
        ("shown_stamp_s", "f8"),  # stamp of the state sample that flip showed
        ("pause_requests", "i8"),  # raised by one at each Esc
        ("closed", "i8"),  # 1 once the window was closed
    ]
)
_DOTS_DTYPE = np.dtype(
    [
        ("trial", "i8"),
        ("n", "i8"),
        ("duration_s", "f8"),
        ("angle_deg", "f8", (DOTS_MAX,)),
        ("velocity_deg_s", "f8", (DOTS_MAX,)),
        ("vertical_mm", "f8", (DOTS_MAX,)),
    ]
)
_HEADER = np.dtype([("magic", "i8"), ("version", "i8"), ("writer_pid", "i8")])
_MAGIC = 0x736F69656C697665  # "soielive"
_TRIES = 8
_counter = itertools.count()


def _offsets() -> tuple[int, int, int, int]:
    """Byte offsets of the three (counter, record) pairs and the total size (8-aligned)."""

    def up(n: int) -> int:
        return (n + 7) // 8 * 8

    state = _HEADER.itemsize
    dots = up(state + 8 + STATE_DTYPE.itemsize)
    back = up(dots + 8 + _DOTS_DTYPE.itemsize)
    return state, dots, back, up(back + 8 + BACK_DTYPE.itemsize)


_lsl_clock: Any = None


def clock_s() -> float:
    """The LSL clock, s: ``pylsl.local_clock`` (``time.monotonic`` without pylsl).

    On Linux both read ``CLOCK_MONOTONIC`` (liblsl's ``steady_clock``), so the fallback is
    the same clock; elsewhere a stamp is on LSL's clock only with pylsl installed.
    """
    global _lsl_clock
    if _lsl_clock is None:
        try:
            import pylsl

            _lsl_clock = pylsl.local_clock
        except Exception:  # pylsl or its liblsl missing: the same clock on Linux
            _lsl_clock = time.monotonic
    return float(_lsl_clock())


def phase_code(name: str) -> int:
    """The code of a phase name (:data:`PHASES`).

    Parameters
    ----------
    name : str
    """
    try:
        return PHASES.index(name)
    except ValueError:
        raise InputError(f"unknown phase {name!r}: one of {', '.join(PHASES)}") from None


def phase_name(code: int) -> str:
    """The name of a phase code (``"?"`` for an unknown code).

    Parameters
    ----------
    code : int
    """
    return PHASES[code] if 0 <= int(code) < len(PHASES) else "?"


def state_name(code: int) -> str:
    """The name of a session-state code (``"?"`` for an unknown code).

    Parameters
    ----------
    code : int
    """
    return SESSION_STATES[code] if 0 <= int(code) < len(SESSION_STATES) else "?"


class _Slot:
    """One seqlocked record at ``offset`` of a buffer: counter (int64), then the record."""

    def __init__(self, buf: memoryview, offset: int, dtype: np.dtype) -> None:
        self.seq = np.ndarray((1,), np.int64, buf, offset)
        self.rec = np.ndarray((1,), dtype, buf, offset + 8)
        self.last = np.zeros(1, dtype)
        self.retries = 0

    def write(self, values: Mapping[str, Any]) -> None:
        self.seq[0] += 1  # odd: a write is in flight
        rec = self.rec[0]
        for k, v in values.items():
            rec[k] = v
        self.seq[0] += 1

    def write_orphaned(self, values: Mapping[str, Any]) -> None:
        """Write after the slot's writer died, perhaps in the middle of a write.

        A counter left odd by the dead writer is made even first, so that readers take
        this write as whole.
        """
        if int(self.seq[0]) & 1:
            self.seq[0] += 1
        self.write(values)

    def write_array(self, arr: np.ndarray) -> None:
        self.seq[0] += 1
        self.rec[0] = arr
        self.seq[0] += 1

    def read(self) -> tuple[np.ndarray, bool]:
        """A consistent copy and whether it is fresh (False: the previous copy)."""
        for _ in range(_TRIES):
            s1 = int(self.seq[0])
            if s1 & 1:
                self.retries += 1
                continue
            copy = self.rec.copy()
            if int(self.seq[0]) == s1:
                self.last = copy
                return copy, True
            self.retries += 1
        return self.last, False


class _Channel:
    def __init__(self, shm: shared_memory.SharedMemory) -> None:
        self._shm = shm
        buf = shm.buf
        assert buf is not None
        s, d, b, _ = _offsets()
        self.header = np.ndarray((1,), _HEADER, buf, 0)
        self.state = _Slot(buf, s, STATE_DTYPE)
        self.dots = _Slot(buf, d, _DOTS_DTYPE)
        self.back = _Slot(buf, b, BACK_DTYPE)

    @property
    def name(self) -> str:
        """The shared-memory segment's name: what a reader opens."""
        return str(self._shm.name)

    def state_sample(self) -> dict[str, Any]:
        """The newest state sample as a dict of Python values."""
        rec, _ = self.state.read()
        return {k: rec[k][0].item() for k in STATE_DTYPE.names or ()}

    def back_sample(self) -> dict[str, Any]:
        """The display's newest back-channel record as a dict of Python values."""
        rec, _ = self.back.read()
        return {k: rec[k][0].item() for k in BACK_DTYPE.names or ()}

    def trial_dots(self) -> dict[str, Any] | None:
        """The dots of the trial last published (arrays of ``n`` spawns), or None."""
        rec, _ = self.dots.read()
        n = int(rec["n"][0])
        if n <= 0 or int(rec["trial"][0]) < 0:
            return None
        return {
            "trial": int(rec["trial"][0]),
            "duration_s": float(rec["duration_s"][0]),
            "angle_deg": rec["angle_deg"][0][:n].copy(),
            "velocity_deg_s": rec["velocity_deg_s"][0][:n].copy(),
            "vertical_mm": rec["vertical_mm"][0][:n].copy(),
        }

    def _release(self) -> None:
        # The numpy views pin the buffer: drop them before closing.
        for name in ("header", "state", "dots", "back"):
            self.__dict__.pop(name, None)
        self._shm.close()


class LiveWriter(_Channel):
    """The session's end of the channel: creates the segment and writes the state.

    Parameters
    ----------
    name : str, optional
        The segment's name (default ``soie-live-<pid>-<n>``).

    Notes
    -----
    The writer owns the segment: :meth:`close` unlinks it. Only one process writes the
    state and the dots (the session), only one at a time the back channel (the display;
    the session before it starts and after it is ended).
    """

    def __init__(self, name: str | None = None) -> None:
        size = _offsets()[3]
        nm = name or f"{LIVE_CHANNEL}-{os.getpid()}-{next(_counter)}"
        shm = shared_memory.SharedMemory(name=nm, create=True, size=size)
        assert shm.buf is not None
        shm.buf[:size] = bytes(size)
        super().__init__(shm)
        self.header[0] = (_MAGIC, LIVE_VERSION, os.getpid())
        blank: dict[str, Any] = {
            k: (math.nan if STATE_DTYPE[k].kind == "f" else 0) for k in STATE_DTYPE.names or ()
        }
        blank.update(trial=-1, cycle=-1)
        self._local = np.zeros(1, STATE_DTYPE)
        for k, v in blank.items():
            self._local[0][k] = v
        self.state.write_array(self._local[0])
        self.dots.write({"trial": -1, "n": 0})

    def publish(self, **fields: Any) -> None:
        """Write one state sample: the fields given, the others as last published.

        Parameters
        ----------
        **fields : Any
            Fields of :data:`STATE_DTYPE` (``phase`` may be a name of :data:`PHASES`).
        """
        if "phase" in fields and isinstance(fields["phase"], str):
            fields["phase"] = phase_code(fields["phase"])
        rec = self._local[0]
        for k, v in fields.items():
            rec[k] = v
        self.state.write_array(rec)

    def publish_dots(
        self,
        trial: int,
        angle_deg: np.ndarray,
        velocity_deg_s: np.ndarray,
        vertical_mm: np.ndarray,
        duration_s: float,
    ) -> None:
        """Write a trial's dot spawns (before its first state sample).

        Parameters
        ----------
        trial : int
            The trial's index.
        angle_deg, velocity_deg_s, vertical_mm : ndarray, shape (n_spawns,)
            Of :class:`soie.sim.visual.CloudTrials` (one trial's row), deg, deg/s, mm.
        duration_s : float
            The trial length the dots cover, s.
        """
        n = int(np.size(angle_deg))
        if n > DOTS_MAX:
            raise InputError(f"a trial of {n} dot spawns exceeds the channel's {DOTS_MAX}")
        rec = np.zeros(1, _DOTS_DTYPE)[0]
        rec["trial"], rec["n"], rec["duration_s"] = trial, n, duration_s
        rec["angle_deg"][:n] = angle_deg
        rec["velocity_deg_s"][:n] = velocity_deg_s
        rec["vertical_mm"][:n] = vertical_mm
        self.dots.write_array(rec)

    def close(self) -> None:
        """Close and unlink the segment. Idempotent."""
        shm = self._shm
        if "state" in self.__dict__:
            self._release()
            try:
                shm.unlink()
            except FileNotFoundError:
                pass


class LiveReader(_Channel):
    """A reader of a session's channel, by the segment's name; writes the back channel.

    Parameters
    ----------
    name : str
        the writer's ``name``.

    Raises
    ------
    soie.InputError
        No such segment, or one of another layout version.
    """

    def __init__(self, name: str) -> None:
        try:
            shm = shared_memory.SharedMemory(name=name, create=False)
        except FileNotFoundError:
            raise InputError(f"no live session channel {name!r}") from None
        super().__init__(shm)
        if int(self.header["writer_pid"][0]) != os.getpid():
            # Before Python 3.13 every opener registers the segment with its resource
            # tracker, which would unlink it when this (reading) process exits: only the
            # writer owns it.
            with contextlib.suppress(Exception):
                resource_tracker.unregister(getattr(shm, "_name", "/" + name), "shared_memory")
        magic, version = int(self.header["magic"][0]), int(self.header["version"][0])
        if magic != _MAGIC or version != LIVE_VERSION:
            self._release()
            raise InputError(f"{name!r} is not a version-{LIVE_VERSION} live session channel")
        self._back: dict[str, Any] = self.back_sample()

    def report(self, **fields: Any) -> None:
        """Write the display's back-channel record: the fields given, the others kept.

        Parameters
        ----------
        **fields : Any
            Fields of :data:`BACK_DTYPE`.
        """
        self._back.update(fields)
        self.back.write(self._back)

    def request_pause(self) -> None:
        """Raise the pause-request counter (Esc): the session asks for confirmation."""
        self.report(pause_requests=int(self._back["pause_requests"]) + 1)

    def close(self) -> None:
        """Close the segment (the writer unlinks it). Idempotent."""
        if "state" in self.__dict__:
            self._release()
