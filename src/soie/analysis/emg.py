"""Surface EMG: synthesis, envelope, torque calibration and human effort.

The human-robot experiment records the wrist flexor (FCR) and extensor (ECRL) surface EMG at
100 Hz. Each muscle's torque is modelled from its EMG envelope ``u`` as ``tau = a u + b`` with
``a, b > 0`` (eq. eq:regression), calibrated per participant from isometric holds, and the
human effort of a trial is the mean of ``tau_f + |tau_e|`` (eq. e:humaneffort).

Conventions: EMG in mV, envelopes in mV, torques in Nm, sampling rates in Hz, samples along
the last axis, shape (..., n_samples).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray
from scipy import optimize, signal

from soie._errors import InputError

__all__ = [
    "MEAN_ABS_NORMAL",
    "Calibration",
    "CalibrationProtocol",
    "calibration_protocol",
    "cocontraction",
    "envelope",
    "expected_envelope",
    "fit_calibration",
    "hold_levels",
    "human_effort",
    "synthetic_emg",
]

FloatArray = NDArray[np.float64]

#: Mean of |X| for X ~ N(0, 1): the rectified mean of unit Gaussian EMG (dimensionless).
MEAN_ABS_NORMAL = math.sqrt(2.0 / math.pi)


def _check_fs(fs_hz: float) -> float:
    fs = float(fs_hz)
    if not (math.isfinite(fs) and fs > 0):
        raise InputError(f"fs_hz must be a finite sampling rate > 0 Hz, got {fs_hz!r}")
    return fs


def _zero_phase_power_gain(sos: FloatArray) -> float:
    """Output variance of ``sosfiltfilt(sos, w)`` for unit white noise ``w``.

    The zero-phase filter has frequency response ``|H|^2``, so the variance is
    ``(1/pi) int_0^pi |H(e^{iw})|^4 dw``, evaluated on a dense uniform grid.
    """
    _, h = signal.sosfreqz(sos, worN=1 << 14)
    return float(np.mean(np.abs(h) ** 4))


def synthetic_emg(
    activation: ArrayLike,
    fs_hz: float,
    rng: np.random.Generator | int,
    *,
    noise_gain: float = 1.0,
    baseline_mV: float = 0.005,
    band_hz: tuple[float, float] | None = (20.0, 450.0),
) -> FloatArray:
    """Surface EMG as amplitude-modulated, zero-mean Gaussian noise.

    ``emg = noise_gain * activation * w1 + baseline_mV * w2``, where ``w1`` and ``w2`` are
    independent zero-mean Gaussian noises of unit variance. So each sample is
    ``N(0, s^2)`` with ``s = sqrt((noise_gain * activation)^2 + baseline_mV^2)`` and its
    rectified mean is ``s * sqrt(2 / pi)`` (see :func:`expected_envelope`).

    The noises are band-limited to `band_hz` (a 4-pole Butterworth band-pass run forward
    and backward, then rescaled by its exact white-noise power gain to unit variance) when
    its upper edge is below the Nyquist frequency ``fs_hz / 2``; otherwise, as at the
    paper's 100 Hz, they are white. ``w1`` is drawn before ``w2``, each with the shape of
    `activation`, so the same seed gives the same bits.

    Parameters
    ----------
    activation : array_like, shape (..., n_samples)
        Muscle activation, >= 0 (dimensionless; 1 = the activation that gives `noise_gain`).
    fs_hz : float
        Sampling rate (Hz).
    rng : numpy.random.Generator or int
        Source of randomness (an int is a seed for :func:`numpy.random.default_rng`).
    noise_gain : float, default 1.0
        EMG standard deviation per unit activation (mV), >= 0.
    baseline_mV : float, default 0.005
        Standard deviation of the activation-independent noise (mV), >= 0: electrode and
        amplifier noise, present at rest.
    band_hz : (float, float) or None, default (20, 450)
        Pass band of surface EMG (Hz); None for white noise at every rate.

    Returns
    -------
    ndarray, shape (..., n_samples)
        EMG (mV).

    Raises
    ------
    InputError
        For a negative or non-finite activation, a bad rate, gain, baseline or band.
    """
    act = np.asarray(activation, dtype=float)
    if act.ndim == 0:
        raise InputError("activation must be an array of samples, got a scalar")
    if not np.all(np.isfinite(act)) or np.any(act < 0):
        raise InputError("activation must be finite and >= 0; clip it at 0 before synthesis")
    fs = _check_fs(fs_hz)
    for name, value in (("noise_gain", noise_gain), ("baseline_mV", baseline_mV)):
        if not (math.isfinite(value) and value >= 0):
            raise InputError(f"{name} must be a finite number >= 0, got {value!r}")
    gen = np.random.default_rng(rng)
    w1 = gen.standard_normal(act.shape)
    w2 = gen.standard_normal(act.shape)
    if band_hz is not None:
        lo, hi = (float(b) for b in band_hz)
        if not (0 < lo < hi):
            raise InputError(f"band_hz must be (low, high) with 0 < low < high, got {band_hz!r}")
        if hi < fs / 2:
            sos = signal.butter(2, [lo, hi], btype="bandpass", fs=fs, output="sos")
            scale = 1.0 / math.sqrt(_zero_phase_power_gain(sos))
            n = act.shape[-1]
            if n <= _padlen(sos):
                raise InputError(
                    f"{n} samples are too few to band-limit at {fs} Hz; give more samples "
                    "or band_hz=None"
                )
            w1 = scale * signal.sosfiltfilt(sos, w1, axis=-1)
            w2 = scale * signal.sosfiltfilt(sos, w2, axis=-1)
    return np.asarray(noise_gain * act * w1 + baseline_mV * w2, dtype=float)


def expected_envelope(
    activation: ArrayLike, *, noise_gain: float = 1.0, baseline_mV: float = 0.005
) -> FloatArray:
    """Mean rectified EMG of :func:`synthetic_emg` for a given activation (mV).

    ``sqrt(2 / pi) * sqrt((noise_gain * activation)^2 + baseline_mV^2)``, the mean of
    ``|N(0, s^2)|``. The low-pass of :func:`envelope` has unit gain at 0 Hz, so this is
    also the mean envelope over a steady stretch.

    Parameters
    ----------
    activation : array_like, any shape
        Activation, >= 0 (dimensionless, as in :func:`synthetic_emg`).
    noise_gain, baseline_mV : float
        As in :func:`synthetic_emg` (mV).

    Returns
    -------
    ndarray
        Expected envelope (mV), the shape of `activation`.
    """
    act = np.asarray(activation, dtype=float)
    return MEAN_ABS_NORMAL * np.sqrt((noise_gain * act) ** 2 + baseline_mV**2)


def _padlen(sos: FloatArray) -> int:
    # The default edge padding of scipy.signal.sosfiltfilt.
    n_zeros = min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
    return 3 * (2 * len(sos) + 1 - n_zeros)


def envelope(
    emg: ArrayLike,
    fs_hz: float,
    cutoff_hz: float = 5.0,
    order: int = 2,
) -> FloatArray:
    """EMG envelope: full-wave rectification, then a zero-lag Butterworth low-pass.

    ``u = max(0, filtfilt(butter(order, cutoff_hz), |emg|))``. The filter is run forward
    and backward (:func:`scipy.signal.sosfiltfilt`), so it has no phase lag (an envelope
    is not delayed relative to the activation), an effective order of ``2 * order`` and
    gain 1 at 0 Hz (the mean rectified EMG is kept), ``1/2`` at `cutoff_hz`. Filter
    ringing can dip slightly below zero after a sharp drop; that is clipped at 0.

    The defaults suit the paper's 100 Hz recordings (Nyquist 50 Hz): the human-robot
    target ``18.5 sin(3.04 t) sin(2.51 t)`` has components at 0.09 and 0.88 Hz, so
    activation changes of interest lie below a few Hz, which 5 Hz passes while averaging
    the rectified noise over about 0.1 s.

    Parameters
    ----------
    emg : array_like, shape (..., n_samples)
        EMG (mV).
    fs_hz : float
        Sampling rate (Hz), > 0.
    cutoff_hz : float, default 5.0
        Low-pass cutoff (Hz), ``0 < cutoff_hz < fs_hz / 2``.
    order : int, default 2
        Butterworth order of one pass (>= 1).

    Returns
    -------
    ndarray, shape (..., n_samples)
        Envelope (mV), >= 0.

    Raises
    ------
    InputError
        For a bad rate, cutoff or order, or a signal shorter than the filter's edge padding.
    """
    x = np.asarray(emg, dtype=float)
    if x.ndim == 0:
        raise InputError("emg must be an array of samples, got a scalar")
    fs = _check_fs(fs_hz)
    fc = float(cutoff_hz)
    if not (math.isfinite(fc) and 0 < fc < fs / 2):
        raise InputError(
            f"cutoff_hz must be in (0, fs_hz / 2) = (0, {fs / 2:g}) Hz, got {cutoff_hz!r}"
        )
    if isinstance(order, bool) or not isinstance(order, int | np.integer) or order < 1:
        raise InputError(f"order must be an integer >= 1, got {order!r}")
    sos = signal.butter(int(order), fc, btype="lowpass", fs=fs, output="sos")
    n = x.shape[-1]
    if n <= _padlen(sos):
        raise InputError(f"emg has {n} samples; the zero-lag filter needs more than {_padlen(sos)}")
    y = signal.sosfiltfilt(sos, np.abs(x), axis=-1)
    return np.asarray(np.maximum(y, 0.0), dtype=float)


# ------------------------------------------------------------------------------ calibration


@dataclass(frozen=True)
class CalibrationProtocol:
    """Isometric calibration holds (Methods, "Experiment protocol and procedure").

    The participant, wrist locked at 0 deg, produces each torque level for `hold_s`, first
    every flexion level then every extension level, with `rest_s` of rest between holds.
    Our timeline also starts and ends with a rest of `rest_s` (the paper only says
    "between"), so the first hold follows a resting baseline and the last one is not cut.

    Attributes
    ----------
    levels_Nm : tuple of float
        Torque magnitudes (Nm), in order.
    directions : tuple of {"flexion", "extension"}
        Order of the directions.
    hold_s : float
        Hold duration (s).
    rest_s : float
        Rest between holds (s).
    """

    levels_Nm: tuple[float, ...] = (1.0, 2.0, 3.0, 4.0)
    directions: tuple[Literal["flexion", "extension"], ...] = ("flexion", "extension")
    hold_s: float = 2.0
    rest_s: float = 5.0

    @property
    def duration_s(self) -> float:
        """Total duration (s): one rest before each hold, plus a final rest."""
        n = len(self.levels_Nm) * len(self.directions)
        return n * (self.rest_s + self.hold_s) + self.rest_s

    def _holds(self) -> list[tuple[str, float, float, float]]:
        rows = []
        t = 0.0
        for direction in self.directions:
            for level in self.levels_Nm:
                t += self.rest_s
                rows.append((str(direction), float(level), t, t + self.hold_s))
                t += self.hold_s
        return rows

    def segments(self) -> pd.DataFrame:
        """The holds, in order.

        Returns
        -------
        pandas.DataFrame
            One row per hold, columns ``direction`` (str), ``level_Nm`` (float),
            ``start_s`` and ``stop_s`` (float, s, from the start of the recording).
        """
        return pd.DataFrame(self._holds(), columns=["direction", "level_Nm", "start_s", "stop_s"])

    def target_torques(self, fs_hz: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Requested torque magnitudes on a uniform time grid.

        Parameters
        ----------
        fs_hz : float
            Sampling rate (Hz).

        Returns
        -------
        t : ndarray, shape (n,)
            Times (s), ``k / fs_hz`` for ``k = 0 .. n-1`` with ``n = round(duration_s fs_hz)``.
        flexion_Nm, extension_Nm : ndarray, shape (n,)
            Requested flexion and extension torque magnitudes (Nm, >= 0), 0 at rest.
        """
        fs = _check_fs(fs_hz)
        t = np.arange(round(self.duration_s * fs)) / fs
        out = {"flexion": np.zeros_like(t), "extension": np.zeros_like(t)}
        for direction, level, start, stop in self._holds():
            out[direction][(t >= start) & (t < stop)] = level
        return t, out["flexion"], out["extension"]


