"""A session on Lab Streaming Layer: EMG in during the trials, markers and state out.

With ``soie session run ... --emg lsl:NAME [--emg-channels F,E]`` the session opens an
:class:`soie.device.lsl.EmgInlet` (``recover=False``) on that stream and a reader thread
pulls it without blocking the trials. Each trial's EMG (the samples whose LSL timestamps
fall in the trial) is recorded with the trial in the store
(:meth:`soie.data.store.SessionStore.record_trial`'s ``emg``), on LSL's clock; the trial's
device samples get ``lsl_time_s``, stamped from ``pylsl.local_clock`` at the trial's start.
The session also publishes a marker stream (:class:`soie.device.lsl_outlets.MarkerOutlet`:
session, participant, calibration phases, trial start and end with condition and
controller) and a controller-state stream (:class:`soie.device.lsl_outlets.StateOutlet`:
q, tau, lambda, watchdog) of each trial's recorded samples.

A lost EMG stream
    The trial during which the EMG outlet went away is recorded with ``valid`` False and
    ``invalid_reason`` (the :class:`soie.device.lsl.StreamLost` message) in its flags, and
    the EMG it did receive; the session then stops (``stopped`` of the run's result, exit 1
    on the CLI). Nothing is ever recorded in place of the missing EMG.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import numpy as np
import pandas as pd

from soie.data.streams import MARKER_STREAM_NAME
from soie.device.lsl import EmgInlet, StreamLost, local_clock_s, parse_emg_source
from soie.device.lsl_outlets import MarkerOutlet, StateOutlet
from soie.model import DEG_PER_RAD

__all__ = ["LslSession"]

_SETTLE_S = 0.1  # wait for samples stamped before a trial's end to arrive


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
    ) -> None:
        self.session_id = session_id
        self.markers = MarkerOutlet(marker_name, source_id=session_id)
        self.state = StateOutlet(state_name, source_id=session_id)
        if wait_s > 0:
            self.markers.wait_for_consumers(wait_s)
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

    def publish_state(self, samples: pd.DataFrame, lambda_: float) -> None:
        """Publish a trial's recorded controller state (q, tau, lambda, watchdog).

        Parameters
        ----------
        samples : pandas.DataFrame
            The trial's samples with ``lsl_time_s`` and ``robot_deg``; ``motor_torque_Nm``
            or ``command_Nm`` and ``tripped`` where present.
        lambda_ : float
            The trial's impedance parameter (dimensionless).
        """
        n = len(samples)
        if not n:
            return
        tau = next(
            (samples[c].to_numpy(float) for c in ("command_Nm", "motor_torque_Nm") if c in samples),
            np.full(n, math.nan),
        )
        tripped = samples["tripped"].to_numpy(bool) if "tripped" in samples else np.zeros(n, bool)
        x = np.column_stack(
            [
                samples["robot_deg"].to_numpy(float) / DEG_PER_RAD,
                tau,
                np.full(n, float(lambda_)),
                tripped.astype(float),
            ]
        )
        self.state.push_chunk(x, samples["lsl_time_s"].to_numpy(float))

    def close(self) -> None:
        """Stop the reader and close the streams. Idempotent."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        if self._inlet is not None:
            self._inlet.close()
            self._inlet = None
        self.markers.close()
        self.state.close()
