"""A real pyglet window under Xvfb, read back as pixels; the screenshots of the docs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from soie.data.live import phase_code
from soie.display.geometry import FrameTiming, ScreenGeometry
from soie.display.scene import build_scene
from soie.sim.visual import DotCloud

DOCS_IMG = Path(__file__).resolve().parents[2] / "docs" / "img"
SIZE = (800, 600)
GEOMETRY = ScreenGeometry(pixel_size_mm=0.25, gain_mm_per_deg=4.0)


@pytest.fixture(scope="module")
def window(xvfb: str, no_display):
    from soie import InputError
    from soie.display.window import ParticipantWindow

    try:
        win = ParticipantWindow(GEOMETRY, windowed=True, size=SIZE)
    except InputError as exc:
        no_display(f"no GL window under Xvfb: {exc}")
    yield win
    win.close()


def _render(win, state: dict, frame: int = 0, dots=None) -> np.ndarray:
    sc = build_scene(state, frame, FrameTiming(60.0), dots=dots, geometry=GEOMETRY)
    win.events()
    win.draw(sc)
    px = win.pixels()
    win.flip()
    return px


def _expected_px(x_mm: float, y_mm: float, h: int) -> tuple[float, float]:
    """(column, row from the top) of a point: the window's centre pixel is the origin."""
    x, y = GEOMETRY.to_px(x_mm, y_mm, *SIZE)
    return x, h - y


def test_disk_centroid_and_cursor_pixels(window) -> None:
    st = {"phase": phase_code("trial"), "target_deg": 10.0, "human_deg": -12.5, "visual": 1}
    px = _render(window, st)
    h = px.shape[0]
    white = (px[..., 0] > 200) & (px[..., 1] > 200) & (px[..., 2] > 200)
    red = (px[..., 0] > 200) & (px[..., 1] < 120)
    rows, cols = np.nonzero(white)
    # The disk: 8 mm = 32 px across; its centroid on the expected pixel within 1 px.
    ex, ey = _expected_px(40.0, 0.0, h)
    assert abs(cols.mean() - ex) <= 1.0 and abs(rows.mean() - ey) <= 1.0, (cols.mean(), ex)
    # Its area is that of an 8 mm disk, within the rim's pixels (2 pi r of 32 px).
    r = 4.0 / 0.25
    assert abs(white.sum() - math.pi * r**2) < 2 * math.pi * r
    rr, cc = np.nonzero(red)
    cx, cy = _expected_px(-50.0, 0.0, h)
    assert abs(cc.mean() - cx) <= 1.0 and abs(rr.mean() - cy) <= 1.0


def test_noisy_trial_shows_eight_dot_blobs(window) -> None:
    dots = DotCloud().draw(np.random.default_rng(1), duration_s=2.0)
    st = {"phase": phase_code("trial"), "target_deg": 0.0, "human_deg": math.nan, "visual": 2}
    sc = build_scene(st, 30, FrameTiming(60.0), dots=dots, geometry=GEOMETRY)
    px = _render(window, st, 30, dots)
    white = px.min(axis=2) > 128
    labels, n = ndimage.label(white)
    # Dots closer than a diameter merge into one blob: count the expected separate ones.
    pts = np.array([(d.x_mm, d.y_mm) for d in sc.of("dot")])
    far = np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1)) > 5.0
    np.fill_diagonal(far, True)
    assert far.all(), "seed 1, frame 30 has eight separate dots"
    assert n == 8
    centres = np.array(ndimage.center_of_mass(white, labels, range(1, n + 1)))
    h = px.shape[0]
    want = np.array([_expected_px(x, y, h)[::-1] for x, y in pts])
    for c in centres:  # each blob within 1 px of one dot
        assert np.min(np.hypot(*(want - c).T)) <= 1.0


def test_countdown_digit_is_drawn(window) -> None:
    st = {"phase": phase_code("countdown"), "countdown_s": 2.5, "human_deg": 0.0, "visual": 1}
    px = _render(window, st)
    white = px.min(axis=2) > 200
    assert white.sum() > 50  # a 30 mm "3" above the centre
    rows, _ = np.nonzero(white)
    assert rows.mean() < px.shape[0] / 2  # above the centre line


def test_screenshots_of_a_sharp_and_a_noisy_trial(window) -> None:
    """The docs' pictures (docs/img/trial_sharp.png, trial_noisy.png), written from here."""
    from PIL import Image

    dots = DotCloud().draw(np.random.default_rng(3), duration_s=2.0)
    DOCS_IMG.mkdir(parents=True, exist_ok=True)
    for name, vis in (("sharp", 1), ("noisy", 2)):
        st = {"phase": phase_code("trial"), "target_deg": 6.0, "human_deg": 4.0, "visual": vis}
        px = _render(window, st, 24, dots)
        assert px.max() == 255
        out = DOCS_IMG / f"trial_{name}.png"
        tmp = out.with_suffix(".tmp.png")
        Image.fromarray(px).save(tmp)
        tmp.replace(out)
        assert out.stat().st_size > 0
