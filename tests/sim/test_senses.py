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
    cloud_correlation_time_s,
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
    assert sharp.cloud_std_deg == 0.0
    # (7.01^2 0.4 + 10.01^2 0.8^3 / 8) / (7.01^2 + 10.01^2 0.8^2 / 3): the integral time.
    want = (7.01**2 * 0.4 + 10.01**2 * 0.8**3 / 8) / (7.01**2 + 10.01**2 * 0.8**2 / 3)
    assert noisy.cloud_tau_s == pytest.approx(want, rel=1e-12)
    assert cloud_correlation_time_s(DotCloud(angular_velocity_std_deg_s=0.0)) == pytest.approx(0.4)


@pytest.mark.parametrize("drift", [0.0, 10.01])
def test_cloud_std_and_correlation_time_on_simulated_clouds(drift: float) -> None:
    # Measured on simulated clouds (sim.visual), with and without the paper's drift: the
    # std and the integral time scale that the Gauss-Markov disturbance is given.
    cloud = DotCloud(angular_velocity_std_deg_s=drift)
    gens = [np.random.default_rng(np.random.SeedSequence(7, spawn_key=(i,))) for i in range(200)]
    trials = cloud.draw(gens, duration_s=20.0)
    dt = 0.01
    t = np.arange(0.0, 20.0, dt)
    o = trials.offset_deg(t)  # (n_t, n_trials)
    var = np.mean(o**2)  # about the true mean 0 (a per-trial mean would bias the acf down)
    assert math.sqrt(var) == pytest.approx(visual_sense(True, cloud=cloud).cloud_std_deg, rel=0.03)
    lags = np.arange(0, 121)  # 0 .. 1.2 s, beyond the 0.8 s support
    acf = np.array([np.mean(o[: o.shape[0] - k] * o[k:]) / var for k in lags])
    integral = dt * (acf.sum() - 0.5 * acf[0])  # trapezoid from lag 0
    # 200 trials x 20 s = 5000 independent lifetimes: the estimate's sd is about 0.01 s.
    assert integral == pytest.approx(cloud_correlation_time_s(cloud), abs=0.03)


def test_felt_haptics_is_mean_and_std_of_tau_over_k() -> None:
    rng = np.random.default_rng(0)
    tau = rng.normal(0.3, 0.1, size=(500, 3))
    tau[10, 1] = np.nan
    got = felt_haptics(tau, 17.2)
    x = tau / 17.2 * DEG_PER_RAD
    np.testing.assert_allclose(got.bias_deg, np.nanmean(x, axis=0), rtol=1e-14)
    np.testing.assert_allclose(got.std_deg, np.nanstd(x, axis=0), rtol=1e-14)
    # White noise has an integral time of about half a sample; an AR(1) of coefficient a
    # has dt (1 + a) / (2 (1 - a)) (sum of a^k from 0, minus half the lag-0 term).
    assert np.all(got.tau_s <= 0.01)
    a = 0.95
    ar = np.zeros((20000, 1))
    e = rng.normal(size=20000)
    for k in range(1, 20000):
        ar[k] = a * ar[k - 1] + e[k]
    t_ar = felt_haptics(ar, 17.2, dt_s=0.01).tau_s[0]
    assert t_ar == pytest.approx(0.01 * (1 + a) / (2 * (1 - a)), rel=0.2)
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
    # Modelled as Gauss-Markov (haptic="markov"): Table I's white std plus the felt std as a
    # disturbance of the felt time scale on the haptic channel.
    slow = sensed_lambda(sharp, np.zeros(1), [0.2], 4.02, haptic_tau_s=[0.3])
    direct = soie_lambda(
        0.0, 0.0, 4.02, partner_std_deg=0.05, partner_cloud_std_deg=0.2, partner_cloud_tau_s=0.3
    )
    assert slow[0] == pytest.approx(float(direct), rel=1e-12)
    assert abs(slow[0] - lam_s[1]) > 1e-3  # not the white reading
    with pytest.raises(InputError, match="one visual sense"):
        sensed_lambda([sharp], np.zeros(2), np.zeros(2), 4.02)


def test_visual_sense_validates() -> None:
    with pytest.raises(InputError):
        VisualSense(cloud_tau_s=0.0)
    with pytest.raises(InputError):
        VisualSense(cloud_std_deg=-1.0)
