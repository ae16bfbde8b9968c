"""The console's view of the session's LSL streams: EMG health and envelopes, markers.

Each :class:`LslWatch` runs one thread that resolves a stream by name (again every
:data:`RESOLVE_S` while it is absent), pulls its samples as they come and keeps what the
console shows:

- its health: present or lost (no sample for :data:`LOST_S`, so a lost stream shows within
  a second), the measured rate against the nominal one (the samples whose own stamps lie
  within :data:`RATE_WINDOW_S` of the newest one, per second: a late or bunched read of
  the inlet does not change it), the age of the newest sample (LSL clock, with the inlet's
  time correction), and the samples missing (the samples due at the nominal rate from the
  first sample to the newest, minus the samples received: samples still on their way to a
  reader that lags are not missing; once the stream is lost, those due up to now, so a
  stream that stopped shows its missing samples grow with its age; never below 0);
- for an EMG stream, the envelopes of its first two channels: the mean absolute value over
  each :data:`ENVELOPE_S` block, as ``(stamp_s, flexor, extensor)`` rows;
- for a marker stream, its markers as ``(stamp_s, text)``.

Without pylsl (the ``lsl`` extra) a watch reports the stream ``unavailable``.
"""

from __future__ import annotations

import bisect
import collections
import math
import threading
import time
from typing import Any

__all__ = ["CONNECT_S", "ENVELOPE_S", "LOST_S", "RATE_WINDOW_S", "RESOLVE_S", "LslWatch"]

#: No sample for this long: the stream is lost, s.
LOST_S = 0.5
#: The window of the measured rate, s.
RATE_WINDOW_S = 2.0
#: Block of the EMG envelope (mean absolute value), s.
ENVELOPE_S = 0.05
#: How often an absent stream is looked for, s.
RESOLVE_S = 1.0
#: How long a resolved stream's full description may take to come, s.
CONNECT_S = 5.0


class LslWatch:
    """Watch one LSL stream by name from a thread (module docstring).

    Parameters
    ----------
    name : str
        The stream's name.
    kind : {"emg", "markers"}
        What it carries.
    keep_s : float
        How much envelope history is kept, s.
    """

    def __init__(self, name: str, kind: str = "emg", keep_s: float = 10.0) -> None:
        self.name = name
        self.kind = kind
        self._lock = threading.Lock()
        self._done = threading.Event()
        self.nominal_hz = math.nan
        self.received = 0
        self._first: float | None = None
        self._newest = math.nan
        self._chunks: collections.deque[list[float]] = collections.deque()  # their stamps
        self.envelope: collections.deque[tuple[float, float, float]] = collections.deque(
            maxlen=max(1, int(keep_s / ENVELOPE_S) + 1)
        )
        self.markers: collections.deque[tuple[float, str]] = collections.deque(maxlen=200)
        self.available = True
        self.found = False
        self._clock: Any = time.monotonic
        self._thread = threading.Thread(target=self._run, name=f"console-{name}", daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Stop the thread."""
        self._done.set()
        self._thread.join(3.0)

    def _run(self) -> None:
        try:
            import pylsl
        except Exception:  # no pylsl or no liblsl
            self.available = False
            return
        self._clock = pylsl.local_clock
        inlet = None
        while not self._done.is_set():
            if inlet is None:
                found = pylsl.resolve_byprop("name", self.name, 1, RESOLVE_S)
                if not found:
                    continue
                try:
                    inlet = pylsl.StreamInlet(found[0], max_buflen=30)
                    info = inlet.info(timeout=CONNECT_S)
                except RuntimeError:  # pylsl's lost or timed out: it went since the resolve
                    inlet = None
                    self._done.wait(0.1)
                    continue
                self.nominal_hz = float(info.nominal_srate()) or math.nan
                self.found = True
                offset = 0.0
                try:
                    offset = float(inlet.time_correction(timeout=1.0))
                except Exception:  # no answer in time: the clocks are the same machine's
                    offset = 0.0
            try:
                data, stamps = inlet.pull_chunk(timeout=0.05)
            except Exception:  # the outlet went away
                inlet = None
                continue
            if stamps:
                self._take(data, [float(s) + offset for s in stamps])

    def _take(self, data: list[Any], stamps: list[float]) -> None:
        with self._lock:
            if self._first is None:
                self._first = stamps[0]
            self.received += len(stamps)
            self._newest = stamps[-1]
            self._chunks.append(stamps)
            while self._chunks and self._chunks[0][-1] <= stamps[-1] - RATE_WINDOW_S:
                self._chunks.popleft()  # none of its samples is in the window any more
            if self.kind == "markers":
                for s, row in zip(stamps, data, strict=False):
                    self.markers.append((s, str(row[0])))
                return
            step = max(1, round(ENVELOPE_S * (self.nominal_hz if self.nominal_hz > 0 else 1e3)))
            for i in range(0, len(stamps), step):
                block = data[i : i + step]
                f = sum(abs(float(r[0])) for r in block) / len(block)
                e = sum(abs(float(r[1])) for r in block) / len(block) if len(block[0]) > 1 else 0.0
                self.envelope.append((stamps[min(i + step, len(stamps)) - 1], f, e))

    def health(self) -> dict[str, Any]:
        """The stream's health row.

        Returns
        -------
        dict
            ``name``, ``status`` (``present``, ``lost``, ``absent``: never seen,
            ``unavailable``: no pylsl), ``rate_hz`` and ``nominal_hz`` (Hz), ``age_s`` (of
            the newest sample, s), ``missing`` (samples) and ``received``.
        """
        with self._lock:
            now = float(self._clock())
            age = now - self._newest if math.isfinite(self._newest) else math.nan
            present = age < LOST_S
            # the samples stamped in (newest - window, newest]; a chunk's stamps ascend
            cut = self._newest - RATE_WINDOW_S
            n_win = sum(len(c) - bisect.bisect_right(c, cut) for c in self._chunks)
            rate = n_win / RATE_WINDOW_S
            missing = 0
            if self._first is not None and self.nominal_hz > 0:
                end = self._newest if present else now
                expected = round((end - self._first) * self.nominal_hz) + 1  # the first too
                missing = max(0, expected - self.received)
        if not self.available:
            status = "unavailable"
        elif not self.found:
            status = "absent"
        else:
            status = "present" if present else "lost"
        return {
            "name": self.name,
            "status": status,
            "rate_hz": rate if status == "present" else 0.0,
            "nominal_hz": self.nominal_hz,
            "age_s": age,
            "missing": int(missing),
            "received": int(self.received),
        }

    def envelope_since(self, stamp_s: float) -> list[tuple[float, float, float]]:
        """The envelope rows newer than ``stamp_s`` (LSL clock, s).

        Parameters
        ----------
        stamp_s : float
        """
        with self._lock:
            return [r for r in self.envelope if r[0] > stamp_s]

    def markers_since(self, stamp_s: float) -> list[tuple[float, str]]:
        """The markers newer than ``stamp_s`` (LSL clock, s).

        Parameters
        ----------
        stamp_s : float
        """
        with self._lock:
            return [m for m in self.markers if m[0] > stamp_s]
