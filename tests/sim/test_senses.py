"""What a simulated human senses and how it learns (soie.sim.senses)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from soie import InputError
from soie.model import DEG_PER_RAD
from soie.sim.human import WristParams, soie_lambda
from soie.sim.senses import (
    RunningMean,
    VisualSense,
    felt_haptics,
    sensed_lambda,
    visual_sense,
)
from soie.sim.visual import DotCloud, cloud_offset_rms_deg


def test_visual_sense_is_the_stimulus() -> None:
    cloud = DotCloud()
    noisy = visual_sense(True, cloud=cloud)
    sharp = visual_sense(False, cloud=cloud)
    assert noisy.bias_deg == sharp.bias_deg == 0.0  # the own bias is not observable
    assert noisy.cloud_std_deg == pytest.approx(cloud_offset_rms_deg(cloud), rel=1e-15)
    # sqrt((7.01^2 + 10.01^2 0.8^2 / 3) / 8): the closed form of the stimulus.
    assert noisy.cloud_std_deg == pytest.approx(
        math.sqrt((7.01**2 + 10.01**2 * 0.8**2 / 3) / 8), rel=1e-12
    )
    assert noisy.cloud_tau_s == pytest.approx(0.4) and sharp.cloud_std_deg == 0.0


def test_cloud_correlation_time_is_half_a_lifetime() -> None:
    # Without drift the centroid's autocorrelation is the fraction of shared dots,
    # 1 - |lag| / 0.8 s: its integral over lag > 0 is 0.4 s, the Gauss-Markov tau used.
    cloud = DotCloud(angular_velocity_std_deg_s=0.0)
    gens = [np.random.default_rng(np.random.SeedSequence(7, spawn_key=(i,))) for i in range(200)]
    trials = cloud.draw(gens, duration_s=20.0)
    dt = 0.01
    t = np.arange(0.0, 20.0, dt)
    o = trials.offset_deg(t)  # (n_t, n_trials)
    var = np.mean(o**2)  # about the true mean 0 (a per-trial mean would bias the acf down)
    lags = np.arange(0, 121)  # 0 .. 1.2 s, beyond the 0.8 s support
    acf = np.array([np.mean(o[: o.shape[0] - k] * o[k:]) / var for k in lags])
    integral = dt * (acf.sum() - 0.5 * acf[0])  # trapezoid from lag 0
    # 200 trials x 20 s = 5000 independent lifetimes: the estimate's sd is a few 0.01 s.
    assert integral == pytest.approx(0.4, abs=0.03)
    assert acf[40] == pytest.approx(0.5, abs=0.05)  # at 0.4 s half the dots are shared


def test_felt_haptics_is_mean_and_std_of_tau_over_k() -> None:
    rng = np.random.default_rng(0)
    tau = rng.normal(0.3, 0.1, size=(500, 3))
    tau[10, 1] = np.nan
    got = felt_haptics(tau, 17.2)
    x = tau / 17.2 * DEG_PER_RAD
    np.testing.assert_allclose(got.bias_deg, np.nanmean(x, axis=0), rtol=1e-14)
    np.testing.assert_allclose(got.std_deg, np.nanstd(x, axis=0), rtol=1e-14)
    with pytest.raises(InputError, match="spring"):
        felt_haptics(tau, 0.0)
    with pytest.raises(InputError, match="finite"):
        felt_haptics(np.full((5, 1), np.nan), 17.2)


def test_running_mean_is_the_plain_mean_of_the_trials_so_far() -> None:
    rng = np.random.default_rng(1)
    x = rng.normal(size=(6, 4, 2))  # trials x learners x quantities
    rm = RunningMean(np.full((4, 2), 9.0))
    np.testing.assert_array_equal(rm.value, 9.0)  # the prior before any trial
    for j in range(6):
        rm.update(x[j])
        np.testing.assert_allclose(rm.value, x[: j + 1].mean(axis=0), rtol=1e-13, atol=1e-15)
    rm2 = RunningMean([[0.0], [0.0]])
    rm2.update([[np.nan], [2.0]])  # nothing felt: skipped
    rm2.update([[4.0]], learners=[0])
    np.testing.assert_array_equal(rm2.value, [[4.0], [2.0]])
    with pytest.raises(InputError, match="shape"):
        rm2.update([[1.0, 2.0]])


def test_paper_and_plant_readings_coincide_without_an_own_bias() -> None:
    bias = np.array([-0.4, 0.0, 0.3, 1.2])
    std = np.array([0.05, 0.3, 0.5, 0.2])
    kw = dict(own_std_deg=0.05, partner_std_deg=std, own_cloud_std_deg=2.97)
    paper = soie_lambda(np.zeros(4), bias, 4.02, reading="paper", **kw)
    plant = soie_lambda(np.zeros(4), bias, 4.02, reading="plant", **kw)
    np.testing.assert_array_equal(paper, plant)
    # With an own bias they differ: the equality above is not vacuous.
    a = soie_lambda(np.full(4, 2.0), bias, 4.02, reading="paper", **kw)
    b = soie_lambda(np.full(4, 2.0), bias, 4.02, reading="plant", **kw)
    assert np.max(np.abs(a - b)) > 1e-3


def test_sensed_lambda_directions() -> None:
    sharp, noisy = visual_sense(False), visual_sense(True)
    std = np.array([0.05, 0.2, 0.5])
    lam_s = sensed_lambda(sharp, np.zeros(3), std, 4.02)
    lam_n = sensed_lambda(noisy, np.zeros(3), std, 4.02)
    assert np.all(np.diff(lam_s) > 0) and np.all(np.diff(lam_n) > 0)  # more felt noise: stiffer
    assert np.all(lam_n < lam_s)  # the cloud's noise makes feedback costlier
    # A batch of wrists gives each wrist's own optimum.
    w2 = WristParams(relaxed_stiffness_Nm_per_rad=2.0, relaxed_damping_Nms_per_rad=0.1)
    both = sensed_lambda([sharp, sharp], np.zeros(2), [0.2, 0.2], 4.02, wrist=[WristParams(), w2])
    one = sensed_lambda(sharp, np.zeros(1), [0.2], 4.02, wrist=w2)
    assert both[0] == pytest.approx(lam_s[1], rel=1e-8)
    assert both[1] == pytest.approx(one[0], rel=1e-8)
    with pytest.raises(InputError, match="one visual sense"):
        sensed_lambda([sharp], np.zeros(2), np.zeros(2), 4.02)


def test_visual_sense_validates() -> None:
    with pytest.raises(InputError):
        VisualSense(cloud_tau_s=0.0)
    with pytest.raises(InputError):
        VisualSense(cloud_std_deg=-1.0)
