"""Trial measures: RMS error and effort, SNR, correlation, delay, decoded target.

Every function works on uniformly sampled data along one axis (the last, by default) and
broadcasts over the others, so a stack of trials, shape (n_trials, n_samples), gives one
value per trial. Integrals over a trial, ``(1/T) int_0^T ... dt``, are taken as the plain
mean of the samples (rectangle rule on a uniform grid, no trapezoid end correction): for
the paper's 100 Hz recordings the two differ by one half-sample weight at each end.
"""

from __future__ import annotations

import warnings
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal as sps

from soie._errors import InputError

__all__ = [
    "decode_target",
    "pearson_r",
    "rms",
    "rms_error",
    "snr_db",
    "xcorr_delay",
]

FloatArray = NDArray[np.float64]


def _float(x: ArrayLike, name: str) -> FloatArray:
    a = np.asarray(x, dtype=float)
    if a.ndim == 0:
        raise InputError(f"{name} must be an array of samples, got a scalar")
    return a


def _maybe_scalar(a: FloatArray) -> FloatArray | float:
    return float(a) if a.ndim == 0 else a


def rms(x: ArrayLike, axis: int = -1) -> FloatArray | float:
    r"""Root mean square, ``sqrt(mean(x**2))`` along `axis`.

    For uniformly sampled data this is the discrete form of
    :math:`(\frac{1}{T}\int_0^T x(t)^2 dt)^{1/2}`; the mean is plain, not trapezoidal.
    Applied to the interaction torque it is the paper's *effort* (eq. e:effort).

    NaN samples (invalid device samples) are omitted: the mean is over the other samples
    (``numpy.nanmean``), and is NaN only where every sample is NaN. Without NaN the result
    is ``sqrt(mean(x**2))`` exactly, bit for bit.

    Parameters
    ----------
    x : array_like, shape (..., n_samples)
        Samples (any unit).
    axis : int, default -1
        Sample axis.

    Returns
    -------
    float or ndarray, shape (...)
        RMS in the unit of `x`. The mean is not removed: a sine of amplitude A gives
        ``A / sqrt(2)`` over whole periods, a constant c gives ``|c|``.
    """
    a = _float(x, "x")
    sq = np.square(a)
    if np.isnan(sq).any():
        with warnings.catch_warnings():  # an all-NaN slice is NaN, without a warning
            warnings.simplefilter("ignore", RuntimeWarning)
            mean = np.nanmean(sq, axis=axis)
    else:
        mean = np.mean(sq, axis=axis)
    return _maybe_scalar(np.sqrt(mean))


def rms_error(target: ArrayLike, actual: ArrayLike, axis: int = -1) -> FloatArray | float:
    r"""Tracking error, eq. e:error: ``sqrt(mean((target - actual)**2))`` along `axis`.

    The discrete form of :math:`(\frac{1}{T}\int_0^T [q^*(t) - q(t)]^2 dt)^{1/2}` for
    uniformly sampled data, as a plain mean over the trial's samples (no trapezoid rule).
    NaN samples (invalid device samples) are omitted, as in :func:`rms`.

    Parameters
    ----------
    target : array_like, shape (..., n_samples)
        Target ``q*`` (deg, say).
    actual : array_like, shape (..., n_samples)
        Position ``q``, same unit; broadcast against `target`.
    axis : int, default -1
        Sample axis.

    Returns
    -------
    float or ndarray, shape (...)
        RMS error in the unit of the inputs.
    """
    t = _float(target, "target")
    q = _float(actual, "actual")
    return rms(t - q, axis=axis)


