"""Tests for soie.sim.visual: the sharp disk and the cloud of 8 dots."""

from __future__ import annotations

import math

import numpy as np
import pytest

from soie._errors import InputError
from soie.sim.visual import DotCloud, SharpDisk, cloud_offset_rms_deg, draw_visual


def test_cloud_rms_formula_paper_value() -> None:
    # sqrt((7.01^2 + 10.01^2 * 0.8^2 / 3) / 8), evaluated by hand: 2.9689 deg.
    assert cloud_offset_rms_deg() == pytest.approx(2.968925, abs=1e-6)


def test_cloud_offset_statistics_match_formula() -> None:
    c = DotCloud().draw(np.random.default_rng(1), 600, duration_s=20.0)
    t = np.arange(0.0, 20.0, 0.01)
    o = c.offset_deg(t)
    assert o.shape == (2000, 600)
    # 600 trials x 20 s, the offset decorrelates over the 0.8 s dot lifetime: about
    # 600 * 25 = 15 000 independent values, so the RMS has a relative s.e. of
    # 1/sqrt(2 * 15 000) = 0.6 %; 3 % is five s.e. and some margin for the correlation.
    assert math.sqrt(np.mean(o**2)) == pytest.approx(cloud_offset_rms_deg(), rel=0.03)
    # Zero mean: s.e. 2.97 / sqrt(15 000) = 0.024 deg; 0.12 deg is five s.e.
    assert abs(float(np.mean(o))) < 0.12


def test_cloud_offset_is_mean_of_visible_dots() -> None:
    c = DotCloud().draw(np.random.default_rng(2), 5, duration_s=3.0)
    for t in (0.0, 0.05, 0.1, 0.73, 1.999, 3.0):
        ang, vert, age = c.dots(t)
        assert ang.shape == vert.shape == (5, 8)
        # Exact identity up to rounding of the running sums (values of order 10 deg).
        np.testing.assert_allclose(ang.mean(axis=1), c.offset_deg(t), atol=1e-12)
        assert np.all(age >= 0) and np.all(age < 0.8 + 1e-12)


def test_one_dot_replaced_every_100_ms() -> None:
    c = DotCloud().draw(np.random.default_rng(3), 1, duration_s=2.0)
    a1, _, age1 = c.dots(0.45)
    a2, _, age2 = c.dots(0.55)
    # Seven dots carried over, each moved by its own velocity over 0.1 s; one is new.
    drift = a2[0, :-1] - a1[0, 1:]
    w = c.velocity_deg_s[0, 5:12]
    np.testing.assert_allclose(drift, w * 0.1, atol=1e-12)
    np.testing.assert_allclose(age2[:-1], age1[1:] + 0.1, atol=1e-12)
    assert age2[-1] == pytest.approx(0.05)


def test_cloud_velocity_is_derivative_between_replacements() -> None:
    c = DotCloud().draw(np.random.default_rng(4), 3, duration_s=1.0)
    t, h = 0.42, 1e-4
    fd = (c.offset_deg(t + h) - c.offset_deg(t - h)) / (2 * h)
    # Piecewise linear between replacements: the central difference is exact up to
    # rounding (1e-12 / 1e-4).
    np.testing.assert_allclose(fd, c.offset_velocity_deg_s(t), atol=1e-7)


def test_cloud_vertical_offset_std() -> None:
    c = DotCloud().draw(np.random.default_rng(5), 200, duration_s=20.0)
    # 200 x 209 independent draws: the s.d. has relative s.e. 1/sqrt(2 * 41 800) = 0.35 %.
    assert np.std(c.vertical_mm) == pytest.approx(15.0, rel=0.02)
    assert np.std(c.angle_deg) == pytest.approx(7.01, rel=0.02)
    assert np.std(c.velocity_deg_s) == pytest.approx(10.01, rel=0.02)


def test_per_trial_generators_do_not_depend_on_batch() -> None:
    gens = [np.random.default_rng(k) for k in range(4)]
    batch = DotCloud().draw(gens, duration_s=2.0)
    alone = DotCloud().draw([np.random.default_rng(2)], duration_s=2.0)
    np.testing.assert_array_equal(batch.angle_deg[2], alone.angle_deg[0])
    t = np.linspace(0, 2, 11)
    np.testing.assert_array_equal(batch.offset_deg(t)[:, 2], alone.offset_deg(t)[:, 0])


def test_sharp_disk_is_a_constant_small_bias() -> None:
    d = SharpDisk().draw(np.random.default_rng(6), 4000)
    t = np.array([0.0, 5.0, 19.0])
    o = d.offset_deg(t)
    assert o.shape == (3, 4000)
    np.testing.assert_array_equal(o[0], o[2])
    np.testing.assert_array_equal(d.offset_velocity_deg_s(t), 0.0)
    # 4000 draws: relative s.e. of the s.d. 1.1 %; 5 % margin.
    assert np.std(d.bias_deg) == pytest.approx(0.5, rel=0.05)


def test_draw_visual_kinds_and_errors() -> None:
    rng = np.random.default_rng(0)
    assert draw_visual("sharp", rng, 2).n_trials == 2
    assert draw_visual("noisy", rng, 3, duration_s=1.0).n_trials == 3
    with pytest.raises(InputError, match="'sharp' or 'noisy'"):
        draw_visual("blurry", rng, 1)  # type: ignore[arg-type]
    c = DotCloud().draw(rng, 1, duration_s=1.0)
    with pytest.raises(InputError, match="cloud times"):
        c.offset_deg(1.5)
    with pytest.raises(InputError, match="n_dots"):
        DotCloud(n_dots=0)
    with pytest.raises(InputError, match="replace_period_s"):
        DotCloud(replace_period_s=0.0)
