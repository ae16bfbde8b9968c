"""Tests for soie.sim.emg: muscle torques, synthetic EMG and the calibration fit."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from soie._errors import InputError
from soie.analysis.emg import CalibrationProtocol, expected_envelope
from soie.sim.emg import (
    calibration_recording,
    emg_activation,
    fit_muscle_calibration,
    muscle_torques,
)
from soie.sim.population import draw_humans


def test_muscle_torques_split() -> None:
    u = np.array([-2.0, 0.0, 1.5])
    f, e = muscle_torques(u, 0.7)
    np.testing.assert_allclose(f - e, u)
    np.testing.assert_allclose(np.minimum(f, e), 0.7)
    with pytest.raises(InputError, match="cocontraction"):
        muscle_torques(u, -1.0)


def test_emg_activation_inverts_expected_envelope() -> None:
    h = draw_humans(1, seed=3)[0]
    tau = np.array([0.0, 0.5, 1.0, 4.0])
    act = emg_activation(
        tau, h.flexor, noise_gain_mV=h.emg_noise_gain_mV, baseline_mV=h.emg_baseline_mV
    )
    env = expected_envelope(act, noise_gain=h.emg_noise_gain_mV, baseline_mV=h.emg_baseline_mV)
    floor = math.sqrt(2 / math.pi) * h.emg_baseline_mV
    want = np.maximum((tau - h.flexor.b) / h.flexor.a, floor)
    np.testing.assert_allclose(env, want, rtol=1e-12)


def test_calibration_recovers_a_b_with_long_holds() -> None:
    h = dataclasses.replace(draw_humans(1, seed=11)[0], hold_accuracy=0.0)
    proto = CalibrationProtocol(hold_s=120.0)
    for k in range(3):
        f, e = fit_muscle_calibration(
            calibration_recording(h, np.random.default_rng(k), protocol=proto)
        )
        # 118 s of 100 Hz envelope per hold: the mean rectified EMG has relative s.e.
        # sqrt(pi/2 - 1)/sqrt(11 800) = 0.7 % per level; through the 4-point line that is
        # about 2 % on a and 0.02 Nm on b. 6 % and 0.08 Nm are three s.e. or more.
        assert f.a == pytest.approx(h.flexor.a, rel=0.06)
        assert e.a == pytest.approx(h.extensor.a, rel=0.06)
        assert f.b == pytest.approx(h.flexor.b, abs=0.08)
        assert e.b == pytest.approx(h.extensor.b, abs=0.08)


def test_calibration_with_paper_protocol_is_unbiased() -> None:
    humans = draw_humans(30, seed=5)
    ratio, diff = [], []
    for h in humans:
        f, e = fit_muscle_calibration(calibration_recording(h))
        ratio += [f.a / h.flexor.a, e.a / h.extensor.a]
        diff += [f.b - h.flexor.b, e.b - h.extensor.b]
    # One calibration (2 s holds, 3 % torque error) gives a within about 8 % (s.d.) and b
    # within 0.14 Nm; over 60 muscles the means have s.e. 1.1 % and 0.018 Nm, so 4 % and
    # 0.07 Nm are about four s.e.
    assert np.mean(ratio) == pytest.approx(1.0, abs=0.04)
    assert abs(np.mean(diff)) < 0.07
    assert np.all(np.isfinite(ratio))