def snr_db(signal: ArrayLike, estimate: ArrayLike, axis: int = -1) -> FloatArray | float:
    r"""Signal-to-noise ratio of `estimate` as a copy of `signal`, in dB.

    ``SNR = 10 log10(P_signal / P_noise)`` with

    - ``P_signal = mean(signal**2)``: average power of the true signal (the target);
    - ``P_noise = mean((estimate - signal)**2)``: average power of the estimation error.

    The mean is **not** removed from either. The multisine target of the experiments is
    (nearly) zero-mean over a trial, so subtracting its mean hardly changes ``P_signal``; in
    the noise, a constant offset (a sensing bias, the very thing the conditions vary) is
    part of the error and must count, so it is kept.

    Parameters
    ----------
    signal : array_like, shape (..., n_samples)
        True signal, e.g. the target ``q*``.
    estimate : array_like, shape (..., n_samples)
        Its estimate, e.g. the target decoded from interaction torque; same unit, broadcast
        against `signal`.
    axis : int, default -1
        Sample axis.

    Returns
    -------
    float or ndarray, shape (...)
        SNR in dB. Edge cases, without warnings: an exact copy (``P_noise = 0``) gives
        ``+inf``; a zero signal with a non-zero error gives ``-inf``; both zero gives NaN.
    """
    s = _float(signal, "signal")
    e = _float(estimate, "estimate")
    p_sig = np.mean(np.square(s), axis=axis)
    p_noise = np.mean(np.square(e - s), axis=axis)
    p_sig, p_noise = np.broadcast_arrays(p_sig, p_noise)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = 10.0 * (np.log10(p_sig) - np.log10(p_noise))
    out = np.where(p_noise == 0, np.inf, out)
    out = np.where(p_sig == 0, -np.inf, out)
    out = np.where((p_sig == 0) & (p_noise == 0), np.nan, out)
    return _maybe_scalar(np.asarray(out, dtype=float))


def pearson_r(a: ArrayLike, b: ArrayLike, axis: int = -1) -> FloatArray | float:
    """Pearson correlation coefficient along `axis`, vectorised over the other axes.

    ``r = sum(da * db) / sqrt(sum(da**2) sum(db**2))`` with ``da = a - mean(a)``,
    ``db = b - mean(b)``; the same value as :func:`scipy.stats.pearsonr` (up to rounding).

    Parameters
    ----------
    a, b : array_like, shape (..., n_samples)
        Samples, broadcast against each other.
    axis : int, default -1
        Sample axis.

    Returns
    -------
    float or ndarray, shape (...)
        r in [-1, 1]; NaN where either input is constant along `axis`.
    """
    x = _float(a, "a")
    y = _float(b, "b")
    x, y = np.broadcast_arrays(x, y)
    dx = x - np.mean(x, axis=axis, keepdims=True)
    dy = y - np.mean(y, axis=axis, keepdims=True)
    num = np.sum(dx * dy, axis=axis)
    den = np.sqrt(np.sum(dx * dx, axis=axis) * np.sum(dy * dy, axis=axis))
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(den > 0, num / den, np.nan)
    return _maybe_scalar(np.clip(r, -1.0, 1.0))


