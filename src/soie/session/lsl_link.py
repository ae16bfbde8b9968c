"""A session on Lab Streaming Layer: EMG in during the trials, markers and state out.

With ``soie session run ... --emg lsl:NAME [--emg-channels F,E]`` the session opens an
:class:`soie.device.lsl.EmgInlet` (``recover=False``) on that stream and a reader thread
pulls it without blocking the trials. Each trial's EMG (the samples whose LSL timestamps
fall in the trial) is recorded with the trial in the store
(:meth:`soie.data.store.SessionStore.record_trial`'s ``emg``), on LSL's clock; the trial's
device samples get ``lsl_time_s``, stamped from ``pylsl.local_clock`` at the trial's start
(on a device, its control loop's start, after the device's reset: :class:`TrialState`).
The session also publishes a marker stream (:class:`soie.device.lsl_outlets.MarkerOutlet`:
session, participant, calibration phases, trial start and end with condition and
controller) and a controller-state stream (:class:`soie.device.lsl_outlets.StateOutlet`:
q, tau, lambda, watchdog) with one sample per control cycle, live during the trials
(:class:`TrialState`). The calibration holds are recorded from the same stream
(:meth:`LslSession.calibrate`).

A lost EMG stream
    The trial during which the EMG outlet went away is recorded with ``valid`` False and
    ``invalid_reason`` (the :class:`soie.device.lsl.StreamLost` message) in its flags, and
    the EMG it did receive; the session then stops (``stopped`` of the run's result, exit 1
    on the CLI). Nothing is ever recorded in place of the missing EMG.
"""

from __future__ import annotations

import bisect
import math
import threading
import time
from typing import Any

import numpy as np
import pandas as pd

from soie.analysis.emg import Calibration, CalibrationProtocol
from soie.data.streams import MARKER_STREAM_NAME
from soie.device.lsl import EmgInlet, StreamLost, local_clock_s, parse_emg_source
from soie.device.lsl_outlets import MarkerOutlet, StateOutlet
from soie.experiments.protocol import CalibrationResult

__all__ = ["LslSession", "TrialState"]

_SETTLE_S = 0.5  # longest wait for the samples stamped before a trial's end (amplifiers send
# in chunks of tens of ms; a loaded machine delays the reader by as much again)
_PUSH_EVERY = 10  # cycles per push_chunk: one LSL call per 10 ms at 1 kHz


class TrialState:
    """One trial's controller state on the state stream, a sample per control cycle.

    :meth:`cycle` is the trial's per-cycle hook (:data:`soie.session.record.CycleHook`):
    it stamps the cycle ``t0_s + t_s`` on the LSL clock and queues it, ``t_s`` being the
    cycle's start from the trial's time 0. :meth:`start` is the trial's ``on_start``: it sets
    ``t0_s`` to the LSL clock at that time 0, which on a device is the control loop's start
    (after the device's reset and the loop's set-up), so that a cycle's stamp is the LSL time
    at which it started, never earlier; every
    ``_PUSH_EVERY`` cycles, the queued cycles whose stamps have come (all of them on a
    device, which runs in real time) are pushed as one chunk with their own timestamps.
    A simulated trial runs ahead of the clock: its cycles are pushed by :meth:`flush` as
    their times come, while the session waits out the trial's real duration.

    Parameters
    ----------
    outlet : soie.device.lsl_outlets.StateOutlet
        The state stream.
    t0_s : float
        The trial's start on the local LSL clock, s, until :meth:`start` sets it.
    lambda_ : float
        The trial's impedance parameter (dimensionless).
    """

    def __init__(self, outlet: StateOutlet, t0_s: float, lambda_: float) -> None:
        self._outlet = outlet
        self.t0_s = float(t0_s)
        self.lambda_ = float(lambda_)
        self._stamps: list[float] = []
        self._rows: list[tuple[float, float, float, float]] = []
        self._sent = 0

    @property
    def pushed(self) -> int:
        """Cycles pushed so far."""
        return self._sent

    def start(self) -> None:
        """Stamp the trial's time 0 now: ``t0_s`` becomes the local LSL clock (s)."""
        self.t0_s = local_clock_s()

    def cycle(self, t_s: float, q_rad: float, tau_Nm: float, tripped: bool) -> None:
        """Queue one control cycle (the hook of :func:`soie.session.record.run_device_trial`).

        Parameters
        ----------
        t_s : float
            The cycle's start from the trial's time 0, s.
        q_rad : float
            The robot's measured angle, rad.
        tau_Nm : float
            The measured interaction torque the controller used, Nm.
        tripped : bool
            Whether the watchdog is tripped.
        """
        self._stamps.append(self.t0_s + t_s)
        self._rows.append((q_rad, tau_Nm, self.lambda_, 1.0 if tripped else 0.0))
        if len(self._rows) - self._sent >= _PUSH_EVERY:
            self.flush(local_clock_s())

    def flush(self, until_s: float = math.inf) -> int:
        """Push the queued cycles stamped up to ``until_s`` (all by default).

        Parameters
        ----------
        until_s : float
            On the local LSL clock, s.

        Returns
        -------
        int
            Cycles pushed by this call.
        """
        end = bisect.bisect_right(self._stamps, until_s, lo=self._sent)
        if end <= self._sent:
            return 0
        self._outlet.push_chunk(self._rows[self._sent : end], self._stamps[self._sent : end])
        n, self._sent = end - self._sent, end
        return n


