"""Tests of the multisine target (eq. b_traj)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from soie._errors import InputError
from soie.sim.target import HUMAN_ROBOT_TARGET, ROBOT_ROBOT_TARGET, TargetSpec, target_zeros


def test_zeros_are_zeros_in_range_and_unique() -> None:
    z = ROBOT_ROBOT_TARGET.zeros()
    # k pi / 2.031 for k = 0..6 and k pi / 1.093 for k = 0..3, t = 0 shared: 7 + 4 - 1.
    assert z.size == 10
    assert z[0] == 0.0 and z[-1] <= 10.0
    assert np.all(np.diff(z) > 0)
    q = ROBOT_ROBOT_TARGET.at(z).position_deg(0.0)
    # sin(k pi) is ~1e-16 k in floating point: |q*| <= 18.5 * 7e-16.
    np.testing.assert_allclose(q, 0.0, atol=1e-13)


def test_human_robot_zeros() -> None:
    z = HUMAN_ROBOT_TARGET.zeros()
    expected = np.union1d(np.arange(0, 10) * math.pi / 3.04, np.arange(0, 8) * math.pi / 2.51)
    expected = expected[expected <= 10.0]
    np.testing.assert_allclose(z, expected, rtol=0, atol=1e-12)


def test_formula_and_amplitude() -> None:
    tg = ROBOT_ROBOT_TARGET.at(1.3)
    t = np.linspace(0.0, 10.0, 2001)
    ts = t + 1.3
    expected = 18.5 * np.sin(2.031 * ts) * np.sin(1.093 * ts)
    np.testing.assert_allclose(tg.position_deg(t), expected, rtol=1e-13, atol=1e-12)
    assert np.max(np.abs(tg.position_deg(t))) <= 18.5


def test_analytic_derivatives_match_finite_differences() -> None:
    tg = ROBOT_ROBOT_TARGET.at(np.array([0.0, 2.874, 7.7]))
    t = np.linspace(0.1, 9.9, 97)
    h = 1e-4
    pos, vel, acc = tg.kinematics(t)
    np.testing.assert_allclose(vel, tg.velocity_rad_s(t), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(acc, tg.acceleration_rad_s2(t), rtol=1e-14, atol=1e-15)
    fd_v = (tg.position_rad(t + h) - tg.position_rad(t - h)) / (2 * h)
    fd_a = (tg.velocity_rad_s(t + h) - tg.velocity_rad_s(t - h)) / (2 * h)
    # Central differences err by h^2/6 |f'''| <= 1e-8/6 * 0.32 rad * 3.12^3 ~ 2e-8, plus
    # rounding eps/h ~ 1e-12: 1e-7 absolute is a safe bound for both.
    np.testing.assert_allclose(vel, fd_v, rtol=0, atol=1e-7)
    np.testing.assert_allclose(acc, fd_a, rtol=0, atol=1e-7)
    assert pos.shape == (97, 3)


def test_draw_is_seeded_and_picks_zeros() -> None:
    a = ROBOT_ROBOT_TARGET.draw(np.random.default_rng(5), 50)
    b = ROBOT_ROBOT_TARGET.draw(np.random.default_rng(5), 50)
    np.testing.assert_array_equal(a.t0_s, b.t0_s)
    assert set(a.t0_s.tolist()) <= set(ROBOT_ROBOT_TARGET.zeros().tolist())


def test_shapes_scalar_and_batch() -> None:
    tg = ROBOT_ROBOT_TARGET.at(np.zeros(4))
    assert tg.position_rad(0.5).shape == (4,)
    assert tg.position_rad(np.zeros(7)).shape == (7, 4)
    assert ROBOT_ROBOT_TARGET.at(0.0).position_rad(np.zeros(7)).shape == (7,)


def test_bad_spec() -> None:
    with pytest.raises(InputError, match="alpha_rad_s"):
        TargetSpec(alpha_rad_s=0.0)
    with pytest.raises(InputError):
        target_zeros(-1.0, 1.0, 10.0)
