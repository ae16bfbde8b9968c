"""The participant's window: pyglet, in its own process, reading the session's newest state.

``python -m soie.display --channel NAME --spool PATH`` (started by ``soie session run
--display``) opens the window (full screen on screen N, or a window with ``--window``),
measures the refresh as the median interval of 60 flips, then loops: read the newest live
state (:class:`soie.data.live.LiveReader`, never waiting), build the frame
(:func:`soie.display.scene.build_scene`), draw it, flip, and record the flip
(:mod:`soie.data.frames`: the spool file and the ``soie-display`` LSL stream when pylsl is
there). The session's control loop never waits for any of it.

Frames and pacing
    Every duration is counted in frames at the measured refresh
    (:mod:`soie.display.geometry`). A display without a vertical blank to wait for (Xvfb,
    software GL, vsync off) flips as fast as it can: when the 60 flips' median is under half
    the rig's expected period, the window paces its flips itself to the expected refresh
    (sleeping to each deadline; a flip that misses one waits for the next, a dropped frame)
    and reports ``vsync`` False and the expected refresh as its refresh; its timing is then
    the process's, not a monitor's.
Late reading
    Before each frame the window sleeps until shortly before the flip is due (the last
    flip plus one period, less 4 ms or 1.5 times its recent slowest draw plus 1 ms), then reads the
    newest state, draws it and flips (:meth:`ParticipantWindow.wait_to_draw`): the state
    shown is about that lead older than the flip, instead of up to a whole period.
Keys
    Esc raises the pause-request counter of the back channel: the session asks the
    experimenter to confirm (:class:`soie.session.state.SessionMachine`); it never closes
    the window. Closing the window (or killing the process) is a lost display for the
    session.
"""

from __future__ import annotations

import collections
import math
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from soie._errors import InputError
from soie.data.frames import DROPPED_PERIODS, FRAME_DTYPE, N_DOT_CHANNELS
from soie.data.live import clock_s
from soie.display.geometry import FrameTiming, ScreenGeometry
from soie.display.scene import Scene

__all__ = ["ParticipantWindow", "require_pyglet"]

_BLACK = (0.0, 0.0, 0.0, 1.0)


def require_pyglet() -> Any:
    """pyglet (>= 2), imported; InputError naming the extra when it or its GL is missing."""
    try:
        import pyglet
    except ImportError:
        raise InputError(
            "the participant's screen needs pyglet >= 2: pip install 'soie[display]'"
        ) from None
    if int(str(pyglet.version).split(".")[0]) < 2:
        raise InputError(f"the participant's screen needs pyglet >= 2, found {pyglet.version}")
    return pyglet


