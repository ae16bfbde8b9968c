"""The participant's screen in millimetres, and time in frames.

Mapping (our choice; the paper gives none)
    A wrist angle of ``x`` deg is drawn ``x * gain_mm_per_deg`` mm right of the screen's
    centre, on the horizontal line through it (positive angles to the right). The
    default gain is 4 mm/deg, so the paper's target (at most 18.5 deg) spans +-74 mm, well
    inside a 527 mm wide screen. A dot of the cloud sits at its own angle on that line and
    ``vertical_mm`` above it (:mod:`soie.sim.visual`: the vertical offset moves a dot off
    the line, not its angle). Screen millimetres map to pixels through the pixel size, the
    origin at the window's centre pixel, +y up (pyglet's window coordinates).
Frames
    The display measures its refresh at start (the median of 60 flips; without a vertical
    blank, the rate it paces itself to) and counts every
    duration in frames: a duration ``T`` lasts ``max(1, round(T * refresh))`` frames
    (:meth:`FrameTiming.frames`). The cloud's 100 ms replacement is 6 frames at 60 Hz,
    12 at 120 Hz and 24 at 240 Hz (exactly 100 ms); at 75 Hz it is 8 frames (106.7 ms),
    at 144 Hz 14 frames (97.2 ms) and at 50 Hz 5 frames (100 ms). The dots' drift is
    evaluated at each frame's time (frame number x period), so at 60 Hz frame ``n`` of a
    trial shows exactly :meth:`soie.sim.visual.CloudTrials.dots` at ``n / 60`` s; at
    another rate the replacement period, and so each dot's life of eight periods, is the
    rounded one above.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from soie._validate import check_fields, positive

__all__ = ["FrameTiming", "ScreenGeometry"]


@dataclass(frozen=True)
class ScreenGeometry:
    """The screen's size and the wrist-angle mapping (a rig's ``[display]`` section).

    Attributes
    ----------
    pixel_size_mm : float
        Size of one (square) pixel, mm. Default 0.2745 (a 24-inch 1920 x 1080 monitor).
    screen_width_mm : float
        Width of the visible image, mm. Default 527.
    expected_refresh_hz : float
        The refresh the lab expects, Hz. Default 60.
    gain_mm_per_deg : float
        Screen millimetres per degree of wrist angle (module docstring). Default 4.
    """

    pixel_size_mm: float = 0.2745
    screen_width_mm: float = 527.0
    expected_refresh_hz: float = 60.0
    gain_mm_per_deg: float = 4.0

    def __post_init__(self) -> None:
        check_fields(self, dict.fromkeys(self.__dataclass_fields__, positive))

    def x_mm(self, angle_deg: float) -> float:
        """The horizontal screen position of a wrist angle, mm right of the centre.

        Parameters
        ----------
        angle_deg : float
            Wrist angle, deg.
        """
        return float(angle_deg) * self.gain_mm_per_deg

    def to_px(self, x_mm: float, y_mm: float, width_px: int, height_px: int) -> tuple[float, float]:
        """A point in screen mm (origin at the centre) in window pixels (origin bottom-left).

        Parameters
        ----------
        x_mm, y_mm : float
            The point, mm.
        width_px, height_px : int
            The window's size, px.

        Returns
        -------
        (float, float)
            Pixel coordinates: the centre pixel is ``(width_px / 2, height_px / 2)``.
        """
        return (
            width_px / 2 + x_mm / self.pixel_size_mm,
            height_px / 2 + y_mm / self.pixel_size_mm,
        )


@dataclass(frozen=True)
class FrameTiming:
    """Durations in frames at a measured refresh (module docstring).

    Attributes
    ----------
    refresh_hz : float
        The measured refresh, Hz.
    """

    refresh_hz: float

    def __post_init__(self) -> None:
        check_fields(self, {"refresh_hz": positive})

    @property
    def period_s(self) -> float:
        """One frame, s."""
        return 1.0 / self.refresh_hz

    def frames(self, seconds: float) -> int:
        """Frames a duration lasts: ``max(1, round(seconds * refresh))``.

        Parameters
        ----------
        seconds : float
            The duration, s.
        """
        return max(1, round(float(seconds) * self.refresh_hz))

    def off_by(self, expected_hz: float) -> float:
        """Relative difference of the measured refresh from an expected one (0.05: 5 %).

        Parameters
        ----------
        expected_hz : float
            The expected refresh, Hz.
        """
        return abs(self.refresh_hz - expected_hz) / expected_hz if expected_hz > 0 else math.inf