class LslSession:
    """The LSL side of one session run: EMG reader, marker and state outlets.

    Parameters
    ----------
    session_id : str
        The session (the outlets' source id).
    emg : str, optional
        ``lsl:NAME`` of the EMG stream; None publishes markers and state only.
    channels : (str or int, str or int)
        Flexor and extensor channel of the EMG stream.
    timeout_s : float
        How long to look for the EMG stream, s.
    marker_name, state_name : str
        Names of the marker and the controller-state streams.
    wait_s : float
        Wait up to this long (s) for a consumer of the markers (a recorder) before going on.
    state_wait_s : float
        Wait up to this long (s) for a consumer of the state stream before going on: the
        samples pushed before one connects are not seen by it. 0: no wait.
    calibration : soie.analysis.emg.CalibrationProtocol, optional
        The holds of :meth:`calibrate` (default: the session's).
    control_period_s : float
        The trials' control period, s: the state stream's nominal rate is its inverse.
    outlets : bool
        Open the marker and state outlets (default); False reads the EMG only (the second
        participant's channels of a human-human pair, whose markers the first's carry).

    Attributes
    ----------
    lost_reason : str or None
        Why the EMG stream was lost, once it was.
    """

    def __init__(
        self,
        session_id: str,
        emg: str | None = None,
        channels: tuple[str | int, str | int] = (0, 1),
        *,
        timeout_s: float = 5.0,
        marker_name: str = MARKER_STREAM_NAME,
        state_name: str = "soie-state",
        wait_s: float = 0.0,
        state_wait_s: float = 0.0,
        calibration: CalibrationProtocol | None = None,
        control_period_s: float = 0.001,
        outlets: bool = True,
    ) -> None:
        self.calibration_protocol = calibration
        self.session_id = session_id
        self._outlets = bool(outlets)
        if outlets:
            self.markers = MarkerOutlet(marker_name, source_id=session_id)
            self.state = StateOutlet(
                state_name, control_period_s=control_period_s, source_id=session_id
            )
            if wait_s > 0:
                self.markers.wait_for_consumers(wait_s)
            if state_wait_s > 0:
                self.state.wait_for_consumers(state_wait_s)
        self.lost_reason: str | None = None
        self._inlet: EmgInlet | None = None
        self._chunks: list[tuple[np.ndarray, np.ndarray]] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        if emg is not None:
            self._inlet = EmgInlet(parse_emg_source(emg), channels, timeout_s=timeout_s)
            self._thread = threading.Thread(target=self._read, name="soie-emg", daemon=True)
            self._thread.start()

    @property
    def has_emg(self) -> bool:
        """Whether an EMG stream is read."""
        return self._inlet is not None

    @property
    def emg_fs_hz(self) -> float:
        """The EMG stream's nominal rate, Hz (NaN without one)."""
        return math.nan if self._inlet is None else float(self._inlet.fs_hz)

    def _read(self) -> None:
        assert self._inlet is not None
        while not self._stop.is_set():
            try:
                chunk = self._inlet.pull(timeout_s=0.0)
            except StreamLost as exc:
                self.lost_reason = str(exc)
                return
            if chunk.n_samples:
                with self._lock:
                    self._chunks.append((chunk.timestamps_s, chunk.emg_mV))
            else:
                self._stop.wait(0.002)

    def now(self) -> float:
        """The local LSL clock, s."""
        return local_clock_s()

    def marker(self, event: str, **fields: Any) -> None:
        """Publish one event marker (:data:`soie.data.streams.EVENTS`).

        Parameters
        ----------
        event : str
            The event.
        **fields : Any
            Its fields.
        """
        if self._outlets:
            self.markers.push(event, **fields)

    def emg_window(self, start_s: float, stop_s: float) -> pd.DataFrame:
        """The EMG received with LSL timestamps in ``[start_s, stop_s)``; older ones dropped.

        Parameters
        ----------
        start_s, stop_s : float
            The window on the local LSL clock, s.

        Returns
        -------
        pandas.DataFrame
            ``lsl_time_s`` (s), ``emg_flexor_mV``, ``emg_extensor_mV`` (mV): exactly the
            samples received, in order.
        """
        if self.lost_reason is None:
            deadline = time.monotonic() + _SETTLE_S
            while time.monotonic() < deadline and self.lost_reason is None:
                with self._lock:
                    last = self._chunks[-1][0][-1] if self._chunks else -math.inf
                if last >= stop_s:
                    break
                time.sleep(0.002)
        with self._lock:
            chunks, self._chunks = self._chunks, []
        ts = np.concatenate([c[0] for c in chunks]) if chunks else np.empty(0)
        x = np.concatenate([c[1] for c in chunks]) if chunks else np.empty((0, 2))
        later = ts >= stop_s
        if later.any():
            with self._lock:
                self._chunks.insert(0, (ts[later], x[later]))
        keep = (ts >= start_s) & (ts < stop_s)
        return pd.DataFrame(
            {
                "lsl_time_s": ts[keep],
                "emg_flexor_mV": x[keep, 0],
                "emg_extensor_mV": x[keep, 1],
            }
        )

    def _sleep_until(self, t_s: float) -> None:
        for _ in range(1_000_000):
            left = t_s - self.now()
            if left <= 0:
                return
            time.sleep(min(left, 0.05))

    def calibrate(self, protocol: CalibrationProtocol, participant_id: str) -> CalibrationResult:
        """Record the calibration holds from the EMG stream, in real time, and fit them.

        Each hold is announced by ``hold_start`` / ``hold_end`` markers (direction, level)
        at its time; the EMG of the whole protocol is then fitted per muscle
        (:func:`soie.data.calibration.fit_holds`).

        Parameters
        ----------
        protocol : soie.analysis.emg.CalibrationProtocol
            The holds (overridden by the ``calibration`` given to the constructor).
        participant_id : str
            For the markers.

        Returns
        -------
        soie.experiments.protocol.CalibrationResult
            Its ``recording``: the EMG received (``lsl_time_s``, ``time_s`` from the
            calibration's start, ``emg_flexor_mV``, ``emg_extensor_mV``), with the fit's
            quality per muscle in ``recording.attrs["quality"]``.

        Raises
        ------
        StreamLost
            When the EMG stream is lost during the calibration.
        """
        from soie.data.calibration import fit_holds
        from soie.data.xdf import EmgRecording

        proto = self.calibration_protocol or protocol
        assert self._inlet is not None
        segs = proto.segments()
        t0 = self.now()
        for direction, level, start, stop in zip(
            segs["direction"], segs["level_Nm"], segs["start_s"], segs["stop_s"], strict=True
        ):
            for edge, at in (("hold_start", start), ("hold_end", stop)):
                self._sleep_until(t0 + float(at))
                self.marker(edge, direction=str(direction), level_Nm=float(level))
        t1 = t0 + float(proto.duration_s)
        self._sleep_until(t1)
        frame = self.emg_window(t0, t1)
        if self.lost_reason is not None:
            raise StreamLost(self.lost_reason)
        ts = frame["lsl_time_s"].to_numpy(float)
        x = frame[["emg_flexor_mV", "emg_extensor_mV"]].to_numpy(float)
        rec = EmgRecording(
            time_s=ts - t0,
            emg_mV=x,
            fs_hz=self._inlet.fs_hz,
            holds=segs[["direction", "level_Nm", "start_s", "stop_s"]].reset_index(drop=True),
            source={"stream": self._inlet.name, "participant": participant_id},
        )
        fit = fit_holds(rec)
        m = fit.muscles.set_index("muscle")
        cals = {
            k: Calibration(
                a=float(m["a_Nm_per_mV"][k]),
                b=float(m["b_Nm"][k]),
                at_bound=bool(m["at_bound"][k]),
            )
            for k in ("flexor", "extensor")
        }
        data = frame.copy()
        data.insert(1, "time_s", ts - t0)
        data.attrs["quality"] = {
            k: {
                "r2": float(m["r2"][k]),
                "rmse_Nm": float(m["rmse_Nm"][k]),
                "n_holds": int(m["n_holds"][k]),
            }
            for k in ("flexor", "extensor")
        }
        return CalibrationResult(
            flexor=cals["flexor"],
            extensor=cals["extensor"],
            duration_s=float(proto.duration_s),
            recording=data,
        )

    def trial_state(self, t0_s: float, lambda_: float) -> TrialState:
        """The live controller-state feed of one trial (:class:`TrialState`).

        Parameters
        ----------
        t0_s : float
            The trial's start on the local LSL clock, s.
        lambda_ : float
            The trial's impedance parameter (dimensionless).

        Returns
        -------
        TrialState
        """
        return TrialState(self.state, t0_s, lambda_)

    def close(self) -> None:
        """Stop the reader and close the streams. Idempotent."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        if self._inlet is not None:
            self._inlet.close()
            self._inlet = None
        if self._outlets:
            self.markers.close()
            self.state.close()