class ParticipantWindow:
    """One pyglet window that draws scenes and times its flips.

    Parameters
    ----------
    geometry : ScreenGeometry
        The screen (mm per pixel, expected refresh).
    windowed : bool
        A window of ``size`` instead of full screen.
    screen : int
        The screen for full screen (0: the first).
    size : (int, int)
        The window's size, px, when windowed.
    on_escape : callable, optional
        Called at each Esc.
    photodiode : bool
        Draw the photodiode patch (:func:`soie.display.scene.build_scene`).

    Raises
    ------
    soie.InputError
        No pyglet, no display to open (no X server: run under ``xvfb-run``), no such screen.
    """

    def __init__(
        self,
        geometry: ScreenGeometry,
        *,
        windowed: bool = False,
        screen: int = 0,
        size: tuple[int, int] = (1024, 768),
        on_escape: Callable[[], None] | None = None,
        photodiode: bool = False,
    ) -> None:
        pyglet = require_pyglet()
        self.pyglet = pyglet
        self.geometry = geometry
        self.photodiode = photodiode
        self.closed = False
        self._on_escape = on_escape
        try:
            disp_mod = getattr(pyglet, "display", None) or pyglet.canvas
            screens = disp_mod.get_display().get_screens()
            if not 0 <= screen < len(screens):
                raise InputError(f"--screen {screen}: this display has {len(screens)} screen(s)")
            kw: dict[str, Any] = {"vsync": True, "caption": "soie"}
            if windowed:
                kw.update(width=int(size[0]), height=int(size[1]), screen=screens[screen])
            else:
                kw.update(fullscreen=True, screen=screens[screen])
            self.win = pyglet.window.Window(**kw)
        except InputError:
            raise
        except Exception as exc:
            raise InputError(f"cannot open the participant's window: {exc}") from None
        self.win.set_mouse_visible(windowed)
        self.win.push_handlers(on_key_press=self._key, on_close=self._close)
        self.vsync = True
        self._deadline = 0.0
        self._last_flip = 0.0
        self._woke = 0.0
        self._draws: collections.deque[float] = collections.deque(maxlen=60)
        self._labels: dict[tuple[Any, ...], Any] = {}
        self._period = 1.0 / geometry.expected_refresh_hz

    def _key(self, symbol: int, modifiers: int) -> bool:
        if symbol == self.pyglet.window.key.ESCAPE:
            if self._on_escape is not None:
                self._on_escape()
            return True  # handled: pyglet's default would close the window
        return False

    def _close(self) -> bool:
        self.closed = True
        return False  # let pyglet close it

    @property
    def size_px(self) -> tuple[int, int]:
        """The window's framebuffer size, px."""
        w, h = self.win.get_framebuffer_size()
        return int(w), int(h)

    def events(self) -> None:
        """Handle the window's pending events (keys, close)."""
        self.win.dispatch_events()

    def draw(self, scene: Scene) -> None:
        """Clear and draw one scene (not yet shown: :meth:`flip`).

        Parameters
        ----------
        scene : Scene
        """
        pg = self.pyglet
        shapes = pg.shapes
        self.win.switch_to()
        pg.gl.glClearColor(*_BLACK)
        self.win.clear()
        batch = pg.graphics.Batch()
        keep: list[Any] = []
        labels: list[Any] = []
        w, h = self.size_px
        g = self.geometry
        px = g.pixel_size_mm
        for s in scene.shapes:
            x, y = g.to_px(s.x_mm, s.y_mm, w, h)
            if s.kind == "disk":
                r = s.size_mm / px / 2
                keep.append(shapes.Circle(x, y, r, color=s.color, batch=batch))
            elif s.kind == "ring":
                r = s.size_mm / px / 2
                keep.append(shapes.Arc(x, y, r, thickness=2.0, color=s.color, batch=batch))
            elif s.kind == "rect":
                ww, hh = s.width_mm / px, s.size_mm / px
                if s.role == "patch":
                    x, y = ww / 2, hh / 2  # the bottom-left corner, for the photodiode
                keep.append(
                    shapes.Rectangle(x - ww / 2, y - hh / 2, ww, hh, color=s.color, batch=batch)
                )
            elif s.kind == "text":
                labels.append(self._label(s.text, s.size_mm / px, s.color, x, y))
        batch.draw()
        for label in labels:
            label.draw()

    def _label(self, text: str, height_px: float, color: Any, x: float, y: float) -> Any:
        """A text, made once and kept (making a pyglet label can take tens of ms)."""
        key = (text, round(height_px, 1), tuple(color))
        label = self._labels.get(key)
        if label is None:
            if len(self._labels) > 64:
                self._labels.clear()
            label = self.pyglet.text.Label(
                text,
                font_size=max(6.0, height_px * 0.75),  # px -> pt
                anchor_x="center",
                anchor_y="center",
                color=(*color, 255),
            )
            self._labels[key] = label
        label.position = (x, y, 0)
        return label

    def pixels(self) -> np.ndarray:
        """The drawn (back) buffer as RGB, shape (height, width, 3), row 0 at the top."""
        pg = self.pyglet
        img = pg.image.get_buffer_manager().get_color_buffer().get_image_data()
        data = img.get_data("RGB", img.width * 3)
        a = np.frombuffer(data, np.uint8).reshape(img.height, img.width, 3)
        return a[::-1].copy()

    def flip(self) -> float:
        """Show the drawn frame; the LSL clock right after, s (paced without vsync)."""
        if self._woke:  # the draw since wait_to_draw, before any wait for the blank
            self._draws.append(time.perf_counter() - self._woke)
            self._woke = 0.0
        if not self.vsync:
            # As a vertical blank would: the next blank, or the first one not yet past.
            now = time.perf_counter()
            self._deadline += self._period
            if self._deadline < now:
                self._deadline += math.ceil((now - self._deadline) / self._period) * self._period
            while True:
                left = self._deadline - time.perf_counter()
                if left <= 0:
                    break
                time.sleep(left if left > 0.002 else 0)
        self.win.flip()
        self._last_flip = time.perf_counter()
        return clock_s()

    def wait_to_draw(self, period_s: float, lead_s: float = 0.004) -> None:
        """Sleep until shortly before the next flip is due (the last flip + one period).

        The time kept is ``lead_s`` or, when drawing has been slower, 1.5 times the
        slowest of the last 60 draws (from this call's return to the flip) plus 1 ms, at
        most 90 % of a period. Reading the state this late shortens the state latency to
        about that lead; a lead shorter than the draw would miss the blank.

        Parameters
        ----------
        period_s : float
            The frame period, s.
        lead_s : float
            The least time kept for reading, drawing and flipping, s. 4 ms.
        """
        slowest = max(self._draws) if self._draws else 0.0
        lead = min(0.9 * period_s, max(lead_s, 1.5 * slowest + 0.001))
        left = self._last_flip + period_s - lead - time.perf_counter()
        if left > 0:
            time.sleep(left)
        self._woke = time.perf_counter()

    def measure_refresh(self, n: int = 60, blank: Scene | None = None) -> FrameTiming:
        """The refresh, as the median interval of ``n`` flips (after 10 to settle).

        Without a vertical blank (median under half the expected period) the window paces
        itself to the expected refresh, and that is its refresh: its flips keep to that
        grid, a late one waiting for the next deadline (module docstring). Measured on a
        loaded machine, the median would count the load, not the grid.

        Parameters
        ----------
        n : int
            Flips timed. 60.
        blank : Scene, optional
            What to draw meanwhile (nothing by default).

        Returns
        -------
        FrameTiming
        """
        sc = blank or Scene("idle", ())

        def median_interval() -> float:
            ts = []
            for _ in range(n + 11):
                self.events()
                self.draw(sc)
                ts.append(self.flip())
            return statistics.median(np.diff(ts[10:]))

        med = median_interval()
        if med < 0.5 * self._period:
            self.vsync = False
            self._deadline = time.perf_counter()
            return FrameTiming(self.geometry.expected_refresh_hz)
        return FrameTiming(1.0 / med)

    def close(self) -> None:
        """Close the window. Idempotent."""
        if not self.closed:
            self.closed = True
            self.win.close()


