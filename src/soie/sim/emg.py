"""Synthetic muscle EMG of a simulated participant, and its calibration.

Each muscle's torque is ``tau_f = c + max(u, 0)``, ``tau_e = c + max(-u, 0)`` for the net
active torque ``u`` and the cocontraction ``c`` (:func:`muscle_torques`); its EMG is
amplitude-modulated Gaussian noise (:func:`soie.analysis.emg.synthetic_emg`) whose expected
envelope is ``(tau - b) / a`` (floored at the electrode noise, :func:`emg_activation`), so that
the calibration regression ``tau = a u + b`` of eq. eq:regression holds with the participant's
true ``a, b > 0`` (:class:`soie.sim.population.SimulatedHuman`'s ``flexor`` and ``extensor``).

:func:`calibration_recording` simulates the isometric calibration and
:func:`fit_muscle_calibration` fits it back; the signal processing itself (envelope, hold
levels, the bounded regression) is :mod:`soie.analysis.emg`'s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie.analysis.emg import (
    MEAN_ABS_NORMAL,
    Calibration,
    CalibrationProtocol,
    calibration_protocol,
    envelope,
    fit_calibration,
    hold_levels,
    synthetic_emg,
)
from soie.sim.population import SimulatedHuman

__all__ = [
    "CalibrationRecording",
    "calibration_recording",
    "emg_activation",
    "fit_muscle_calibration",
    "muscle_torques",
    "synthetic_muscle_emg",
]

FloatArray = NDArray[np.float64]


def muscle_torques(net_Nm: ArrayLike, cocontraction_Nm: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Flexor and extensor torque magnitudes for a net torque and a cocontraction, Nm.

    ``tau_f = c + max(u, 0)``, ``tau_e = c + max(-u, 0)`` (flexion positive), so that
    ``tau_f - tau_e = u`` and ``min(tau_f, tau_e) = c``.

    Parameters
    ----------
    net_Nm : array_like
        Net active wrist torque u, Nm.
    cocontraction_Nm : array_like
        c >= 0, Nm; broadcast against ``net_Nm``.

    Returns
    -------
    tau_f, tau_e : ndarray
        Magnitudes, Nm, >= 0.
    """
    u = np.asarray(net_Nm, dtype=float)
    c = np.asarray(cocontraction_Nm, dtype=float)
    if np.any(c < 0):
        raise InputError("cocontraction must be >= 0")
    return np.asarray(c + np.maximum(u, 0.0)), np.asarray(c + np.maximum(-u, 0.0))


def emg_activation(
    torque_Nm: ArrayLike,
    calibration: Calibration,
    *,
    noise_gain_mV: float = 1.0,
    baseline_mV: float = 0.005,
) -> FloatArray:
    """Activation whose expected EMG envelope is ``(tau - b) / a`` (at least the noise floor).

    Inverts :func:`soie.analysis.emg.expected_envelope`:
    ``sqrt(2/pi) sqrt((g x)^2 + s0^2) = max((tau - b) / a, sqrt(2/pi) s0)``.

    Parameters
    ----------
    torque_Nm : array_like
        Muscle torque magnitude, Nm.
    calibration : Calibration
        The muscle's true a (Nm/mV), b (Nm).
    noise_gain_mV, baseline_mV : float
        g and s0 of the EMG synthesis, mV.

    Returns
    -------
    ndarray
        Activation >= 0.
    """
    tau = np.asarray(torque_Nm, dtype=float)
    floor = MEAN_ABS_NORMAL * baseline_mV
    env = np.maximum((tau - calibration.b) / calibration.a, floor)
    sd2 = (env / MEAN_ABS_NORMAL) ** 2 - baseline_mV**2
    return np.asarray(np.sqrt(np.maximum(sd2, 0.0)) / noise_gain_mV)


def synthetic_muscle_emg(
    human: SimulatedHuman,
    tau_flexor_Nm: ArrayLike,
    tau_extensor_Nm: ArrayLike,
    rng: np.random.Generator,
    *,
    fs_hz: float = 100.0,
) -> tuple[FloatArray, FloatArray]:
    """Flexor and extensor EMG of a participant for given muscle torques, mV.

    Parameters
    ----------
    human : SimulatedHuman
    tau_flexor_Nm, tau_extensor_Nm : array_like, shape (..., n_samples)
        Muscle torque magnitudes, Nm.
    rng : numpy.random.Generator
        Draws the flexor's noise first, then the extensor's.
    fs_hz : float
        Sampling rate, Hz. 100 (the paper's EMG rate).

    Returns
    -------
    emg_flexor, emg_extensor : ndarray, shape (..., n_samples)
    """
    g, s0 = human.emg_noise_gain_mV, human.emg_baseline_mV
    act_f = emg_activation(tau_flexor_Nm, human.flexor, noise_gain_mV=g, baseline_mV=s0)
    act_e = emg_activation(tau_extensor_Nm, human.extensor, noise_gain_mV=g, baseline_mV=s0)
    return (
        synthetic_emg(act_f, fs_hz, rng, noise_gain=g, baseline_mV=s0),
        synthetic_emg(act_e, fs_hz, rng, noise_gain=g, baseline_mV=s0),
    )