def xcorr_delay(
    reference: ArrayLike,
    delayed: ArrayLike,
    dt: float,
    max_lag_s: float | None = None,
    *,
    scaling: Literal["overlap", "unbiased", "none"] = "overlap",
) -> FloatArray | float:
    """Delay of `delayed` behind `reference` from the peak of their cross-correlation.

    Both signals have their mean removed. The cross-correlation at lag ``k`` (samples) is
    ``c[k] = sum_n delayed[n + k] * reference[n]`` over the samples where both exist,
    scaled as chosen by `scaling`. The delay is ``k* dt`` where ``k*``
    maximises ``c`` (the largest *positive* correlation: an inverted copy is not a match),
    refined to sub-sample precision by fitting a parabola through ``c[k*-1], c[k*], c[k*+1]``.
    It is **positive when `delayed` lags `reference`**: ``delayed(t) = reference(t - D)``
    gives ``+D``.

    Parameters
    ----------
    reference : array_like, shape (..., n_ref)
        Reference signal, e.g. the true target.
    delayed : array_like, shape (..., n_del)
        Signal expected to lag it, e.g. the predicted target. Leading axes broadcast.
    dt : float
        Sample period (s), > 0.
    max_lag_s : float, optional
        Search lags in ``[-max_lag_s, max_lag_s]``. Default: half the shorter signal,
        ``(min(n_ref, n_del) // 2) * dt``, so that every candidate lag keeps at least half
        of the samples in the overlap.
    scaling : {"overlap", "unbiased", "none"}, default "overlap"
        ``"overlap"``: at each lag, the Pearson correlation of the two overlapping
        segments (each with its own mean removed). An exact shifted copy then scores 1 at
        the true lag whatever the overlap, which removes the pull towards zero lag that
        the raw sum shows on finite, non-periodic trials (about -27 ms for the robot-robot
        multisine shifted by 0.237 s in 10 s at 100 Hz, against about 0.01 ms here).
        ``"unbiased"``: the raw sum divided by the number of overlapping samples (errors of
        about 10 ms on that example). ``"none"``: the raw sum of the mean-removed signals,
        as MATLAB's ``xcorr`` default.

    Returns
    -------
    float or ndarray, shape (...)
        Delay (s). NaN where either signal is constant or has a non-finite sample.

    Raises
    ------
    InputError
        For ``dt <= 0``, a negative or too small `max_lag_s`, or an unknown `scaling`.
    """
    if not (np.isfinite(dt) and dt > 0):
        raise InputError(f"dt must be a finite sample period > 0 s, got {dt!r}")
    if scaling not in ("overlap", "unbiased", "none"):
        raise InputError(f"scaling must be 'overlap', 'unbiased' or 'none', got {scaling!r}")
    r = _float(reference, "reference")
    d = _float(delayed, "delayed")
    nr, nd = r.shape[-1], d.shape[-1]
    if min(nr, nd) < 3:
        raise InputError("xcorr_delay needs at least 3 samples in each signal")
    lead = np.broadcast_shapes(r.shape[:-1], d.shape[:-1])
    r = np.broadcast_to(r, (*lead, nr))
    d = np.broadcast_to(d, (*lead, nd))
    missing = ~(np.all(np.isfinite(r), axis=-1) & np.all(np.isfinite(d), axis=-1))
    r = np.where(np.isfinite(r), r, 0.0)
    d = np.where(np.isfinite(d), d, 0.0)
    r = r - r.mean(axis=-1, keepdims=True)
    d = d - d.mean(axis=-1, keepdims=True)

    if max_lag_s is None:
        kmax = min(nr, nd) // 2
    else:
        if not (np.isfinite(max_lag_s) and max_lag_s >= 0):
            raise InputError(f"max_lag_s must be a finite number >= 0 s, got {max_lag_s!r}")
        kmax = int(np.floor(max_lag_s / dt + 1e-9))
        kmax = min(kmax, min(nr, nd) - 1)
    if kmax < 1:
        raise InputError(f"max_lag_s={max_lag_s!r} allows no lag other than 0; give at least dt")

    lags_all = sps.correlation_lags(nd, nr, mode="full")
    keep = np.abs(lags_all) <= kmax
    lags = lags_all[keep]
    c = sps.fftconvolve(d, r[..., ::-1], mode="full", axes=-1)[..., keep]

    if scaling == "unbiased":
        # Overlap for lag k: reference samples n in [max(0, -k), min(nr, nd - k)),
        # delayed samples n + k.
        count = np.minimum(nr, nd - lags) - np.maximum(0, -lags)
        c = c / count
    elif scaling == "overlap":
        c = _overlap_pearson(r, d, c, lags)

    i = np.argmax(c, axis=-1)
    m = c.shape[-1]
    im = np.clip(i - 1, 0, m - 1)
    ip = np.clip(i + 1, 0, m - 1)
    y0 = np.take_along_axis(c, i[..., None], axis=-1)[..., 0]
    ym = np.take_along_axis(c, im[..., None], axis=-1)[..., 0]
    yp = np.take_along_axis(c, ip[..., None], axis=-1)[..., 0]
    curv = ym - 2.0 * y0 + yp
    interior = (i > 0) & (i < m - 1) & (curv < 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(interior, 0.5 * (ym - yp) / curv, 0.0)
    frac = np.clip(frac, -0.5, 0.5)
    delay = (lags[i] + frac) * dt

    flat = (np.ptp(r, axis=-1) == 0) | (np.ptp(d, axis=-1) == 0) | missing
    delay = np.where(flat, np.nan, delay)
    return _maybe_scalar(np.asarray(delay, dtype=float))


def _overlap_pearson(
    r: FloatArray, d: FloatArray, c: FloatArray, lags: NDArray[np.intp]
) -> FloatArray:
    """Pearson r between the overlapping segments at each lag, from running sums.

    `c` holds the raw lagged products ``sum_n d[n + k] r[n]`` for `lags`.
    """
    nr, nd = r.shape[-1], d.shape[-1]
    n0 = np.maximum(0, -lags)  # first reference sample in the overlap
    n1 = np.minimum(nr, nd - lags)  # one past the last
    count = (n1 - n0).astype(float)

    def window(x: FloatArray, start: NDArray[np.intp], stop: NDArray[np.intp]) -> FloatArray:
        cs = np.concatenate([np.zeros((*x.shape[:-1], 1)), np.cumsum(x, axis=-1)], axis=-1)
        return np.take(cs, stop, axis=-1) - np.take(cs, start, axis=-1)

    sr = window(r, n0, n1)
    sd = window(d, n0 + lags, n1 + lags)
    cov = c - sr * sd / count
    var_r = window(r * r, n0, n1) - sr * sr / count
    var_d = window(d * d, n0 + lags, n1 + lags) - sd * sd / count
    den = np.sqrt(np.clip(var_r, 0.0, None) * np.clip(var_d, 0.0, None))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den > 0, cov / den, 0.0)


