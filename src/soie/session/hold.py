"""The calibration on a device: the handle holds the wrist at 0 deg, its torque recorded.

During the isometric calibration holds the participant pushes against the handle. On a
device (``udp://HOST:PORT``) :class:`PositionHold` runs, in its own thread at the control
rate, a stiff position hold at 0 deg: ``u = -K q - D dq/dt``, clipped to the rig's motor
limit (``max_torque_Nm`` of its safety limits, the Hi5's 15.38 Nm by default), with
``K`` = :data:`HOLD_STIFFNESS_NM_PER_RAD` and ``D`` = :data:`HOLD_DAMPING_NMS_PER_RAD` (our
choice: a 4 Nm push moves the handle by about 2.3 deg; with the Hi5's 0.008 kg m^2 the hold
has a natural frequency of 112 rad/s and a damping ratio of 0.56, well inside a 1 kHz
loop). Each cycle it publishes the requested torque (from the protocol's holds: + flexion,
- extension, 0 at rest) and the device's measured interaction torque on the live channel,
so the screen draws the one against the other, and every tenth cycle (100 Hz) is recorded:
``lsl_time_s`` (s, LSL clock), ``requested_Nm``, ``measured_torque_Nm``, ``robot_deg``,
``command_Nm``. The session adds the measured torque to the calibration's EMG recording,
interpolated at each EMG sample's LSL time (``measured_torque_Nm``): the torque the
participant actually produced, beside the EMG fitted to the requested one.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import numpy as np
import pandas as pd

from soie.analysis.emg import CalibrationProtocol
from soie.data.live import clock_s
from soie.model import DEG_PER_RAD
from soie.params import HI5_MAX_TORQUE_NM
from soie.session.feed import SessionFeed

__all__ = [
    "HOLD_DAMPING_NMS_PER_RAD",
    "HOLD_STIFFNESS_NM_PER_RAD",
    "PositionHold",
    "add_measured_torque",
    "device_calibration",
]

#: The hold's stiffness, Nm/rad (module docstring).
HOLD_STIFFNESS_NM_PER_RAD = 100.0
#: The hold's damping, Nm s/rad.
HOLD_DAMPING_NMS_PER_RAD = 1.0


class PositionHold:
    """A stiff position hold at 0 deg on a device, run in a thread (module docstring).

    Parameters
    ----------
    device : soie.device.udp.UdpDevice
        The link.
    protocol : soie.analysis.emg.CalibrationProtocol
        The holds (their requested torques and times from :meth:`start`).
    feed : SessionFeed
        The live channel.
    max_torque_Nm : float
        The motor limit, Nm.
    period_s : float
        The control period, s.
    """

    def __init__(
        self,
        device: Any,
        protocol: CalibrationProtocol,
        feed: SessionFeed,
        *,
        max_torque_Nm: float = HI5_MAX_TORQUE_NM,
        period_s: float = 0.001,
    ) -> None:
        self.device = device
        self.feed = feed
        self.max_torque_Nm = float(max_torque_Nm)
        self.period_s = float(period_s)
        segs = protocol.segments()
        self._holds = [
            (float(a), float(b), float(lv) * (1.0 if d == "flexion" else -1.0))
            for d, lv, a, b in zip(
                segs["direction"], segs["level_Nm"], segs["start_s"], segs["stop_s"], strict=True
            )
        ]
        self._stop = threading.Event()
        self._rows: list[tuple[float, float, float, float, float]] = []
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None

    def requested_Nm(self, t_s: float) -> float:
        """The requested torque at ``t_s`` from the start, Nm (+ flexion; 0 at rest).

        Parameters
        ----------
        t_s : float
            Time from the protocol's start, s.
        """
        return next((r for a, b, r in self._holds if a <= t_s < b), 0.0)

    def _run(self) -> None:
        dev, k, d = self.device, HOLD_STIFFNESS_NM_PER_RAD, HOLD_DAMPING_NMS_PER_RAD
        m = self.max_torque_Nm
        t0, lsl0 = time.perf_counter(), clock_s()
        nxt, n = t0, 0
        try:
            while not self._stop.is_set():
                s = dev.read()
                q, qd = s.angle_rad, s.velocity_rad_s
                u = -k * q - d * qd if math.isfinite(q) and math.isfinite(qd) else 0.0
                u = min(m, max(-m, u))
                dev.write(u)
                t = time.perf_counter() - t0
                req = self.requested_Nm(t)
                meas = s.interaction_torque_Nm
                self.feed.publish(
                    phase="calibration",
                    requested_Nm=req,
                    measured_Nm=meas,
                    robot_deg=q * DEG_PER_RAD,
                    torque_Nm=meas,
                )
                if n % 10 == 0:
                    self._rows.append((lsl0 + t, req, meas, q * DEG_PER_RAD, u))
                n += 1
                nxt += self.period_s
                left = nxt - time.perf_counter()
                if left > 0:
                    time.sleep(left)
        except BaseException as exc:  # the session reports it after the calibration
            self.error = exc
        finally:
            dev.write(0.0)

    def start(self) -> None:
        """Reset the device and start holding (time 0 of the protocol's holds)."""
        self.device.start_trial()
        self._thread = threading.Thread(target=self._run, name="soie-position-hold", daemon=True)
        self._thread.start()

    def stop(self) -> pd.DataFrame:
        """Stop holding (the motor at 0 Nm); the 100 Hz record.

        Returns
        -------
        pandas.DataFrame
            ``lsl_time_s``, ``requested_Nm``, ``measured_torque_Nm``, ``robot_deg``,
            ``command_Nm``.
        """
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)
        cols = ["lsl_time_s", "requested_Nm", "measured_torque_Nm", "robot_deg", "command_Nm"]
        return pd.DataFrame(self._rows, columns=cols)


