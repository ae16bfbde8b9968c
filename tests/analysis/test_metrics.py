"""Tests for soie.analysis.metrics against hand-computed values."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy import stats

from soie._errors import InputError
from soie.analysis.metrics import (
    pearson_r,
    rms,
    rms_error,
    snr_db,
    xcorr_delay,
)

DT = 0.01  # s, the paper's 100 Hz recording


def multisine(t: np.ndarray) -> np.ndarray:
    """Robot-robot target (deg), eq. b_traj with alpha = 2.031, beta = 1.093 rad/s."""
    return 18.5 * np.sin(2.031 * t) * np.sin(1.093 * t)


# ---------------------------------------------------------------- rms, rms_error


def test_rms_of_sine_is_amplitude_over_sqrt2() -> None:
    # 4 whole periods, 250 samples each: sum(sin^2) = N/2 exactly, so only rounding remains.
    n = 1000
    x = 3.0 * np.sin(2 * np.pi * 4 * np.arange(n) / n)
    assert rms(x) == pytest.approx(3.0 / np.sqrt(2), rel=1e-12)


def test_rms_of_constant_is_its_magnitude() -> None:
    assert rms(np.full(17, -2.5)) == pytest.approx(2.5, rel=1e-15)


def test_rms_along_axis_and_shape() -> None:
    x = np.stack([np.full(5, 1.0), np.full(5, 2.0), np.array([3.0, -3.0, 3.0, -3.0, 3.0])])
    np.testing.assert_allclose(rms(x), [1.0, 2.0, 3.0], rtol=1e-15)
    np.testing.assert_allclose(rms(x.T, axis=0), [1.0, 2.0, 3.0], rtol=1e-15)


def test_rms_error_hand_computed() -> None:
    target = np.array([0.0, 1.0, 2.0, 3.0])
    actual = np.array([1.0, 1.0, 0.0, 3.0])
    # errors (-1, 0, 2, 0): mean of squares 5/4.
    assert rms_error(target, actual) == pytest.approx(np.sqrt(5 / 4), rel=1e-15)


def test_rms_error_is_plain_mean_not_trapezoid() -> None:
    # Trapezoid weights would halve the end samples: sqrt((0.5*4 + 0 + 0.5*0)/2) = 1.
    e = np.array([2.0, 0.0, 0.0])
    assert rms_error(e, np.zeros(3)) == pytest.approx(np.sqrt(4 / 3), rel=1e-15)


def _old_rms(x: np.ndarray, axis: int = -1) -> np.ndarray:
    """The formula before NaN samples were omitted: ``sqrt(mean(x**2))``."""
    return np.sqrt(np.mean(np.square(x), axis=axis))


@pytest.mark.parametrize("shape", [(1,), (7,), (1000,), (3, 257), (4, 5, 6), (64, 1001)])
def test_rms_without_nan_is_bit_for_bit_the_plain_formula(shape) -> None:
    rng = np.random.default_rng(sum(shape))
    x = rng.normal(0.0, 10.0, shape) * rng.uniform(0.0, 3.0, shape)
    for axis in range(-len(shape), len(shape)):
        assert np.array_equal(rms(x, axis=axis), _old_rms(x, axis=axis))
        assert np.array_equal(rms(x.T, axis=axis), _old_rms(x.T, axis=axis))
    if len(shape) > 1:  # a strided view, as the callers pass (one robot of a stack)
        v = x[..., ::2]
        assert np.array_equal(rms(v, axis=0), _old_rms(v, axis=0))
        assert np.array_equal(rms(v), _old_rms(v))
    y = rng.normal(0.0, 1.0, shape)
    assert np.array_equal(rms_error(x, y), _old_rms(x - y))


def test_rms_omits_nan_samples() -> None:
    x = np.array([3.0, np.nan, -4.0, np.nan])
    assert rms(x) == pytest.approx(np.sqrt(25 / 2), rel=1e-15)
    stack = np.array([[1.0, np.nan, 1.0], [2.0, 2.0, 2.0]])
    np.testing.assert_array_equal(rms(stack), [1.0, 2.0])
    # a row without NaN gives the plain formula's bits even beside rows with NaN
    rng = np.random.default_rng(7)
    z = rng.normal(size=(3, 101))
    z[0, 5] = np.nan
    assert np.array_equal(rms(z)[1:], _old_rms(z[1:]))


def test_rms_all_nan_gives_nan_without_warning() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.isnan(rms(np.full(4, np.nan)))
        got = rms(np.array([[np.nan, np.nan], [1.0, np.nan]]))
    assert np.isnan(got[0]) and got[1] == 1.0


def test_rms_error_omits_samples_where_either_input_is_nan() -> None:
    target = np.array([0.0, 1.0, np.nan, 3.0])
    actual = np.array([1.0, np.nan, 5.0, 3.0])
    # valid samples 0 and 3: errors (-1, 0), mean of squares 1/2.
    assert rms_error(target, actual) == pytest.approx(np.sqrt(1 / 2), rel=1e-15)
    assert np.isnan(rms_error([np.nan, 1.0], [0.0, np.nan]))


def test_scalar_input_rejected() -> None:
    with pytest.raises(InputError, match="array of samples"):
        rms(3.0)


# ---------------------------------------------------------------- snr_db


def test_snr_sinusoid_plus_white_noise() -> None:
    rng = np.random.default_rng(20240601)
    n = 10_000
    amp, sigma = 2.0, 0.5
    signal = amp * np.sin(2 * np.pi * 50 * np.arange(n) / n)  # 50 whole periods
    noise = rng.normal(0.0, sigma, n)
    got = snr_db(signal, signal + noise)
    # Exact bookkeeping: the same formula by hand, equal up to rounding.
    assert got == pytest.approx(10 * np.log10(np.mean(signal**2) / np.mean(noise**2)), abs=1e-12)
    # Against the population value 10 log10(A^2 / (2 sigma^2)) = 9.0309 dB: P_noise is a mean of
    # n squared normals, relative s.e. sqrt(2/n), so the dB s.e. is (10/ln 10) sqrt(2/n)
    # = 0.061 dB; we allow 4 standard errors.
    se_db = 10 / np.log(10) * np.sqrt(2 / n)
    assert abs(got - 10 * np.log10(amp**2 / (2 * sigma**2))) < 4 * se_db


def test_snr_exact_copy_is_plus_inf_without_warning() -> None:
    x = np.sin(np.linspace(0, 10, 200))
    with np.errstate(all="raise"):
        assert snr_db(x, x) == np.inf


def test_snr_edge_cases() -> None:
    z = np.zeros(10)
    assert snr_db(z, np.ones(10)) == -np.inf
    assert np.isnan(snr_db(z, z))


def test_snr_keeps_bias_and_signal_mean() -> None:
    # signal 2 (constant), estimate 3: P_signal = 4, P_noise = 1 (the bias counts as noise).
    assert snr_db(np.full(8, 2.0), np.full(8, 3.0)) == pytest.approx(10 * np.log10(4.0))


def test_snr_vectorised_over_trials() -> None:
    s = np.array([[1.0, -1.0, 1.0, -1.0], [2.0, -2.0, 2.0, -2.0]])
    e = s + np.array([0.1, -0.1, 0.1, -0.1])
    np.testing.assert_allclose(snr_db(s, e), [20.0, 20 + 10 * np.log10(4.0)], rtol=1e-12)


# ---------------------------------------------------------------- pearson_r


def test_pearson_matches_scipy_vectorised() -> None:
    rng = np.random.default_rng(1)
    a = rng.normal(size=(3, 4, 50))
    b = 0.5 * a + rng.normal(size=(3, 4, 50))
    ref = stats.pearsonr(a, b, axis=-1).statistic
    # Two summation orders of the same formula: agreement to rounding.
    np.testing.assert_allclose(pearson_r(a, b), ref, rtol=0, atol=1e-13)
    np.testing.assert_allclose(
        pearson_r(np.moveaxis(a, -1, 0), np.moveaxis(b, -1, 0), axis=0), ref, atol=1e-13
    )


def test_pearson_hand_values() -> None:
    x = np.array([1.0, 2.0, 3.0, 4.0])
    assert pearson_r(x, 2 * x + 1) == pytest.approx(1.0)
    assert pearson_r(x, -x) == pytest.approx(-1.0)
    # y = (1, 3, 2, 4): dx = (-1.5, -.5, .5, 1.5), dy = same multiset -> r = 4 / 5.
    assert pearson_r(x, np.array([1.0, 3.0, 2.0, 4.0])) == pytest.approx(0.8, abs=1e-15)


def test_pearson_constant_is_nan() -> None:
    assert np.isnan(pearson_r(np.ones(5), np.arange(5.0)))


# ---------------------------------------------------------------- xcorr_delay


@pytest.mark.parametrize("delay", [0.237, 0.5, -0.131, 0.0])
def test_delay_of_shifted_multisine(delay: float) -> None:
    t = np.arange(0.0, 10.0, DT)  # 10 s robot-robot trial
    got = xcorr_delay(multisine(t), multisine(t - delay), DT)
    # 0.237 s is 23.7 samples: the fractional part comes from the parabolic fit. We observe
    # |error| <= 11 us over 550 random (start, delay) pairs; 50 us = 1/200 of a sample.
    assert got == pytest.approx(delay, abs=5e-5)


def test_delay_raw_sum_is_biased_towards_zero() -> None:
    # Why "overlap" is the default: on a 10 s, non-periodic trial the raw sum favours short
    # lags, where more samples overlap. We see 27 ms short of 0.237 s for the raw sum.
    t = np.arange(0.0, 10.0, DT)
    raw = xcorr_delay(multisine(t), multisine(t - 0.237), DT, scaling="none")
    assert raw < 0.237 - 0.01


def test_delay_sign_and_vectorised() -> None:
    t = np.arange(0.0, 20.0, DT)
    delays = np.array([0.0, 0.05, 0.24, 0.56, -0.3])
    delayed = multisine(t[None, :] - delays[:, None])
    got = xcorr_delay(multisine(t), delayed, DT)
    assert got.shape == (5,)
    # Same 50 us allowance as above.
    np.testing.assert_allclose(got, delays, atol=5e-5)
    one_by_one = [xcorr_delay(multisine(t), row, DT) for row in delayed]
    np.testing.assert_allclose(got, one_by_one, rtol=0, atol=1e-12)


def test_delay_with_noise() -> None:
    rng = np.random.default_rng(7)
    t = np.arange(0.0, 10.0, DT)
    delayed = multisine(t - 0.237) + rng.normal(0.0, 2.0, (50, t.size))  # 2 deg noise
    got = xcorr_delay(multisine(t), delayed, DT)
    # Over 200 such trials the error s.d. was 3.1 ms, bias 0.3 ms: the mean of 50 trials has
    # s.e. 0.44 ms, so 2 ms is over 4 s.e.; single trials within 15 ms (about 5 s.d.).
    assert abs(np.mean(got) - 0.237) < 2e-3
    assert np.all(np.abs(got - 0.237) < 15e-3)


def test_delay_max_lag_limits_search() -> None:
    t = np.arange(0.0, 10.0, DT)
    got = xcorr_delay(multisine(t), multisine(t - 0.9), DT, max_lag_s=0.5)
    # The true peak is outside the window, so the best lag is the window's edge (no fit there).
    assert got == pytest.approx(0.5, abs=1e-12)


def test_delay_constant_or_missing_is_nan() -> None:
    assert np.isnan(xcorr_delay(np.ones(100), np.arange(100.0), DT))
    t = np.arange(0.0, 10.0, DT)
    rows = np.stack([multisine(t - 0.2), multisine(t - 0.2)])
    rows[1, 50] = np.nan
    got = xcorr_delay(multisine(t), rows, DT)
    # The clean row is unaffected by its neighbour's gap (same 50 us allowance as above).
    assert got[0] == pytest.approx(0.2, abs=5e-5)
    assert np.isnan(got[1])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(dt=0.0), r"dt must be a finite sample period > 0"),
        (dict(dt=-0.01), r"dt must be"),
        (dict(dt=DT, max_lag_s=-1.0), r"max_lag_s must be a finite number >= 0"),
        (dict(dt=DT, max_lag_s=0.001), r"allows no lag other than 0"),
        (dict(dt=DT, scaling="coeff"), r"scaling must be"),
    ],
)
def test_delay_bad_input(kwargs, match) -> None:
    x = np.sin(np.arange(100) * 0.1)
    with pytest.raises(InputError, match=match):
        xcorr_delay(x, x, **kwargs)


def test_delay_too_short() -> None:
    with pytest.raises(InputError, match="at least 3 samples"):
        xcorr_delay([1.0, 2.0], [1.0, 2.0], DT)
