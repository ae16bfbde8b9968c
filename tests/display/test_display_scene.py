"""The participant's screen as a pure function (soie.display.scene): no window needed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from soie import InputError
from soie.data.live import PHASES, phase_code
from soie.display.geometry import FrameTiming, ScreenGeometry
from soie.display.scene import TARGET_DIAMETER_MM, TEXTS, build_scene, cloud_dots_at_frame
from soie.sim.visual import DotCloud

T60 = FrameTiming(60.0)


def _state(phase: str, **kw: float) -> dict[str, float]:
    base = {"phase": phase_code(phase), "human_deg": 1.5, "target_deg": -3.0, "visual": 1}
    return base | kw


def test_disk_is_at_the_target_angle_and_the_cursor_at_the_handle() -> None:
    g = ScreenGeometry(gain_mm_per_deg=5.0)
    sc = build_scene(_state("trial"), 10, T60, geometry=g)
    (disk,) = sc.of("target")
    assert disk.kind == "disk" and disk.size_mm == TARGET_DIAMETER_MM == 8.0
    assert (disk.x_mm, disk.y_mm) == (-15.0, 0.0)  # -3 deg x 5 mm/deg
    (cur,) = sc.of("cursor")
    assert cur.x_mm == 7.5 and sc.cursor_deg == 1.5 and sc.target_shown_deg == -3.0
    assert sc.dot_angles_deg.size == 0 and sc.of("dot") == []


def test_cloud_has_eight_dots_equal_to_sim_visual_frame_by_frame() -> None:
    """At 60 Hz frame n shows CloudTrials.dots(n / 60): same spawns, same drift."""
    dots = DotCloud().draw(np.random.default_rng(4), duration_s=2.0)
    for n in range(0, 121):
        sc = build_scene(_state("trial", visual=2), n, T60, dots=dots)
        want_a, want_v, _ = dots.dots(n / 60.0)
        got = sc.of("dot")
        assert len(got) == 8 and sc.of("target") == []
        # float rounding of (s - 7) * 6 / 60 against (s - 7) * 0.1: 1e-9 deg is far below
        # a pixel (0.07 deg at 4 mm/deg and 0.27 mm/px).
        np.testing.assert_allclose(sc.dot_angles_deg, -3.0 + want_a[0], atol=1e-9)
        np.testing.assert_allclose([d.y_mm for d in got], want_v[0], atol=0)
        np.testing.assert_allclose([d.x_mm for d in got], 4.0 * sc.dot_angles_deg, atol=1e-12)


def test_dot_replacement_in_frames_at_other_rates() -> None:
    dots = DotCloud().draw(np.random.default_rng(5), duration_s=2.0)
    t75 = FrameTiming(75.0)
    assert t75.frames(0.1) == 8 and FrameTiming(144.0).frames(0.1) == 14
    a0, _ = cloud_dots_at_frame(dots, 7, t75)
    a1, _ = cloud_dots_at_frame(dots, 8, t75)
    # frames 0-7 show spawns 0-7; frame 8 drops spawn 0 and shows spawn 8 last
    assert not np.isclose(a0[0], a1[0]) and np.isclose(a1[-1], dots.angle_deg[0, 8], atol=0)


def test_countdown_digits_rest_gate_and_messages() -> None:
    assert build_scene(_state("countdown", countdown_s=2.4), 0, T60).texts() == ["3"]
    assert build_scene(_state("countdown", countdown_s=0.2), 0, T60).texts() == ["1"]
    assert build_scene(_state("countdown", countdown_s=3.0), 0, T60).texts() == ["3"]
    for phase in ("rest", "gate", "countdown"):
        sc = build_scene(_state(phase, countdown_s=1.0), 0, T60)
        assert len(sc.of("start")) == 1 and len(sc.of("cursor")) == 1
        assert math.isnan(sc.target_shown_deg)
    assert build_scene(_state("score", score_deg=3.14159), 0, T60).texts() == ["Error: 3.1 deg"]
    assert build_scene(_state("paused"), 0, T60).texts()[0] == "Paused"
    assert build_scene(_state("condition_change"), 0, T60).texts() == ["A new block begins"]


def test_calibration_prompt_with_requested_and_measured_bars() -> None:
    sc = build_scene(_state("calibration", requested_Nm=2.0, measured_Nm=1.0), 0, T60)
    assert sc.texts() == ["Flex your wrist"]
    (req,) = sc.of("bar_requested")
    (meas,) = sc.of("bar_measured")
    assert req.x_mm == 50.0 and meas.width_mm == 25.0 and meas.x_mm == 12.5  # 25 mm/Nm
    sc = build_scene(_state("calibration", requested_Nm=-3.0, measured_Nm=-2.0), 0, T60)
    assert sc.texts() == ["Extend your wrist"] and sc.of("bar_requested")[0].x_mm == -75.0
    assert build_scene(_state("calibration", requested_Nm=0.0), 0, T60).texts() == ["Relax"]


def test_nothing_drawn_names_the_controller() -> None:
    dots = DotCloud().draw(np.random.default_rng(1), duration_s=1.0)
    words = set()
    for p in PHASES:
        for vis in (1, 2):
            st = _state(p, visual=vis, countdown_s=2.0, score_deg=1.0, requested_Nm=1.0)
            st |= {"measured_Nm": 0.5}
            words.update(build_scene(st, 3, T60, dots=dots, photodiode=True).texts())
    assert words
    for w in words:
        assert not any(bad in w.lower() for bad in ("soie", "hic", "controller", "impedance"))
        assert w.isdigit() or any(w == t or t.startswith(w[:6]) for t in TEXTS), w


def test_photodiode_patch_toggles_with_the_replacements() -> None:
    on = [
        bool(build_scene(_state("trial"), n, T60, photodiode=True).of("patch")) for n in range(13)
    ]
    assert on == [True] * 6 + [False] * 6 + [True]
    assert not build_scene(_state("score", score_deg=1.0), 0, T60, photodiode=True).of("patch")


def test_geometry_pixels_and_checks() -> None:
    g = ScreenGeometry(pixel_size_mm=0.25)
    assert g.to_px(0.0, 0.0, 800, 600) == (400.0, 300.0)
    assert g.to_px(10.0, -5.0, 800, 600) == (440.0, 280.0)
    assert FrameTiming(57.0).off_by(60.0) == pytest.approx(0.05)
    with pytest.raises(InputError):
        ScreenGeometry(pixel_size_mm=0.0)


def test_a_refresh_more_than_5_percent_off_gives_one_line() -> None:
    from soie.display.process import refresh_warning

    assert refresh_warning(FrameTiming(60.0), 60.0) is None
    assert refresh_warning(FrameTiming(62.9), 60.0) is None  # 4.8 % off
    line = refresh_warning(FrameTiming(75.0), 60.0)
    assert line is not None and "\n" not in line and "25.0 % off the rig's 60 Hz" in line