def add_measured_torque(recording: pd.DataFrame, held: pd.DataFrame) -> pd.DataFrame:
    """The calibration's EMG recording with the device's measured torque beside each sample.

    Parameters
    ----------
    recording : pandas.DataFrame
        The EMG recording (``lsl_time_s``, s).
    held : pandas.DataFrame
        :meth:`PositionHold.stop`'s record.

    Returns
    -------
    pandas.DataFrame
        A copy with ``measured_torque_Nm`` (Nm), linearly interpolated at the EMG's LSL
        times (NaN outside the hold's span).
    """
    out = recording.copy()
    out.attrs = dict(recording.attrs)
    t = held["lsl_time_s"].to_numpy(float)
    tau = held["measured_torque_Nm"].to_numpy(float)
    x = out["lsl_time_s"].to_numpy(float)
    ok = np.isfinite(tau)
    if ok.sum() >= 2:
        out["measured_torque_Nm"] = np.interp(x, t[ok], tau[ok], left=np.nan, right=np.nan)
    else:
        out["measured_torque_Nm"] = np.nan
    return out


def device_calibration(
    link: Any,
    participant_id: str,
    participant: Any,
    feed: SessionFeed | None,
    limits: dict[str, float] | None = None,
) -> Any:
    """A participant's ``calibrate`` from the EMG stream; on a device, the handle held at 0.

    Parameters
    ----------
    link : soie.session.lsl_link.LslSession
        The EMG (its :meth:`~soie.session.lsl_link.LslSession.calibrate`).
    participant_id : str
        For the markers.
    participant : object or None
        The session's participant side: a :class:`soie.session.record.DeviceParticipant`
        gets the position hold (its link and control period); anything else (or None)
        only the EMG holds.
    feed : SessionFeed or None
        The live channel (needed for the hold).
    limits : dict, optional
        The rig's safety limits: their ``max_torque_Nm`` bounds the hold (the Hi5's
        15.38 Nm by default).

    Returns
    -------
    callable
        ``calibrate(protocol) -> CalibrationResult``; on a device its recording carries
        ``measured_torque_Nm`` (:func:`add_measured_torque`).
    """
    import dataclasses

    from soie.session.record import DeviceParticipant

    def calibrate(protocol: CalibrationProtocol) -> Any:
        if not isinstance(participant, DeviceParticipant) or feed is None:
            return link.calibrate(protocol, participant_id)
        proto = link.calibration_protocol or protocol
        top = float((limits or {}).get("max_torque_Nm", HI5_MAX_TORQUE_NM))
        hold = PositionHold(
            participant.device, proto, feed, max_torque_Nm=top, period_s=participant.period_s
        )
        hold.start()
        try:
            res = link.calibrate(protocol, participant_id)
        finally:
            held = hold.stop()
        if hold.error is not None:
            raise hold.error
        return dataclasses.replace(res, recording=add_measured_torque(res.recording, held))

    return calibrate