class FlipRecorder:
    """Counts flips and dropped frames, and writes each flip's record.

    Parameters
    ----------
    timing : FrameTiming
        The measured refresh (a flip more than 1.5 of its periods after the previous one is
        dropped, :data:`soie.data.frames.DROPPED_PERIODS`).
    spool : path, optional
        The spool file the records are appended to (:func:`soie.data.frames.read_frames`).
    outlet : object, optional
        An LSL outlet (``push_sample(values, timestamp)``) for the ``soie-display`` stream.
    """

    def __init__(self, timing: FrameTiming, spool: Any = None, outlet: Any = None) -> None:
        self.timing = timing
        self.frames = 0
        self.dropped = 0
        self.intervals: list[float] = []
        self._last = math.nan
        self._fh = open(spool, "ab", buffering=0) if spool is not None else None
        self._outlet = outlet
        self._rec = np.zeros(1, FRAME_DTYPE)

    def flip(self, t_s: float, scene: Scene, state: dict[str, Any], frame_in_phase: int) -> bool:
        """Record one flip at ``t_s`` (LSL clock) of ``scene``; True if it was dropped.

        Parameters
        ----------
        t_s : float
            The flip's time, s.
        scene : Scene
            What it showed.
        state : dict
            The live sample it showed.
        frame_in_phase : int
            Its frame within the phase.
        """
        dt = t_s - self._last
        dropped = bool(dt > DROPPED_PERIODS * self.timing.period_s)
        if math.isfinite(dt):
            self.intervals.append(dt)
        self._last = t_s
        self.dropped += dropped
        r = self._rec[0]
        r["frame"] = self.frames
        r["flip_time_s"] = t_s
        r["trial"] = int(state.get("trial", -1))
        r["phase"] = int(state.get("phase", 0))
        r["target_shown_deg"] = scene.target_shown_deg
        r["cursor_deg"] = scene.cursor_deg
        k = min(scene.dot_angles_deg.size, N_DOT_CHANNELS)
        r["n_dots"] = k
        r["dot_angles_deg"][:] = math.nan
        r["dot_angles_deg"][:k] = scene.dot_angles_deg[:k]
        r["dropped"] = int(dropped)
        r["state_stamp_s"] = float(state.get("stamp_s", math.nan))
        r["cycle"] = int(state.get("cycle", -1))
        r["frame_in_phase"] = int(frame_in_phase)
        if self._fh is not None:
            self._fh.write(self._rec.tobytes())
        if self._outlet is not None:
            values = [
                r["frame"],
                r["trial"],
                r["phase"],
                r["target_shown_deg"],
                r["cursor_deg"],
                r["n_dots"],
                *r["dot_angles_deg"],
                r["dropped"],
                r["state_stamp_s"],
            ]
            self._outlet.push_sample([float(v) for v in values], t_s)
        self.frames += 1
        return dropped

    def close(self) -> None:
        """Close the spool. Idempotent."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None