def decode_target(
    sensed_target: ArrayLike, torque: ArrayLike, stiffness: ArrayLike
) -> FloatArray | float:
    """Target prediction from own sensing plus interaction torque (SPEC §4, e:prediction).

    ``eta_hat = eta_tilde + tau / L``: the agent's sensed target `sensed_target`
    (``eta_tilde``) plus the interaction torque `torque` (``tau``) divided by the
    stiffness `stiffness` (``L``, the position gain of the impedance controller). The
    ratio ``tau / L`` is the angle by which the partner's pull would displace the agent's
    own spring, i.e. the partner's correction of the target expressed as an angle. The
    function only evaluates the formula: which stiffness and torque sign convention to use
    is the caller's (the one of the controller that produced the data).

    Parameters
    ----------
    sensed_target : array_like, shape (..., n_samples)
        Sensed target (rad, or deg: any angle unit).
    torque : array_like, shape (..., n_samples)
        Interaction torque (Nm), broadcast against `sensed_target`.
    stiffness : array_like
        Stiffness ``L`` (Nm per the angle unit of `sensed_target`, e.g. Nm/rad), > 0;
        a scalar or an array broadcast against the others (a gain schedule).

    Returns
    -------
    float or ndarray
        Predicted target, in the angle unit of `sensed_target`.

    Raises
    ------
    InputError
        If any stiffness is not finite and > 0 (zero stiffness decodes nothing).
    """
    eta = np.asarray(sensed_target, dtype=float)
    tau = np.asarray(torque, dtype=float)
    lam = np.asarray(stiffness, dtype=float)
    bad = ~(np.isfinite(lam) & (lam > 0))
    if np.any(bad):
        raise InputError(
            "stiffness must be finite and > 0 everywhere to decode the target from torque; "
            f"got {lam[bad].flat[0]!r}"
        )
    return _maybe_scalar(np.asarray(eta + tau / lam, dtype=float))
