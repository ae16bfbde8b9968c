"""The display process's loop, and ``soie display --check``.

:func:`run_display` is ``python -m soie.display``: the participant's window on a session's
live channel, until the session asks it to stop (``display_stop``), its window is closed,
or the session's process is gone. :func:`check_screen` flips for a few seconds and
reports the screen's timing.
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from soie._errors import InputError
from soie.data.live import LiveReader, clock_s
from soie.display.geometry import FrameTiming, ScreenGeometry
from soie.display.scene import Scene, build_scene
from soie.display.window import FlipRecorder, ParticipantWindow
from soie.sim.visual import CloudTrials, DotCloud

__all__ = ["REFRESH_TOLERANCE", "check_screen", "refresh_warning", "run_display", "timing_summary"]

#: The refresh measured differs from the expected one by more than this: one stderr line.
REFRESH_TOLERANCE = 0.05


def refresh_warning(timing: FrameTiming, expected_hz: float) -> str | None:
    """The one stderr line of a refresh more than 5 % off the rig's, else None.

    A self-paced window (no vertical blank) reports the rig's refresh, so never warns.

    Parameters
    ----------
    timing : FrameTiming
        The measured refresh.
    expected_hz : float
        The rig's ``expected_refresh_hz``, Hz.
    """
    off = timing.off_by(expected_hz)
    if off <= REFRESH_TOLERANCE:
        return None
    return (
        f"soie display: measured refresh {timing.refresh_hz:.2f} Hz is {100 * off:.1f} % "
        f"off the rig's {expected_hz:g} Hz"
    )


def timing_summary(intervals_s: list[float] | np.ndarray, timing: FrameTiming) -> dict[str, Any]:
    """The flip intervals' summary: the keys of ``soie display --check --json``.

    Parameters
    ----------
    intervals_s : array_like
        Intervals between consecutive flips, s.
    timing : FrameTiming
        The measured refresh.

    Returns
    -------
    dict
        ``refresh_hz``, ``frame_interval_median_ms``, ``frame_interval_p99_ms``,
        ``frames`` (flips: intervals + 1), ``dropped_frames`` (intervals over 1.5 periods).
    """
    d = np.asarray(intervals_s, float)
    return {
        "refresh_hz": float(timing.refresh_hz),
        "frame_interval_median_ms": float(np.median(d) * 1e3) if d.size else math.nan,
        "frame_interval_p99_ms": float(np.percentile(d, 99) * 1e3) if d.size else math.nan,
        "frames": int(d.size + 1),
        "dropped_frames": int(np.sum(d > 1.5 * timing.period_s)),
    }


def check_screen(
    seconds: float = 5.0,
    *,
    windowed: bool = False,
    screen: int = 0,
    geometry: ScreenGeometry | None = None,
) -> dict[str, Any]:
    """Flip for ``seconds`` and report the screen's timing (``soie display --check``).

    Parameters
    ----------
    seconds : float
        How long to flip after the refresh is measured, s (> 0).
    windowed : bool
        A window instead of full screen.
    screen : int
        The screen.
    geometry : ScreenGeometry, optional
        The rig's screen (its expected refresh).

    Returns
    -------
    dict
        :func:`timing_summary`'s keys, plus ``expected_refresh_hz``, ``refresh_off_by``
        (relative) and ``vsync`` (False: no vertical blank, the flips paced by the window).
    """
    if not (isinstance(seconds, int | float) and math.isfinite(seconds) and seconds > 0):
        raise InputError(f"--seconds must be > 0, got {seconds!r}")
    g = geometry or ScreenGeometry()
    win = ParticipantWindow(g, windowed=windowed, screen=screen)
    try:
        timing = win.measure_refresh()
        rec = FlipRecorder(timing)
        state = {"phase": 0}
        sc = Scene("idle", ())
        end = time.perf_counter() + seconds
        while time.perf_counter() < end and not win.closed:
            win.events()
            win.draw(sc)
            rec.flip(win.flip(), sc, state, rec.frames)
    finally:
        win.close()
    out = timing_summary(rec.intervals, timing)
    out.update(
        expected_refresh_hz=g.expected_refresh_hz,
        refresh_off_by=timing.off_by(g.expected_refresh_hz),
        vsync=win.vsync,
    )
    return out


def _dots(reader: LiveReader, trial: int) -> CloudTrials | None:
    d = reader.trial_dots()
    if d is None or d["trial"] != trial:
        return None
    return CloudTrials(
        spec=DotCloud(),
        angle_deg=d["angle_deg"][None, :],
        velocity_deg_s=d["velocity_deg_s"][None, :],
        vertical_mm=d["vertical_mm"][None, :],
        duration_s=d["duration_s"],
    )


def run_display(
    channel: str,
    *,
    spool: str | Path | None = None,
    windowed: bool = False,
    screen: int = 0,
    geometry: ScreenGeometry | None = None,
    lsl: bool = True,
    photodiode: bool = False,
    max_frames: int | None = None,
) -> dict[str, Any]:
    """The participant's screen on a session's live channel, until told to stop.

    Parameters
    ----------
    channel : str
        The live channel's segment name (the ``name`` of its :class:`soie.data.live.LiveWriter`).
    spool : path, optional
        The flips' spool file (:mod:`soie.data.frames`).
    windowed : bool
        A window instead of full screen.
    screen : int
        The screen for full screen.
    geometry : ScreenGeometry, optional
        The rig's screen.
    lsl : bool
        Publish the flips on the ``soie-display`` LSL stream (when pylsl is installed).
    photodiode : bool
        Draw the photodiode patch.
    max_frames : int, optional
        Stop after this many flips (tests).

    Returns
    -------
    dict
        :func:`timing_summary` of the run, with ``why`` it ended (``stopped``, ``closed``,
        ``session gone``, ``frames``).
    """
    g = geometry or ScreenGeometry()
    reader = LiveReader(channel)
    session_pid = int(reader.header["writer_pid"][0])
    outlets: list[Any] = []

    def open_outlet() -> None:  # liblsl takes seconds to start: meanwhile the window opens
        try:
            from soie.device.lsl_outlets import DisplayOutlet

            outlets.append(DisplayOutlet(source_id=channel))
        except Exception:  # no pylsl or no liblsl: the spool still records every flip
            return

    opener = threading.Thread(target=open_outlet, name="soie-display-lsl", daemon=True)
    if lsl:
        opener.start()
    outlet = None
    win = ParticipantWindow(
        g, windowed=windowed, screen=screen, on_escape=reader.request_pause, photodiode=photodiode
    )
    why = "closed"
    rec: FlipRecorder | None = None
    try:
        timing = win.measure_refresh()
        if lsl:
            opener.join(timeout=10.0)
            outlet = outlets[0] if outlets else None
        warning = refresh_warning(timing, g.expected_refresh_hz)
        if warning is not None:
            print(warning, file=sys.stderr)
        reader.report(pid=os.getpid(), refresh_hz=timing.refresh_hz, closed=0)
        rec = FlipRecorder(timing, spool, outlet)
        key: tuple[int, int] = (-1, -2)
        start = 0
        dots: CloudTrials | None = None
        checked = time.monotonic()
        while True:
            win.wait_to_draw(timing.period_s)
            win.events()
            if win.closed:
                why = "closed"
                break
            st = reader.state_sample()
            if st["display_stop"]:
                why = "stopped"
                break
            if max_frames is not None and rec.frames >= max_frames:
                why = "frames"
                break
            now = time.monotonic()
            if now - checked > 0.5:
                checked = now
                if not _alive(session_pid):
                    why = "session gone"
                    break
            k = (int(st["phase"]), int(st["trial"]))
            if k != key:
                key, start = k, rec.frames
                dots = _dots(reader, k[1]) if st["visual"] == 2 else None
            elif st["visual"] == 2 and dots is None:
                dots = _dots(reader, k[1])
            frame = rec.frames - start
            sc = build_scene(st, frame, timing, dots=dots, geometry=g, photodiode=photodiode)
            win.draw(sc)
            t = win.flip()
            rec.flip(t, sc, st, frame)
            reader.report(
                frames=rec.frames, dropped=rec.dropped, flip_stamp_s=t, shown_stamp_s=st["stamp_s"]
            )
    finally:
        reader.report(closed=1)
        win.close()
        if rec is not None:
            rec.close()
        if outlet is not None:
            outlet.close()
        reader.close()
    assert rec is not None
    out = timing_summary(rec.intervals, rec.timing)
    out["why"] = why
    out["vsync"] = win.vsync
    out["clock_s"] = clock_s()
    return out


def _alive(pid: int) -> bool:
    if pid <= 0:
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
