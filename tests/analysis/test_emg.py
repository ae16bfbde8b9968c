"""Tests for soie.analysis.emg: synthesis, envelope, calibration, effort."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from soie._errors import InputError
from soie.analysis.emg import (
    Calibration,
    CalibrationProtocol,
    calibration_protocol,
    cocontraction,
    envelope,
    expected_envelope,
    fit_calibration,
    hold_levels,
    human_effort,
    synthetic_emg,
)

FS = 100.0  # Hz, the paper's EMG recording rate
MEAN_ABS = math.sqrt(2 / math.pi)  # E|N(0, 1)|
# Relative s.d. of |N(0, s^2)| about its mean: sqrt(1 - 2/pi) / sqrt(2/pi).
REL_SD_ABS = math.sqrt(math.pi / 2 - 1)

# ------------------------------------------------------------------------ synthetic_emg


def test_synthetic_white_at_100hz_is_the_stated_formula() -> None:
    act = np.linspace(0.0, 1.0, 50)
    got = synthetic_emg(act, FS, np.random.default_rng(3), noise_gain=2.0, baseline_mV=0.1)
    gen = np.random.default_rng(3)
    w1 = gen.standard_normal(50)
    w2 = gen.standard_normal(50)
    # At 100 Hz the 20-450 Hz band is above Nyquist, so the noise is white: same bits.
    np.testing.assert_array_equal(got, 2.0 * act * w1 + 0.1 * w2)


def test_synthetic_same_seed_same_bits() -> None:
    act = np.ones((2, 300))
    a = synthetic_emg(act, 1000.0, 11)
    b = synthetic_emg(act, 1000.0, np.random.default_rng(11))
    np.testing.assert_array_equal(a, b)
    assert a.shape == (2, 300)


def test_synthetic_band_limited_unit_variance() -> None:
    fs = 2000.0
    x = synthetic_emg(np.full((8, 20_000), 1.0), fs, 5, baseline_mV=0.0)
    # The band-pass output is rescaled by its exact white-noise power gain: s.d. 1. With
    # 160 000 correlated samples (about 0.43 independent per sample for a 430 Hz band at
    # 2 kHz) the s.d. estimate has relative s.e. about 1/sqrt(2 * 0.43 * 160 000) = 0.27 %;
    # edge effects add a little. 1.5 % is over 4 s.e.
    assert x.std() == pytest.approx(1.0, rel=0.015)
    f, p = signal.welch(x, fs=fs, nperseg=1024, axis=-1)
    p = p.mean(axis=0)
    in_band = p[(f > 40) & (f < 400)].mean()
    # Two octaves below / one above the pass band, the 4-pole band-pass run twice is > 20 dB down.
    assert p[(f > 0) & (f < 5)].mean() < 0.01 * in_band
    assert p[f > 900].mean() < 0.01 * in_band


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(activation=[0.1, -0.2, 0.3]), r"activation must be finite and >= 0"),
        (dict(activation=1.0), r"array of samples"),
        (dict(fs_hz=0.0), r"fs_hz must be a finite sampling rate > 0"),
        (dict(noise_gain=-1.0), r"noise_gain must be"),
        (dict(baseline_mV=np.nan), r"baseline_mV must be"),
        (dict(band_hz=(300.0, 20.0)), r"band_hz must be"),
    ],
)
def test_synthetic_bad_input(kwargs, match) -> None:
    args = dict(activation=np.ones(100), fs_hz=1000.0, rng=0)
    args.update(kwargs)
    with pytest.raises(InputError, match=match):
        synthetic_emg(**args)


# ---------------------------------------------------------------------------- envelope


def test_envelope_of_constant_amplitude_noise() -> None:
    amp = 0.8  # mV
    n_ch, n = 20, 20_000
    x = synthetic_emg(np.full((n_ch, n), amp), FS, 0, baseline_mV=0.0)
    env = envelope(x, FS)
    assert env.shape == x.shape and np.all(env >= 0)
    # The low-pass has unit DC gain, so the mean envelope is E|x| = amp sqrt(2/pi). White
    # samples: the mean of 400 000 |x| has relative s.e. REL_SD_ABS / sqrt(400 000) = 0.12 %;
    # we allow 4 s.e. (and the filter's edge transients are far smaller over 200 s).
    tol = 4 * REL_SD_ABS / math.sqrt(n_ch * n)
    assert env.mean() == pytest.approx(amp * MEAN_ABS, rel=tol)
    assert expected_envelope(amp, baseline_mV=0.0) == pytest.approx(amp * MEAN_ABS)
    # Its spread is that of white |x| through the zero-phase filter |H|^2: relative s.d.
    # REL_SD_ABS * sqrt(mean |H|^4) = 0.218 (an average over ~12 samples). The s.d. estimate
    # rests on about n_ch * n / 12 = 33 000 independent values, relative s.e. ~0.4 %; 2 % is
    # 5 s.e. (we see 0.26 % off).
    sos = signal.butter(2, 5.0, fs=FS, output="sos")
    _, h = signal.sosfreqz(sos, worN=1 << 14)
    rel_sd = REL_SD_ABS * math.sqrt(np.mean(np.abs(h) ** 4))
    inner = env[:, 100:-100]  # away from the edge padding
    assert inner.std() / (amp * MEAN_ABS) == pytest.approx(rel_sd, rel=0.02)


def _half_crossing(t: np.ndarray, y: np.ndarray, level: float, lo: float, hi: float) -> float:
    """First time in [lo, hi) where y rises through level, by linear interpolation."""
    idx = np.flatnonzero((t >= lo) & (t < hi))
    i = idx[np.argmax(y[idx] >= level)]
    return float(t[i - 1] + (level - y[i - 1]) / (y[i] - y[i - 1]) * (t[i] - t[i - 1]))


def test_envelope_is_zero_lag_noise_free_step() -> None:
    t = np.arange(0.0, 8.0, 1 / FS)
    burst = ((t >= 2.0) & (t < 6.0)).astype(float)
    env = envelope(burst, FS)
    sos = signal.butter(2, 5.0, fs=FS, output="sos")
    causal = signal.sosfilt(sos, burst)
    # The forward-backward filter is symmetric about the step, which lies between samples
    # 199 and 200: the half-height crossing is at 1.995 s to rounding.
    assert _half_crossing(t, env, 0.5, 1.0, 3.0) == pytest.approx(2.0 - 0.5 / FS, abs=1e-9)
    # The one-pass filter lags by its DC group delay, sqrt(2) / (2 pi 5 Hz) = 45 ms.
    assert _half_crossing(t, causal, 0.5, 1.0, 3.0) - 2.0 > 0.03


def test_envelope_is_zero_lag_noisy_burst() -> None:
    t = np.arange(0.0, 8.0, 1 / FS)
    act = ((t >= 2.0) & (t < 6.0)).astype(float)
    x = synthetic_emg(np.broadcast_to(act, (200, t.size)), FS, 1, baseline_mV=0.0)
    env = envelope(x, FS).mean(axis=0)
    sos = signal.butter(2, 5.0, fs=FS, output="sos")
    causal = signal.sosfilt(sos, np.abs(x), axis=-1).mean(axis=0)
    level = 0.5 * MEAN_ABS
    t_zero = _half_crossing(t, env, level, 1.0, 3.0)
    t_causal = _half_crossing(t, causal, level, 1.0, 3.0)
    # Averaged over 200 bursts the envelope noise is 0.218 / sqrt(200) = 1.5 % of the plateau
    # and the edge rises 11 % of the plateau per sample, so the crossing has s.d. ~0.14 sample
    # = 1.4 ms (we see 1.9949 s); 5 ms is 3.5 s.d. and far from the causal filter's 45 ms lag.
    assert t_zero == pytest.approx(2.0 - 0.5 / FS, abs=5e-3)
    assert t_causal - t_zero > 0.03


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(fs_hz=0.0), r"fs_hz must be a finite sampling rate > 0"),
        (dict(fs_hz=-100.0), r"fs_hz must be"),
        (dict(fs_hz=np.inf), r"fs_hz must be"),
        (dict(cutoff_hz=50.0), r"cutoff_hz must be in \(0, fs_hz / 2\) = \(0, 50\) Hz"),
        (dict(cutoff_hz=0.0), r"cutoff_hz must be in"),
        (dict(cutoff_hz=80.0), r"cutoff_hz must be in"),
        (dict(order=0), r"order must be an integer >= 1"),
        (dict(order=2.0), r"order must be an integer"),
    ],
)
def test_envelope_bad_input(kwargs, match) -> None:
    args = dict(emg=np.ones(200), fs_hz=FS)
    args.update(kwargs)
    with pytest.raises(InputError, match=match):
        envelope(**args)


def test_envelope_too_short() -> None:
    with pytest.raises(InputError, match=r"samples; the zero-lag filter needs more than"):
        envelope(np.ones(5), FS)


# ------------------------------------------------------------------------- calibration


def test_protocol_matches_paper() -> None:
    p = calibration_protocol()
    seg = p.segments()
    assert list(seg["direction"]) == ["flexion"] * 4 + ["extension"] * 4
    assert list(seg["level_Nm"]) == [1.0, 2.0, 3.0, 4.0] * 2
    np.testing.assert_allclose(seg["stop_s"] - seg["start_s"], 2.0)
    np.testing.assert_allclose(seg["start_s"].iloc[1:].to_numpy() - seg["stop_s"].iloc[:-1], 5.0)
    assert seg["start_s"].iloc[0] == 5.0
    assert p.duration_s == pytest.approx(8 * 7 + 5)
    t, flex, ext = p.target_torques(FS)
    assert t.size == 6100
    assert flex.max() == 4.0 and ext.max() == 4.0
    assert not np.any((flex > 0) & (ext > 0))
    # 2 s at 100 Hz = 200 samples per hold.
    assert np.count_nonzero(flex == 3.0) == 200


TRUE_A, TRUE_B = 12.0, 0.3  # Nm/mV, Nm
GAIN, BASE = 1.0, 0.005  # mV per unit activation, mV


def _activation_for(torque: np.ndarray) -> np.ndarray:
    """Activation whose expected envelope u satisfies torque = TRUE_A u + TRUE_B."""
    u = np.where(torque > 0, (torque - TRUE_B) / TRUE_A, 0.0)
    s = np.sqrt(np.clip((u / MEAN_ABS) ** 2 - BASE**2, 0.0, None))
    return np.where(torque > 0, s / GAIN, 0.0)


def _simulate_calibration(rng: np.random.Generator, n_participants: int):
    p = calibration_protocol()
    _, flex, ext = p.target_torques(FS)
    act = np.stack([_activation_for(flex), _activation_for(ext)])  # (2, n)
    act = np.broadcast_to(act, (n_participants, *act.shape))
    emg = synthetic_emg(act, FS, rng, noise_gain=GAIN, baseline_mV=BASE)
    env = envelope(emg, FS)
    lf, tf = hold_levels(env[:, 0], FS, "flexion")
    le, te = hold_levels(env[:, 1], FS, "extension")
    return (lf, tf), (le, te)


def _fit_se() -> tuple[float, float, float]:
    """Standard errors of (a, b) from a single calibration, and the slope's attenuation.

    Each hold mean averages 1.25 s = 125 white samples of |x| (the 5 Hz envelope barely
    changes the variance of a mean over 1.25 s), relative s.d. REL_SD_ABS / sqrt(125) = 6.8 %.
    Propagated through least squares as torque noise TRUE_A * s.e.(u_k).
    """
    tau = np.array([1.0, 2.0, 3.0, 4.0])
    u = (tau - TRUE_B) / TRUE_A
    se_u = u * REL_SD_ABS / math.sqrt(125)
    x = np.column_stack([u, np.ones_like(u)])
    xtx_inv = np.linalg.inv(x.T @ x)
    cov = xtx_inv @ x.T @ np.diag((TRUE_A * se_u) ** 2) @ x @ xtx_inv
    # Noise in the regressor shrinks the slope by about mean(se_u^2) / var(u) (2.2 % here).
    attenuation = float(np.mean(se_u**2) / np.var(u))
    return float(np.sqrt(cov[0, 0])), float(np.sqrt(cov[1, 1])), attenuation


def test_calibration_recovers_a_b_single_participant() -> None:
    (lf, tf), (le, te) = _simulate_calibration(np.random.default_rng(2024), 1)
    se_a, se_b, _ = _fit_se()  # 0.95 Nm/mV, 0.12 Nm (a 300-seed simulation gives 0.93, 0.12)
    for levels, torques in ((lf[0], tf), (le[0], te)):
        cal = fit_calibration(levels, torques)
        # One participant at 100 Hz: 4 standard errors.
        assert cal.a == pytest.approx(TRUE_A, abs=4 * se_a)
        assert cal.b == pytest.approx(TRUE_B, abs=4 * se_b)
        assert cal.a > 0 and cal.b > 0


def test_calibration_recovers_a_b_on_average() -> None:
    m = 200
    (lf, tf), (le, te) = _simulate_calibration(np.random.default_rng(7), m)
    fits = [fit_calibration(lv, tf) for lv in lf] + [fit_calibration(lv, te) for lv in le]
    a = np.array([c.a for c in fits])
    b = np.array([c.b for c in fits])
    se_a, se_b, att = _fit_se()
    u_mean = float(np.mean((np.arange(1.0, 5.0) - TRUE_B) / TRUE_A))
    # Mean of 2m = 400 fits: 4 s.e. of the mean, plus the errors-in-variables bias (slope
    # down by at most `att`, intercept up by the same torque at the mean level).
    assert abs(a.mean() - TRUE_A) < 4 * se_a / math.sqrt(2 * m) + att * TRUE_A
    assert abs(b.mean() - TRUE_B) < 4 * se_b / math.sqrt(2 * m) + att * TRUE_A * u_mean
    # And the spread agrees with the propagated s.e. within 25 % (s.d. of a s.d. estimate
    # from 400 draws is ~3.5 %, the rest allows for the linearisation).
    assert a.std() == pytest.approx(se_a, rel=0.25)
    assert b.std() == pytest.approx(se_b, rel=0.25)


def test_fit_calibration_exact_line() -> None:
    u = np.array([0.1, 0.2, 0.3, 0.4])
    cal = fit_calibration(u, 2.0 * u + 0.5)
    # Noise-free data: exact up to the solver's rounding.
    assert cal.a == pytest.approx(2.0, abs=1e-10)
    assert cal.b == pytest.approx(0.5, abs=1e-10)
    assert not cal.at_bound
    np.testing.assert_allclose(cal.torque(u), 2.0 * u + 0.5, atol=1e-10)
    assert cal.torque(0.0) == pytest.approx(0.5, abs=1e-10)


def test_fit_calibration_negative_intercept_hits_bound() -> None:
    u = np.array([0.2, 0.3, 0.4, 0.5])
    tau = 10.0 * u - 1.0  # unconstrained fit: a = 10, b = -1 < 0
    eps = 1e-6
    cal = fit_calibration(u, tau, min_coefficient=eps)
    assert cal.at_bound
    assert cal.b == pytest.approx(eps, abs=1e-12)
    # With b fixed at eps, the best slope is sum(u (tau - eps)) / sum(u^2) = 7.0370...
    assert cal.a == pytest.approx(np.sum(u * (tau - eps)) / np.sum(u * u), rel=1e-9)


@pytest.mark.parametrize(
    ("u", "tau", "match"),
    [
        ([0.1, 0.2], [1.0], r"must be 1-D of equal length"),
        ([0.1], [1.0], r"at least 2"),
        ([0.1, np.nan], [1.0, 2.0], r"must be finite"),
        ([0.1, 0.2], [1.0, -2.0], r"magnitudes >= 0"),
        ([0.2, 0.2], [1.0, 2.0], r"all equal"),
    ],
)
def test_fit_calibration_bad_input(u, tau, match) -> None:
    with pytest.raises(InputError, match=match):
        fit_calibration(u, tau)


def test_hold_levels_hand_values() -> None:
    p = CalibrationProtocol(levels_Nm=(1.0, 2.0), hold_s=2.0, rest_s=1.0)
    t, flex, ext = p.target_torques(10.0)
    # Envelope equal to 10 x the requested torque, except in the first 0.5 s of each hold.
    env = 10.0 * (flex + ext)
    seg = p.segments()
    for start in seg["start_s"]:
        env[(t >= start) & (t < start + 0.5)] = 99.0
    levels, torques = hold_levels(env, 10.0, "extension", p)
    np.testing.assert_array_equal(torques, [1.0, 2.0])
    np.testing.assert_allclose(levels, [10.0, 20.0])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(direction="pronation"), r"direction must be one of"),
        (dict(skip_s=1.0, trim_end_s=1.0), r"leave part of the 2.0 s hold"),
        (dict(skip_s=-0.1), r"must be >= 0"),
        (dict(envelope_mV=np.ones(100)), r"pass the whole calibration recording"),
    ],
)
def test_hold_levels_bad_input(kwargs, match) -> None:
    args = dict(envelope_mV=np.ones(6100), fs_hz=FS, direction="flexion")
    args.update(kwargs)
    with pytest.raises(InputError, match=match):
        hold_levels(**args)


def test_calibration_is_frozen() -> None:
    cal = Calibration(a=1.0, b=0.1)
    with pytest.raises(AttributeError):
        cal.a = 2.0  # type: ignore[misc]


# ------------------------------------------------------------------------------ effort


def test_human_effort_hand_values() -> None:
    tau_f = np.array([1.0, 2.0, 3.0])
    tau_e = np.array([-1.0, 0.0, -2.0])
    # (1 + 1, 2 + 0, 3 + 2) / 3 = 3.
    assert human_effort(tau_f, tau_e) == pytest.approx(3.0)
    assert human_effort(tau_f, -tau_e) == pytest.approx(3.0)  # sign of tau_e does not matter
    stacked = human_effort(np.stack([tau_f, 2 * tau_f]), np.stack([tau_e, tau_e]))
    np.testing.assert_allclose(stacked, [3.0, 5.0])
    np.testing.assert_allclose(human_effort(tau_f[:, None], tau_e[:, None], axis=0), [3.0])


def test_cocontraction_hand_values() -> None:
    f = np.array([1.0, 2.0, 0.5])
    e = np.array([-0.5, -3.0, 0.0])
    np.testing.assert_allclose(cocontraction(f, e), [0.5, 2.0, 0.0])
    # |f| + |e| = |net| + 2 cocontraction.
    np.testing.assert_allclose(
        np.abs(f) + np.abs(e), np.abs(np.abs(f) - np.abs(e)) + 2 * cocontraction(f, e)
    )
