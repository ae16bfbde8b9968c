"""What the participant's screen shows: a pure function of the session's state and the frame.

:func:`build_scene` takes the newest live state (:mod:`soie.data.live`), the frame number
within the current phase, the frame timing and, in a noisy trial, the trial's dots, and
returns a :class:`Scene`: shapes in screen millimetres (:mod:`soie.display.geometry`), with
what was shown (target angle, cursor angle, dot angles) for the record. No window is
needed; :mod:`soie.display.window` draws the shapes with pyglet.

What each phase draws (``cursor``: a red disk at the human's handle angle; ``start``: a
grey ring at the centre, the start position):

=====================  ==============================================================
``idle``               "Please wait"
``calibration``        the request ("Flex your wrist" / "Extend your wrist" / "Relax"),
                       a bar of the measured torque and a mark at the requested one
``rest``               "Rest", the start position and the cursor
``gate``               "Bring the cursor to the centre", start position, cursor
``countdown``          the digit (seconds left, rounded up), start position, cursor
``trial``              the target (an 8 mm white disk, or the 8 dots of the cloud),
                       the cursor; a solo trial draws the same
``score``              "Error: X.X deg" (the trial's RMS tracking error)
``condition_change``   "A new block begins": it never says which condition follows
``paused``             "Paused" and "Please wait for the experimenter"
``done``               "Thank you"
=====================  ==============================================================

Nothing drawn names the robot's controller: the live state does not carry it, and every
text is one of the fixed strings above (:data:`TEXTS`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from soie.data.live import phase_name
from soie.display.geometry import FrameTiming, ScreenGeometry
from soie.sim.visual import CloudTrials

__all__ = ["TEXTS", "Scene", "Shape", "build_scene", "cloud_dots_at_frame"]

WHITE = (255, 255, 255)
RED = (255, 60, 60)
GREY = (128, 128, 128)
BLUE = (80, 140, 255)
TARGET_DIAMETER_MM = 8.0  # the paper's sharp disk
DOT_DIAMETER_MM = 3.0  # one dot of the cloud (our choice)
CURSOR_DIAMETER_MM = 4.0  # our choice
START_DIAMETER_MM = 12.0  # the start position's ring (our choice)
TEXT_MM = 10.0
DIGIT_MM = 30.0
BAR_MM_PER_NM = 25.0  # the calibration bar's scale
PATCH_MM = 10.0  # the photodiode patch, bottom left

#: Every text the screen can show (``{}``: a number).
TEXTS: tuple[str, ...] = (
    "Please wait",
    "Flex your wrist",
    "Extend your wrist",
    "Relax",
    "Rest",
    "Bring the cursor to the centre",
    "Error: {:.1f} deg",
    "A new block begins",
    "Paused",
    "Please wait for the experimenter",
    "Thank you",
)


@dataclass(frozen=True)
class Shape:
    """One drawn item, in screen millimetres (origin at the centre, +y up).

    Attributes
    ----------
    kind : {"disk", "ring", "rect", "text"}
    role : str
        ``target``, ``dot``, ``cursor``, ``start``, ``countdown``, ``message``,
        ``bar_measured``, ``bar_requested`` or ``patch``.
    x_mm, y_mm : float
        Centre, mm.
    size_mm : float
        Diameter (disk, ring), height (rect, text), mm.
    width_mm : float
        Width of a rect, mm.
    color : (int, int, int)
        RGB, 0-255.
    text : str
        A text's words.
    """

    kind: str
    role: str
    x_mm: float
    y_mm: float
    size_mm: float
    width_mm: float = 0.0
    color: tuple[int, int, int] = WHITE
    text: str = ""


@dataclass(frozen=True)
class Scene:
    """One frame.

    Attributes
    ----------
    phase : str
        The phase drawn (:data:`soie.data.live.PHASES`).
    shapes : tuple of Shape
        In drawing order (later on top).
    target_shown_deg : float
        The target's angle as drawn (the disk, or the cloud's centre), deg; NaN if hidden.
    cursor_deg : float
        The cursor's angle as drawn, deg; NaN if hidden.
    dot_angles_deg : ndarray, shape (n_dots,)
        The dots' angles as drawn, deg (empty without the cloud).
    """

    phase: str
    shapes: tuple[Shape, ...]
    target_shown_deg: float = math.nan
    cursor_deg: float = math.nan
    dot_angles_deg: np.ndarray = field(default_factory=lambda: np.empty(0))

    def texts(self) -> list[str]:
        """The texts drawn, in order."""
        return [s.text for s in self.shapes if s.kind == "text"]

    def of(self, role: str) -> list[Shape]:
        """The shapes of one role.

        Parameters
        ----------
        role : str
        """
        return [s for s in self.shapes if s.role == role]


def cloud_dots_at_frame(
    dots: CloudTrials, frame: int, timing: FrameTiming
) -> tuple[np.ndarray, np.ndarray]:
    """The visible dots of a trial's cloud at one frame of the trial.

    One dot is replaced every ``timing.frames(replace_period_s)`` frames (6 at 60 Hz);
    each dot's drift is evaluated at the frame's time ``frame * period``
    (:mod:`soie.display.geometry`).

    Parameters
    ----------
    dots : soie.sim.visual.CloudTrials
        One trial's dots (row 0).
    frame : int
        Frames since the trial's start (0: its first flip).
    timing : FrameTiming

    Returns
    -------
    angle_deg : ndarray, shape (n_dots,)
        Each visible dot's angle from the target, deg.
    vertical_mm : ndarray, shape (n_dots,)
        Its vertical offset, mm.
    """
    spec = dots.spec
    per = timing.frames(spec.replace_period_s)
    n_spawns = dots.angle_deg.shape[1]
    first = min(max(int(frame), 0) // per, n_spawns - spec.n_dots)
    idx = np.arange(first, first + spec.n_dots)
    appeared_s = (idx - spec.n_dots + 1) * per * timing.period_s
    age = max(int(frame), 0) * timing.period_s - appeared_s
    angle = dots.angle_deg[0, idx] + dots.velocity_deg_s[0, idx] * age
    return angle, dots.vertical_mm[0, idx].copy()


def _text(words: str, y_mm: float = 40.0, size: float = TEXT_MM) -> Shape:
    return Shape("text", "message", 0.0, y_mm, size, text=words)


def _finite(x: Any) -> bool:
    return isinstance(x, int | float) and math.isfinite(x)


def build_scene(
    state: Mapping[str, Any],
    frame: int,
    timing: FrameTiming,
    *,
    dots: CloudTrials | None = None,
    geometry: ScreenGeometry | None = None,
    photodiode: bool = False,
) -> Scene:
    """The frame to draw (module docstring).

    Parameters
    ----------
    state : mapping
        A live state sample (``LiveReader.state_sample()`` of :class:`soie.data.live.LiveReader`).
    frame : int
        Frames since the current phase began (in a trial: since its start).
    timing : FrameTiming
        The display's measured refresh.
    dots : soie.sim.visual.CloudTrials, optional
        The trial's dots, for a noisy trial (``state["visual"] == 2``).
    geometry : ScreenGeometry, optional
        The screen (defaults).
    photodiode : bool
        Draw the photodiode patch: a white square in the bottom-left corner during a trial,
        toggled at its start and at each dot replacement (every 100 ms in a sharp trial
        too), off after it.

    Returns
    -------
    Scene
    """
    g = geometry or ScreenGeometry()
    phase = phase_name(int(state.get("phase", 0)))
    human = state.get("human_deg", math.nan)
    shapes: list[Shape] = []
    cursor = math.nan
    target_shown = math.nan
    dot_angles = np.empty(0)

    def draw_cursor() -> None:
        nonlocal cursor
        if _finite(human):
            cursor = float(human)
            shapes.append(
                Shape("disk", "cursor", g.x_mm(cursor), 0.0, CURSOR_DIAMETER_MM, color=RED)
            )

    def draw_start() -> None:
        shapes.append(Shape("ring", "start", 0.0, 0.0, START_DIAMETER_MM, color=GREY))

    if phase == "calibration":
        req = state.get("requested_Nm", math.nan)
        meas = state.get("measured_Nm", math.nan)
        if not _finite(req) or req == 0:
            shapes.append(_text("Relax"))
        else:
            shapes.append(_text("Flex your wrist" if req > 0 else "Extend your wrist"))
            w = abs(req) * BAR_MM_PER_NM
            x = math.copysign(w, req)
            shapes.append(Shape("rect", "bar_requested", x, -20.0, 16.0, 1.5, color=WHITE))
        if _finite(meas):
            w = abs(meas) * BAR_MM_PER_NM
            shapes.append(
                Shape("rect", "bar_measured", math.copysign(w / 2, meas), -20.0, 8.0, w, BLUE)
            )
    elif phase in ("rest", "gate", "countdown"):
        if phase == "rest":
            shapes.append(_text("Rest"))
        elif phase == "gate":
            shapes.append(_text("Bring the cursor to the centre"))
        else:
            left = state.get("countdown_s", math.nan)
            digit = str(max(1, math.ceil(left - 1e-9))) if _finite(left) else ""
            shapes.append(Shape("text", "countdown", 0.0, 40.0, DIGIT_MM, text=digit))
        draw_start()
        draw_cursor()
    elif phase == "trial":
        target = state.get("target_deg", math.nan)
        if _finite(target):
            target_shown = float(target)
            if int(state.get("visual", 1)) == 2 and dots is not None:
                ang, vert = cloud_dots_at_frame(dots, frame, timing)
                dot_angles = target_shown + ang
                for a, v in zip(dot_angles, vert, strict=True):
                    shapes.append(Shape("disk", "dot", g.x_mm(a), float(v), DOT_DIAMETER_MM))
            else:
                shapes.append(
                    Shape("disk", "target", g.x_mm(target_shown), 0.0, TARGET_DIAMETER_MM)
                )
        draw_cursor()
        if photodiode and (frame // timing.frames(0.1)) % 2 == 0:
            shapes.append(_patch(g))
    elif phase == "score":
        err = state.get("score_deg", math.nan)
        if _finite(err):
            shapes.append(_text(TEXTS[6].format(err)))
    elif phase == "condition_change":
        shapes.append(_text("A new block begins"))
    elif phase == "paused":
        shapes.append(_text("Paused"))
        shapes.append(_text("Please wait for the experimenter", 20.0))
    elif phase == "done":
        shapes.append(_text("Thank you"))
    else:
        shapes.append(_text("Please wait"))
    return Scene(phase, tuple(shapes), target_shown, cursor, dot_angles)


def _patch(g: ScreenGeometry) -> Shape:
    """The photodiode patch: the window puts it in its bottom-left corner (x, y unused)."""
    return Shape("rect", "patch", -g.screen_width_mm / 2, 0.0, PATCH_MM, PATCH_MM)