@dataclass(frozen=True, eq=False)
class CalibrationRecording:
    """EMG of the isometric calibration (flexion then extension holds).

    Attributes
    ----------
    time_s : ndarray, shape (n,)
    emg_flexor_mV, emg_extensor_mV : ndarray, shape (n,)
    flexion_Nm, extension_Nm : ndarray, shape (n,)
        Requested torque magnitudes (0 at rest).
    produced_flexion_Nm, produced_extension_Nm : ndarray, shape (n,)
        The torques actually produced (the requested ones within the hold accuracy).
    fs_hz : float
    protocol : CalibrationProtocol
    """

    time_s: FloatArray
    emg_flexor_mV: FloatArray
    emg_extensor_mV: FloatArray
    flexion_Nm: FloatArray
    extension_Nm: FloatArray
    produced_flexion_Nm: FloatArray
    produced_extension_Nm: FloatArray
    fs_hz: float
    protocol: CalibrationProtocol


def calibration_recording(
    human: SimulatedHuman,
    rng: np.random.Generator | None = None,
    *,
    protocol: CalibrationProtocol | None = None,
    fs_hz: float = 100.0,
) -> CalibrationRecording:
    """Simulate a participant's calibration: EMG while holding 1, 2, 3, 4 Nm.

    During each hold the participant produces the requested torque times ``1 + e``,
    ``e ~ N(0, hold_accuracy^2)`` (one per hold), with the antagonist at rest.

    Parameters
    ----------
    human : SimulatedHuman
    rng : numpy.random.Generator, optional
        Default: the participant's calibration stream.
    protocol : CalibrationProtocol, optional
        The paper's (:func:`soie.analysis.emg.calibration_protocol`) by default.
    fs_hz : float
        EMG rate, Hz. 100.
    """
    proto = calibration_protocol() if protocol is None else protocol
    g = human.rng(0) if rng is None else rng
    t, flex, ext = proto.target_torques(fs_hz)
    segs = proto.segments()
    prod = {"flexion": flex.copy(), "extension": ext.copy()}
    for direction, start, stop in zip(
        segs["direction"],
        segs["start_s"].to_numpy(float),
        segs["stop_s"].to_numpy(float),
        strict=True,
    ):
        on = (t >= start) & (t < stop)
        prod[str(direction)][on] *= 1.0 + human.hold_accuracy * float(g.standard_normal())
    emg_f, emg_e = synthetic_muscle_emg(human, prod["flexion"], prod["extension"], g, fs_hz=fs_hz)
    return CalibrationRecording(
        time_s=t,
        emg_flexor_mV=emg_f,
        emg_extensor_mV=emg_e,
        flexion_Nm=flex,
        extension_Nm=ext,
        produced_flexion_Nm=prod["flexion"],
        produced_extension_Nm=prod["extension"],
        fs_hz=float(fs_hz),
        protocol=proto,
    )


def fit_muscle_calibration(recording: CalibrationRecording) -> tuple[Calibration, Calibration]:
    """Fit ``tau = a u + b`` (a, b > 0) for the flexor and the extensor of a recording.

    Envelope (:func:`soie.analysis.emg.envelope`), mean envelope per hold
    (:func:`soie.analysis.emg.hold_levels`), bounded least squares against the requested
    torques (:func:`soie.analysis.emg.fit_calibration`).

    Parameters
    ----------
    recording : CalibrationRecording
        From :func:`calibration_recording` (or a device).

    Returns
    -------
    flexor, extensor : Calibration
    """
    out = []
    pairs: tuple[tuple[FloatArray, Literal["flexion", "extension"]], ...] = (
        (recording.emg_flexor_mV, "flexion"),
        (recording.emg_extensor_mV, "extension"),
    )
    for emg, direction in pairs:
        env = envelope(emg, recording.fs_hz)
        levels, torques = hold_levels(env, recording.fs_hz, direction, recording.protocol)
        out.append(fit_calibration(levels, torques))
    return out[0], out[1]
