"""A human-human pair's EMG over LSL: four channels, two per participant.

``soie session run --protocol human-human --emg lsl:NAME --emg-channels F1,E1,F2,E2`` reads
one LSL EMG stream whose channels F1, E1 are partner 0's flexor and extensor and F2, E2
partner 1's (labels or 0-based indices; default ``0,1,2,3``). :class:`PairEmg` holds one
:class:`soie.session.lsl_link.LslSession` per participant on the same stream, each
selecting its two channels; the first also publishes the session's markers. Each
participant's calibration holds are recorded from their own channels, one after the
other; each trial's EMG of both is recorded with the trial, stacked, with ``partner``
(1, 2). A participant's cocontraction in a trial is the mean over the trial of
:func:`soie.analysis.emg.cocontraction` of the calibrated muscle torques
(``tau = a u + b`` of the envelope u, :func:`soie.analysis.emg.envelope`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from soie._errors import InputError

__all__ = ["PairEmg", "emg_cocontraction", "parse_pair_channels"]

PairChannels = tuple[tuple[str | int, str | int], tuple[str | int, str | int]]


def parse_pair_channels(text: str | None) -> PairChannels:
    """The two participants' channels of ``--emg-channels F1,E1,F2,E2``.

    Parameters
    ----------
    text : str, optional
        Four different labels or 0-based indices, comma-separated; None gives
        ``0,1,2,3``.

    Returns
    -------
    ((F1, E1), (F2, E2))
    """
    if text is None:
        return (0, 1), (2, 3)
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != 4 or not all(parts) or len(set(parts)) != 4:
        raise InputError(
            f"EMG channels {text!r}: a pair needs four different channels, "
            "F1,E1,F2,E2 (partner 0's flexor and extensor, then partner 1's)"
        )
    c = [int(p) if p.isdigit() else p for p in parts]
    return (c[0], c[1]), (c[2], c[3])


def emg_cocontraction(frame: pd.DataFrame, calibration: Any, fs_hz: float) -> float:
    """A trial's mean cocontraction from its raw EMG and the participant's calibration.

    Parameters
    ----------
    frame : pandas.DataFrame
        ``emg_flexor_mV``, ``emg_extensor_mV`` (mV), one row per sample.
    calibration : soie.experiments.protocol.CalibrationResult
        Its ``flexor`` and ``extensor`` (:class:`soie.analysis.emg.Calibration`).
    fs_hz : float
        The stream's rate, Hz.

    Returns
    -------
    float
        Nm; NaN without samples or without a fitted calibration.
    """
    from soie.analysis.emg import cocontraction, envelope

    if len(frame) < 16 or not math.isfinite(float(calibration.flexor.a)):
        return math.nan
    f = calibration.flexor.torque(envelope(frame["emg_flexor_mV"].to_numpy(float), fs_hz))
    e = calibration.extensor.torque(envelope(frame["emg_extensor_mV"].to_numpy(float), fs_hz))
    return float(np.mean(cocontraction(f, e)))


class PairEmg:
    """Both participants' EMG from one LSL stream (module docstring).

    Parameters
    ----------
    session_id : str
        The pair's session.
    emg : str
        ``lsl:NAME``.
    channels : ((F1, E1), (F2, E2))
        :func:`parse_pair_channels`.
    **options : Any
        Further keywords of :class:`soie.session.lsl_link.LslSession` (``timeout_s``,
        ``calibration``, stream names, ``wait_s``).
    """

    def __init__(self, session_id: str, emg: str, channels: PairChannels, **options: Any) -> None:
        from soie.session.lsl_link import LslSession

        self.links: list[Any] = [LslSession(session_id, emg, channels[0], **options)]
        try:
            keep = {k: v for k, v in options.items() if k in ("timeout_s", "calibration")}
            self.links.append(LslSession(session_id, emg, channels[1], outlets=False, **keep))
        except BaseException:
            self.close()
            raise

    @property
    def fs_hz(self) -> float:
        """The stream's nominal rate, Hz."""
        return float(self.links[0].emg_fs_hz)

    @property
    def lost_reason(self) -> str | None:
        """Why the stream was lost (either participant's reader), or None."""
        for link in self.links:
            if link.lost_reason is not None:
                return str(link.lost_reason)
        return None

    def now(self) -> float:
        """The local LSL clock, s."""
        return float(self.links[0].now())

    def marker(self, event: str, **fields: Any) -> None:
        """Publish one event marker on the session's marker stream.

        Parameters
        ----------
        event : str
            The event (:data:`soie.data.streams.EVENTS`).
        **fields : Any
            Its fields.
        """
        self.links[0].marker(event, **fields)

    def calibrate(self, partner: int, protocol: Any, participant_id: str) -> Any:
        """Record one participant's calibration holds from their channels (markers around).

        The holds' markers come from the session's marker stream for the first
        participant's reader only (the second has no outlets).

        Parameters
        ----------
        partner : int
            0 or 1.
        protocol : soie.analysis.emg.CalibrationProtocol
            The holds.
        participant_id : str
            For the markers.

        Returns
        -------
        soie.experiments.protocol.CalibrationResult
        """
        self.marker("calibration_start", participant=participant_id)
        out = self.links[int(partner)].calibrate(protocol, participant_id)
        self.marker("calibration_end", participant=participant_id)
        return out

    def windows(self, start_s: float, stop_s: float) -> list[pd.DataFrame]:
        """Each participant's EMG with LSL timestamps in ``[start_s, stop_s)``.

        Parameters
        ----------
        start_s, stop_s : float
            The window on the local LSL clock, s.

        Returns
        -------
        list of pandas.DataFrame
            Partner 0's and partner 1's (``lsl_time_s``, ``emg_flexor_mV``,
            ``emg_extensor_mV``).
        """
        return [link.emg_window(start_s, stop_s) for link in self.links]

    def close(self) -> None:
        """Close both readers and the outlets. Idempotent."""
        for link in self.links:
            link.close()