def calibration_protocol() -> CalibrationProtocol:
    """The paper's calibration: flexion then extension at 1, 2, 3, 4 Nm, 2 s each, 5 s rest.

    Returns
    -------
    CalibrationProtocol
        With the paper's values (see :class:`CalibrationProtocol` for the timeline).
    """
    return CalibrationProtocol()


def hold_levels(
    envelope_mV: ArrayLike,
    fs_hz: float,
    direction: Literal["flexion", "extension"],
    protocol: CalibrationProtocol | None = None,
    *,
    skip_s: float = 0.5,
    trim_end_s: float = 0.25,
) -> tuple[FloatArray, FloatArray]:
    """Mean envelope over each hold of one direction of a calibration recording.

    Each hold ``[start_s, stop_s)`` is averaged over ``[start_s + skip_s, stop_s -
    trim_end_s)``: the first 0.5 s are skipped because the participant ramps up to the
    requested torque and settles, and the zero-lag envelope filter spreads each edge of the
    hold by about 0.1 s on both sides (at the default 5 Hz), which the 0.25 s trimmed at the
    end removes.

    Parameters
    ----------
    envelope_mV : array_like, shape (..., n_samples)
        Envelope of one muscle's EMG over the whole protocol, sample 0 at time 0 (mV).
    fs_hz : float
        Sampling rate (Hz).
    direction : {"flexion", "extension"}
        Which holds to average: the flexor's envelope over flexion holds, say.
    protocol : CalibrationProtocol, optional
        Default :func:`calibration_protocol`.
    skip_s, trim_end_s : float
        Seconds left out at the start and at the end of each hold (>= 0, together shorter
        than the hold).

    Returns
    -------
    levels_mV : ndarray, shape (..., n_holds)
        Mean envelope per hold (mV).
    torques_Nm : ndarray, shape (n_holds,)
        The requested torque magnitudes of those holds (Nm).

    Raises
    ------
    InputError
        For an unknown direction, bad trims, or a recording shorter than the protocol.
    """
    proto = calibration_protocol() if protocol is None else protocol
    fs = _check_fs(fs_hz)
    u = np.asarray(envelope_mV, dtype=float)
    if u.ndim == 0:
        raise InputError("envelope_mV must be an array of samples, got a scalar")
    if direction not in proto.directions:
        raise InputError(f"direction must be one of {proto.directions}, got {direction!r}")
    if not (skip_s >= 0 and trim_end_s >= 0 and skip_s + trim_end_s < proto.hold_s):
        raise InputError(
            f"skip_s and trim_end_s must be >= 0 and leave part of the {proto.hold_s} s hold; "
            f"got {skip_s!r} and {trim_end_s!r}"
        )
    holds = [h for h in proto._holds() if h[0] == direction]
    end_s = max(h[3] for h in holds)
    t = np.arange(u.shape[-1]) / fs
    if t.size == 0 or t[-1] < end_s - 1.0 / fs:
        raise InputError(
            f"the recording lasts {u.shape[-1] / fs:g} s but the {direction} holds end at "
            f"{end_s:g} s; pass the whole calibration recording"
        )
    levels = []
    for _, _, start, stop in holds:
        on = (t >= start + skip_s) & (t < stop - trim_end_s)
        levels.append(np.mean(u[..., on], axis=-1))
    return np.stack(levels, axis=-1), np.array([h[1] for h in holds])


