"""LSL outlets: the session's markers, the controller state, and a simulated EMG amplifier.

:class:`MarkerOutlet` publishes the session's events (the JSON vocabulary of
:mod:`soie.data.streams`); :class:`StateOutlet` the controller state at the control rate
(:data:`STATE_CHANNELS`); :class:`SimulatedEmgOutlet` streams synthetic EMG
(:func:`synthetic_wrist_emg`, from :func:`soie.analysis.emg.synthetic_emg`) at 1 kHz, for
tests and demos. Every outlet is built through :func:`soie.device.lsl.require_pylsl`, so
liblsl is configured (quiet) first; ``close()`` destroys an outlet, and its inlets then see
the stream lost. liblsl sends from its own threads and drops what it has not sent when the
outlet is destroyed, so an outlet with an inlet lingers up to ``linger_s`` after its last
push before it is destroyed: a recorder would otherwise miss the session's last event
(``calibration_end``, ``session_end``) and the last cycles of the controller state. The
simulated amplifier does not linger (it streams until closed; its inlets test loss).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie.data.frames import DISPLAY_CHANNELS, DISPLAY_STREAM_NAME
from soie.data.streams import MARKER_STREAM_NAME, MARKER_STREAM_TYPE, encode_marker
from soie.device.lsl import local_clock_s, require_pylsl

__all__ = [
    "STATE_CHANNELS",
    "DisplayOutlet",
    "MarkerOutlet",
    "SimulatedEmgOutlet",
    "StateOutlet",
    "synthetic_wrist_emg",
]

FloatArray = NDArray[np.float64]

#: Channels of the controller-state stream, in order: handle angle q (rad), the measured
#: interaction torque tau the controller uses (Nm), impedance lambda (dimensionless), watchdog
#: tripped (1) or not (0).
STATE_CHANNELS: tuple[str, ...] = ("q_rad", "tau_Nm", "lambda", "watchdog_tripped")


class _Outlet:
    """Shared closing and consumer waiting of the outlets."""

    _outlet: Any = None
    name: str = ""
    #: How long after the last push ``close()`` waits while an inlet is connected, s: 0.5 s
    #: covers the sending thread's scheduling delay on a loaded machine (tens of ms) many
    #: times over.
    linger_s: float = 0.5
    _last_push: float = -math.inf

    def have_consumers(self) -> bool:
        """Whether some inlet (a recorder, a viewer) is connected."""
        return bool(self._outlet is not None and self._outlet.have_consumers())

    def wait_for_consumers(self, timeout_s: float) -> bool:
        """Wait until an inlet connects.

        Parameters
        ----------
        timeout_s : float
            Longest wait, s.

        Returns
        -------
        bool
            True when one connected in time.
        """
        return bool(self._outlet is not None and self._outlet.wait_for_consumers(timeout_s))

    def close(self) -> None:
        """Destroy the outlet: its inlets see the stream lost. Idempotent.

        While an inlet is connected, first waits until ``linger_s`` has passed since the
        last push, so that liblsl's sending thread gets to send it.
        """
        wait = self._last_push + self.linger_s - time.monotonic()
        if wait > 0.0 and self.have_consumers():
            time.sleep(wait)
        outlet, self._outlet = self._outlet, None
        del outlet

    def __enter__(self) -> Any:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _live(self) -> Any:
        # Called by every push, just before it: the push's time for the linger.
        if self._outlet is None:
            raise InputError(f"LSL outlet {self.name!r} is closed")
        self._last_push = time.monotonic()
        return self._outlet


class MarkerOutlet(_Outlet):
    """The session's event markers, published on LSL (one string channel, irregular rate).

    Parameters
    ----------
    name : str
        Stream name, :data:`soie.data.streams.MARKER_STREAM_NAME` by default; type
        ``Markers``.
    source_id : str
        LSL source id (lets a recorder tell restarts of the same source apart).
    """

    def __init__(self, name: str = MARKER_STREAM_NAME, *, source_id: str = "") -> None:
        lsl = require_pylsl()
        self.name = name
        rate, fmt = lsl.IRREGULAR_RATE, lsl.cf_string
        info = lsl.StreamInfo(name, MARKER_STREAM_TYPE, 1, rate, fmt, str(source_id))
        self._outlet = lsl.StreamOutlet(info)

    def push(self, event: str, *, timestamp_s: float | None = None, **fields: Any) -> str:
        """Publish one event (:func:`soie.data.streams.encode_marker`).

        Parameters
        ----------
        event : str
            One of :data:`soie.data.streams.EVENTS`.
        timestamp_s : float, optional
            When it happened on the local LSL clock (s); now by default.
        **fields : Any
            The event's fields.

        Returns
        -------
        str
            The marker string sent.
        """
        text = encode_marker(event, **fields)
        self._live().push_sample([text], 0.0 if timestamp_s is None else float(timestamp_s))
        return text


class DisplayOutlet(_Outlet):
    """The participant screen's flips (:data:`soie.data.frames.DISPLAY_CHANNELS`).

    One sample per flip, stamped with the flip's time on the LSL clock; type ``Display``,
    irregular rate, double precision.

    Parameters
    ----------
    name : str
        Stream name (:data:`soie.data.frames.DISPLAY_STREAM_NAME`).
    source_id : str
        LSL source id.
    """

    def __init__(self, name: str = DISPLAY_STREAM_NAME, *, source_id: str = "") -> None:
        lsl = require_pylsl()
        self.name = name
        n = len(DISPLAY_CHANNELS)
        info = lsl.StreamInfo(name, "Display", n, 0.0, lsl.cf_double64, str(source_id))
        info.set_channel_labels(list(DISPLAY_CHANNELS))
        self._outlet = lsl.StreamOutlet(info)

    def push_sample(self, values: list[float], timestamp_s: float) -> None:
        """Publish one flip.

        Parameters
        ----------
        values : list of float, shape (len(DISPLAY_CHANNELS),)
            :data:`soie.data.frames.DISPLAY_CHANNELS`, in order, each in the unit its name
            gives (``_deg``: deg, ``_s``: s); the rest are counts, indices, codes and a flag.
        timestamp_s : float
            The flip's time on the local LSL clock, s.
        """
        self._live().push_sample(values, float(timestamp_s))


class StateOutlet(_Outlet):
    """The controller state at the control rate: :data:`STATE_CHANNELS`, double precision.

    Parameters
    ----------
    name : str
        Stream name; type ``ControllerState``.
    control_period_s : float
        The control period (s): the stream's nominal rate is its inverse (1 kHz by default).
    source_id : str
        LSL source id.
    """

    def __init__(
        self, name: str = "soie-state", *, control_period_s: float = 0.001, source_id: str = ""
    ) -> None:
        if not (math.isfinite(control_period_s) and control_period_s > 0):
            raise InputError(f"control_period_s must be > 0 s, got {control_period_s!r}")
        lsl = require_pylsl()
        self.name = name
        rate = 1.0 / control_period_s
        info = lsl.StreamInfo(name, "ControllerState", 4, rate, lsl.cf_double64, str(source_id))
        info.set_channel_labels(list(STATE_CHANNELS))
        info.set_channel_units(["rad", "Nm", "none", "none"])
        self._outlet = lsl.StreamOutlet(info)

    def push(
        self,
        q_rad: float,
        tau_Nm: float,
        lambda_: float,
        tripped: bool,
        *,
        timestamp_s: float | None = None,
    ) -> None:
        """Publish one control cycle.

        Parameters
        ----------
        q_rad : float
            Handle angle, rad.
        tau_Nm : float
            Measured interaction torque the controller uses, Nm.
        lambda_ : float
            Impedance parameter lambda of the cycle (dimensionless).
        tripped : bool
            Whether the watchdog is tripped (the motor commanded 0 Nm).
        timestamp_s : float, optional
            The cycle's time on the local LSL clock (s); now by default.
        """
        sample = [float(q_rad), float(tau_Nm), float(lambda_), 1.0 if tripped else 0.0]
        self._live().push_sample(sample, 0.0 if timestamp_s is None else float(timestamp_s))

    def push_chunk(self, samples: ArrayLike, timestamps_s: ArrayLike | None = None) -> None:
        """Publish several cycles at once (cheaper from a 1 kHz loop: every 10 ms, say).

        Parameters
        ----------
        samples : array_like, shape (n, 4)
            Rows of :data:`STATE_CHANNELS` (rad, Nm, dimensionless, 0 or 1).
        timestamps_s : array_like, shape (n,), optional
            Each cycle's time on the local LSL clock (s); by default the last is now and the
            others follow the nominal rate.
        """
        x = np.asarray(samples, dtype=float)
        if x.ndim != 2 or x.shape[1] != len(STATE_CHANNELS):
            raise InputError(f"state samples must have shape (n, 4), got {x.shape}")
        if timestamps_s is None:
            self._live().push_chunk(x)
            return
        ts = np.asarray(timestamps_s, dtype=float)
        if ts.shape != (x.shape[0],):
            raise InputError(f"timestamps_s must have shape ({x.shape[0]},), got {ts.shape}")
        self._live().push_chunk(x, ts.tolist())


def synthetic_wrist_emg(duration_s: float, *, fs_hz: float = 1000.0, seed: int = 0) -> FloatArray:
    """Synthetic flexor and extensor EMG of a wrist that co-contracts slowly.

    Activations ``0.05 + 0.04 (1 + sin(2 pi 0.25 t))`` (flexor) and ``0.05 + 0.04 (1 +
    cos(2 pi 0.25 t))`` (extensor), made EMG by :func:`soie.analysis.emg.synthetic_emg`.

    Parameters
    ----------
    duration_s : float
        Length, s (> 0.1).
    fs_hz : float
        Sampling rate, Hz.
    seed : int
        Seed of the noise.

    Returns
    -------
    ndarray, shape (round(duration_s fs_hz), 2)
        Flexor and extensor EMG, mV.
    """
    # Imported here: the screen's process streams its flips from this module and needs
    # neither scipy nor pandas, which soie.analysis.emg imports.
    from soie.analysis.emg import synthetic_emg

    if not (math.isfinite(duration_s) and duration_s > 0.1):
        raise InputError(f"duration_s must be > 0.1 s, got {duration_s!r}")
    t = np.arange(round(duration_s * fs_hz)) / fs_hz
    phase = 2 * np.pi * 0.25 * t
    act = np.stack([0.05 + 0.04 * (1 + np.sin(phase)), 0.05 + 0.04 * (1 + np.cos(phase))])
    return np.ascontiguousarray(synthetic_emg(act, fs_hz, seed).T)


class SimulatedEmgOutlet(_Outlet):
    """An LSL EMG stream of known samples, for tests and demos (type ``EMG``, 2 channels or more).

    Sample ``k`` is stamped ``t0 + k / fs_hz`` on the local LSL clock, ``t0`` the time of the
    first push. :meth:`SimulatedEmgOutlet.push` sends the next samples at once;
    :meth:`SimulatedEmgOutlet.start` streams them in real time from a thread;
    :meth:`SimulatedEmgOutlet.close` kills the stream mid-way (its inlets see it lost).

    Parameters
    ----------
    name : str
        Stream name.
    emg_mV : array_like, shape (n, c), optional
        The samples to send, c >= 2 channels (flexor, extensor, ...; mV); by default
        :func:`synthetic_wrist_emg` of `duration_s` (2 channels).
    fs_hz : float
        Nominal rate, Hz (1 kHz).
    duration_s : float
        Length of the default samples, s.
    seed : int
        Seed of the default samples.
    labels : sequence of str, optional
        Channel labels, one per channel; ``("FCR", "ECRL")`` for 2 channels, ``ch0``,
        ``ch1``, ... for more.

    Attributes
    ----------
    emg_mV : ndarray, shape (n, c)
        Everything this outlet will send, mV.
    sent : int
        Samples sent so far.
    """

    #: Closing it stands for an amplifier lost mid-stream: at once.
    linger_s = 0.0

    def __init__(
        self,
        name: str,
        emg_mV: ArrayLike | None = None,
        *,
        fs_hz: float = 1000.0,
        duration_s: float = 10.0,
        seed: int = 0,
        labels: Sequence[str] | None = None,
    ) -> None:
        data = synthetic_wrist_emg(duration_s, fs_hz=fs_hz, seed=seed) if emg_mV is None else emg_mV
        self.emg_mV = np.ascontiguousarray(data, dtype=float)
        if self.emg_mV.ndim != 2 or self.emg_mV.shape[1] < 2:
            raise InputError(f"emg_mV must have shape (n, c >= 2), got {self.emg_mV.shape}")
        c = self.emg_mV.shape[1]
        if labels is None:
            labels = ("FCR", "ECRL") if c == 2 else tuple(f"ch{i}" for i in range(c))
        if len(labels) != c:
            raise InputError(f"labels must name the {c} channels, got {len(labels)}")
        lsl = require_pylsl()
        self.name = name
        self.fs_hz = float(fs_hz)
        self.sent = 0
        self._t0: float | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        info = lsl.StreamInfo(name, "EMG", c, self.fs_hz, lsl.cf_double64, "")
        info.set_channel_labels(list(labels))
        info.set_channel_units(["mV"] * c)
        self._outlet = lsl.StreamOutlet(info)

    def push(self, n_samples: int | None = None) -> int:
        """Send the next samples now (all that are left by default).

        Parameters
        ----------
        n_samples : int, optional
            How many.

        Returns
        -------
        int
            How many were sent (fewer at the end of the data).
        """
        with self._lock:
            outlet = self._live()
            if self._t0 is None:
                self._t0 = local_clock_s()
            left = self.emg_mV.shape[0] - self.sent
            n = left if n_samples is None else max(0, min(int(n_samples), left))
            if n:
                k = np.arange(self.sent, self.sent + n)
                outlet.push_chunk(self.emg_mV[k], (self._t0 + k / self.fs_hz).tolist())
                self.sent += n
            return n

    def start(self, chunk_s: float = 0.01) -> None:
        """Stream the samples in real time from a thread, `chunk_s` at a time.

        Parameters
        ----------
        chunk_s : float
            Time between pushes, s.
        """
        if self._thread is not None:
            return
        self._stop.clear()

        def run() -> None:
            start = time.monotonic()
            while not self._stop.is_set() and self.sent < self.emg_mV.shape[0]:
                due = int((time.monotonic() - start) * self.fs_hz) + 1
                try:
                    self.push(due - self.sent)
                except InputError:
                    return  # closed under us
                self._stop.wait(chunk_s)

        self._thread = threading.Thread(target=run, name=f"lsl-sim-{self.name}", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the streaming thread (the outlet stays open)."""
        self._stop.set()
        thread, self._thread = self._thread, None
        if thread is not None:
            thread.join(timeout=5.0)

    def close(self) -> None:
        """Stop streaming and destroy the outlet: inlets see the stream lost. Idempotent."""
        self.stop()
        with self._lock:
            super().close()
