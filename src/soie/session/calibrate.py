"""The participant's calibration, stored once and reused: never recomputed on resume.

A session's calibration (each muscle's ``tau = a u + b``, the recording it was fitted to,
and the fit's quality) is recorded in the store when it is made
(:meth:`~soie.data.calibration_store.CalibrationRecords.record_calibration`: data file
atomically, then one commit). A resumed session reads it back instead of calibrating again
(:func:`session_calibration`); its floats go through JSON exactly, so the resumed trials
use the same coefficients bit for bit. ``soie session recalibrate`` redoes it explicitly
(:func:`soie.session.run.recalibrate_session`) as a new version; the old versions are kept.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Literal

import numpy as np
import pandas as pd

from soie.analysis.emg import Calibration, envelope, hold_levels
from soie.data.store import SessionStore
from soie.experiments.protocol import CalibrationResult
from soie.session.plan import plain_value

__all__ = [
    "calibration_data",
    "calibration_fit",
    "calibration_quality",
    "session_calibration",
    "stored_result",
]


def calibration_fit(result: CalibrationResult) -> dict[str, Any]:
    """The JSON of a calibration's fit: each muscle's ``a``, ``b``, ``at_bound``; its length.

    Parameters
    ----------
    result : soie.experiments.protocol.CalibrationResult
        A calibration.

    Returns
    -------
    dict
        ``{"flexor": {...}, "extensor": {...}, "duration_s": float}``; NaN kept as NaN.
    """

    def muscle(cal: Calibration) -> dict[str, Any]:
        return {k: plain_value(v) for k, v in dataclasses.asdict(cal).items()}

    return {
        "flexor": muscle(result.flexor),
        "extensor": muscle(result.extensor),
        "duration_s": float(result.duration_s),
    }


def stored_result(stored: dict[str, Any]) -> CalibrationResult:
    """The :class:`~soie.experiments.protocol.CalibrationResult` of a stored calibration.

    Parameters
    ----------
    stored : dict
        One entry of :meth:`~soie.data.calibration_store.CalibrationRecords.calibrations`.

    Returns
    -------
    soie.experiments.protocol.CalibrationResult
        The same coefficients as the fit that was stored (bit for bit); no recording.
    """
    fit = stored["fit"]
    return CalibrationResult(
        flexor=Calibration(**fit["flexor"]),
        extensor=Calibration(**fit["extensor"]),
        duration_s=float(fit["duration_s"]),
    )


def calibration_data(result: CalibrationResult) -> pd.DataFrame:
    """The calibration's recording as a table, one row per sample.

    Parameters
    ----------
    result : soie.experiments.protocol.CalibrationResult
        A calibration; its ``recording`` is a DataFrame, a dataclass of equal-length
        arrays (:class:`soie.sim.emg.CalibrationRecording`), or None.

    Returns
    -------
    pandas.DataFrame
        Empty (no columns) when there is no recording.
    """
    rec = result.recording
    if rec is None:
        return pd.DataFrame()
    if isinstance(rec, pd.DataFrame):
        out = rec.reset_index(drop=True)
        out.attrs = {}
        return out
    if dataclasses.is_dataclass(rec) and not isinstance(rec, type):
        cols = {
            f.name: np.asarray(getattr(rec, f.name))
            for f in dataclasses.fields(rec)
            if isinstance(getattr(rec, f.name), np.ndarray)
        }
        return pd.DataFrame(cols)
    return pd.DataFrame()


def calibration_quality(result: CalibrationResult) -> dict[str, Any]:
    """The fit's quality per muscle: R^2 and RMSE of ``a u + b`` over the holds.

    Parameters
    ----------
    result : soie.experiments.protocol.CalibrationResult
        A calibration whose recording has ``emg_flexor_mV``, ``emg_extensor_mV``,
        ``fs_hz`` and ``protocol`` (:class:`soie.sim.emg.CalibrationRecording`).

    Returns
    -------
    dict
        ``{"flexor": {"r2", "rmse_Nm", "n_holds"}, "extensor": {...}}``; ``{}`` when the
        recording cannot be evaluated.
    """
    rec = result.recording
    if isinstance(rec, pd.DataFrame):
        return dict(rec.attrs.get("quality", {}))
    needed = ("emg_flexor_mV", "emg_extensor_mV", "fs_hz", "protocol")
    if rec is None or not all(hasattr(rec, k) for k in needed):
        return {}
    out: dict[str, Any] = {}
    rows: tuple[tuple[str, Literal["flexion", "extension"], Calibration], ...] = (
        ("flexor", "flexion", result.flexor),
        ("extensor", "extension", result.extensor),
    )
    for muscle, direction, cal in rows:
        emg = getattr(rec, f"emg_{muscle}_mV")
        levels, torques = hold_levels(envelope(emg, rec.fs_hz), rec.fs_hz, direction, rec.protocol)
        pred = cal.a * np.asarray(levels, float) + cal.b
        tq = np.asarray(torques, float)
        ss = float(np.sum((tq - tq.mean()) ** 2))
        res = float(np.sum((tq - pred) ** 2))
        out[muscle] = {
            "r2": 1.0 - res / ss if ss > 0 else math.nan,
            "rmse_Nm": math.sqrt(res / tq.size) if tq.size else math.nan,
            "n_holds": int(tq.size),
        }
    return out


def session_calibration(
    store: SessionStore,
    session_id: str,
    participant: Any,
    protocol: Any,
    *,
    force: bool = False,
) -> tuple[CalibrationResult, int, bool]:
    """The session's calibration: the stored one, or made now and stored.

    Parameters
    ----------
    store : SessionStore
        The session's store.
    session_id : str
        The session's id (it must exist in the store).
    participant : soie.experiments.protocol.Participant
        Calibrated (``participant.calibrate(protocol)``) only when nothing is stored or
        ``force``; otherwise the stored calibration is given to it (its ``calibration``
        attribute, where it has one).
    protocol : soie.analysis.emg.CalibrationProtocol
        The holds.
    force : bool
        Calibrate again and store a new version (``soie session recalibrate``).

    Returns
    -------
    (CalibrationResult, int, bool)
        The calibration, its version and whether it was reused from the store.
    """
    stored = None if force else store.calibration(session_id)
    if stored is not None:
        result = stored_result(stored)
        if hasattr(participant, "calibration"):
            participant.calibration = result
        return result, int(stored["version"]), True
    result = participant.calibrate(protocol)
    if hasattr(participant, "calibration"):
        participant.calibration = result
    version = store.record_calibration(
        session_id,
        calibration_data(result),
        fit=calibration_fit(result),
        quality=calibration_quality(result),
        reason="recalibrate" if force else "first",
    )
    return result, version, False