@dataclass(frozen=True)
class Calibration:
    """Torque model of one muscle, ``tau = a u + b`` (eq. eq:regression).

    Attributes
    ----------
    a : float
        Gain (Nm per mV of envelope), > 0.
    b : float
        Offset (Nm), > 0.
    at_bound : bool
        True when a positivity bound was active in the fit (see :func:`fit_calibration`).
    """

    a: float
    b: float
    at_bound: bool = False

    def torque(self, u: ArrayLike) -> FloatArray | float:
        """Muscle torque magnitude (Nm) from envelope `u` (mV): ``a u + b``.

        Parameters
        ----------
        u : array_like
            Envelope (mV).

        Returns
        -------
        float or ndarray
            Torque (Nm), the shape of `u`.
        """
        out = self.a * np.asarray(u, dtype=float) + self.b
        return float(out) if out.ndim == 0 else out


def fit_calibration(
    envelope_levels: ArrayLike,
    torques_Nm: ArrayLike,
    *,
    min_coefficient: float = 1e-6,
) -> Calibration:
    """Fit ``tau = a u + b`` with ``a, b > 0`` by bounded linear least squares.

    Minimises ``sum_k (a u_k + b - tau_k)^2`` subject to ``a >= min_coefficient`` and
    ``b >= min_coefficient`` (:func:`scipy.optimize.lsq_linear`).

    If the unconstrained fit has ``b < 0`` (the line would cross zero torque at a positive
    envelope, as when the lowest level sits near the EMG noise floor), the constrained
    optimum puts ``b`` on its bound, ``b = min_coefficient`` (practically a line through
    the origin), and ``a`` is then the least-squares slope of that line; ``at_bound`` is set
    to True so such participants can be listed. The same holds for ``a`` (an envelope that
    does not grow with torque: a wrong channel or a failed recording).

    Parameters
    ----------
    envelope_levels : array_like, shape (n,)
        Mean envelope of each calibration hold (mV); see :func:`hold_levels`.
    torques_Nm : array_like, shape (n,)
        Torque magnitudes of those holds (Nm, >= 0; pass extension torques as positive).
    min_coefficient : float, default 1e-6
        Lower bound for ``a`` (Nm/mV) and ``b`` (Nm), > 0: the paper's strict ``a, b > 0``.

    Returns
    -------
    Calibration
        ``a`` (Nm/mV), ``b`` (Nm) and whether a bound was active.

    Raises
    ------
    InputError
        For mismatched or too few points, non-finite values, negative torques, or
        envelope levels that are all equal.
    """
    u = np.asarray(envelope_levels, dtype=float)
    tau = np.asarray(torques_Nm, dtype=float)
    if u.ndim != 1 or tau.shape != u.shape:
        raise InputError(
            f"envelope_levels {u.shape} and torques_Nm {tau.shape} must be 1-D of equal length"
        )
    if u.size < 2:
        raise InputError("fit_calibration needs at least 2 (envelope, torque) points")
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(tau))):
        raise InputError("envelope_levels and torques_Nm must be finite; drop missing holds")
    if np.any(tau < 0):
        raise InputError("torques_Nm must be magnitudes >= 0; pass extension torques as positive")
    if np.ptp(u) == 0:
        raise InputError("envelope_levels are all equal; the gain a cannot be fitted")
    if not (math.isfinite(min_coefficient) and min_coefficient > 0):
        raise InputError(f"min_coefficient must be a finite number > 0, got {min_coefficient!r}")
    design = np.column_stack([u, np.ones_like(u)])
    res = optimize.lsq_linear(
        design, tau, bounds=([min_coefficient, min_coefficient], [np.inf, np.inf]), method="bvls"
    )
    a, b = (float(v) for v in res.x)
    active = bool(np.any(res.active_mask != 0))
    return Calibration(a=a, b=b, at_bound=active)


# ------------------------------------------------------------------------------- effort


def human_effort(
    tau_flexor: ArrayLike, tau_extensor: ArrayLike, axis: int = -1
) -> FloatArray | float:
    r"""Human effort of a trial, eq. e:humaneffort: ``mean(tau_f + |tau_e|)`` along `axis`.

    The discrete form of :math:`\frac{1}{T}\int_0^T \tau_f(t) + |\tau_e(t)|\,dt` for
    uniformly sampled data (plain mean, no trapezoid rule): the averaged coactivation of
    the wrist flexor and extensor. `tau_extensor` may be signed (extension negative) or a
    magnitude; `tau_flexor` is used as given (a calibrated torque, positive).

    Parameters
    ----------
    tau_flexor, tau_extensor : array_like, shape (..., n_samples)
        Calibrated muscle torques (Nm), broadcast against each other.
    axis : int, default -1
        Sample axis.

    Returns
    -------
    float or ndarray, shape (...)
        Effort (Nm).
    """
    f = np.asarray(tau_flexor, dtype=float)
    e = np.asarray(tau_extensor, dtype=float)
    out = np.mean(f + np.abs(e), axis=axis)
    return float(out) if np.ndim(out) == 0 else np.asarray(out)


def cocontraction(tau_flexor: ArrayLike, tau_extensor: ArrayLike) -> FloatArray:
    """Co-contraction torque, sample by sample: ``min(|tau_f|, |tau_e|)``.

    The torque that each muscle produces against the other, which stiffens the wrist
    without moving it; the net torque is ``|tau_f| - |tau_e|``, and
    ``|tau_f| + |tau_e| = |net| + 2 * cocontraction``. Averaged over a trial it is an
    alternative to :func:`human_effort`, which also counts the net torque.

    Parameters
    ----------
    tau_flexor, tau_extensor : array_like, shape (..., n_samples)
        Muscle torques (Nm), broadcast against each other.

    Returns
    -------
    ndarray, shape (..., n_samples)
        Co-contraction torque (Nm), >= 0.
    """
    f = np.abs(np.asarray(tau_flexor, dtype=float))
    e = np.abs(np.asarray(tau_extensor, dtype=float))
    return np.asarray(np.minimum(f, e), dtype=float)
