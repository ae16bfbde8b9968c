"""Benchmarks of the lab suite (``soie bench --suite lab``): the participant's screen.

One run, on the simulated device (:func:`soie.device.loop.open_device` ``"sim"``): the
robot's controller in the 1 kHz wall-clock loop (:func:`soie.device.loop.run_loop`), each
cycle published on a session's live channel (:class:`soie.session.feed.SessionFeed`, a
trial's phase with the target, the handles and the torque), first without the
participant's screen, then with it attached (``python -m soie.display`` in its own
process, windowed). Keys:

- ``loop_late_fraction``: fraction of the loop's cycles more than 0.5 ms late, without the
  screen;
- ``loop_late_fraction_with_display``: the same with the screen drawing the live state;
- ``display_frame_interval_p99_ms``: 99th percentile of the screen's flip intervals, ms;
- ``display_state_latency_median_ms``, ``display_state_latency_p99_ms``: from a sample's
  stamp on the live channel to the first flip that showed it (the flip's time minus the
  stamp of the sample it drew), ms, over the flips of the loop's span. The aim: p99 <=
  one frame period + 2 ms;
- ``display_refresh_hz``, ``display_frames``, ``display_dropped``,
  ``channel_write_us`` (median time of one live-channel write, us), and the targets;
- ``loop_late_fraction_with_console``, ``console_update_hz`` (what a connected client
  receives) and the console's other rates, measured in the same run with the experimenter's
  console attached (:mod:`soie.bench.lab_console`).

Where no X display is set, the suite starts its own Xvfb (it needs one to draw). Caveats
that go with these figures: timing under Xvfb with software GL is not a monitor's timing
(there is no vertical blank: the window paces its flips itself); on 2 cores the loop and
the display's process compete for the CPU; a lab checks its own screen with
``soie display --check`` and the photodiode patch (``docs/howto/lab.md``).
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import statistics
import subprocess
import time
from collections.abc import Iterator
from typing import Any

import numpy as np

from soie._errors import InputError

__all__ = ["TARGETS", "bench_lab", "lab_loop"]

#: Targets (upper bounds); the latency's is one 60 Hz period + 2 ms.
TARGETS: dict[str, float] = {
    "loop_late_fraction": 0.001,
    "loop_late_fraction_with_display": 0.001,
    "loop_late_fraction_with_console": 0.001,
    "display_state_latency_p99_ms": 1000.0 / 60.0 + 2.0,
}


@contextlib.contextmanager
def _x_display() -> Iterator[str]:
    """The X display to draw on: ``$DISPLAY``, or a private Xvfb for the run."""
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    if shutil.which("Xvfb") is None:
        raise InputError(
            "the lab suite draws the participant's screen: set DISPLAY or install Xvfb"
        )
    r, w = os.pipe()
    proc = subprocess.Popen(
        ["Xvfb", "-displayfd", str(w), "-screen", "0", "1280x1024x24", "-nolisten", "tcp"],
        pass_fds=(w,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(w)
    with os.fdopen(r) as fh:
        number = fh.readline().strip()
    if not number:
        proc.kill()
        raise InputError("Xvfb did not start")
    os.environ["DISPLAY"] = f":{number}"
    try:
        yield os.environ["DISPLAY"]
    finally:
        os.environ.pop("DISPLAY", None)
        proc.terminate()
        proc.wait(5.0)


def lab_loop(feed: Any, seconds: float) -> dict[str, Any]:
    """The 1 kHz loop against the simulated handle, publishing every cycle on ``feed``.

    Parameters
    ----------
    feed : soie.session.feed.SessionFeed
        The live channel to publish on.
    seconds : float
        The loop's duration, s.

    Returns
    -------
    dict
        :meth:`soie.device.loop.RTResult.to_dict` with ``start_s`` and ``stop_s`` (LSL
        clock, s).
    """
    from soie.control.controller import ImpedanceController
    from soie.control.schedule import GainSchedule
    from soie.device.loop import open_device, run_loop
    from soie.impedance_map import impedance_map
    from soie.model import DEG_PER_RAD

    dev = open_device("sim", seed=0)
    ctrl = ImpedanceController(GainSchedule(impedance_map(np.arange(8.0), np.arange(8.0)), "soie"))
    target = feed.writer
    from soie.data.live import clock_s, phase_code

    trial = phase_code("trial")
    target.publish(phase=trial, trial=0, visual=1, trial_duration_s=seconds)
    state = {"n": 0}

    def hook(t_s: float, s: Any, torque_Nm: float) -> None:
        q = s.angle_rad * DEG_PER_RAD
        tgt = 18.5 * math.sin(3.04 * t_s / 3.0) * math.sin(2.51 * t_s / 3.0)
        target.publish(
            stamp_s=clock_s(),
            cycle=state["n"],
            target_deg=tgt,
            robot_deg=q,
            human_deg=q,
            torque_Nm=s.interaction_torque_Nm,
            trial_time_s=t_s,
        )
        state["n"] += 1

    t0 = clock_s()
    rt = run_loop(ctrl, dev, seconds=seconds, period_s=0.001, on_cycle=hook)
    return rt.to_dict() | {"start_s": t0, "stop_s": clock_s()}


def bench_lab(repeat: int | None = None, *, seconds: float = 5.0) -> dict[str, Any]:
    """The lab suite (module docstring).

    Parameters
    ----------
    repeat : int, optional
        Multiplies the loop's seconds (1 by default): each part runs ``seconds * repeat``.
    seconds : float
        Seconds of the loop without and with the screen, s.

    Returns
    -------
    dict
        The keys of the module docstring.
    """
    from soie.data.live import LiveWriter
    from soie.session.feed import SessionFeed

    secs = float(seconds) * (repeat or 1)
    out: dict[str, Any] = {"suite": "lab", "seconds": secs}
    w = LiveWriter()
    try:
        times = []
        for _ in range(2000):
            t = time.perf_counter()
            w.publish(stamp_s=1.0, target_deg=1.0, human_deg=2.0)
            times.append(time.perf_counter() - t)
        out["channel_write_us"] = statistics.median(times) * 1e6
    finally:
        w.close()
    plain = SessionFeed(speed=1)
    try:
        out["loop_late_fraction"] = lab_loop(plain, secs)["late_fraction"]
    finally:
        plain.close()
    from soie.bench.lab_console import bench_console

    out.update(bench_console(lab_loop, secs))
    with _x_display():
        feed = SessionFeed(speed=1, display={"windowed": True})
        try:
            rt = lab_loop(feed, secs)
            recs = feed.flips()
            refresh = feed.refresh_hz
        finally:
            feed.close()
    # the flips of the loop's span (before it, the screen showed the state left from its
    # own start-up: not a latency of the channel)
    if recs.size:
        span = (recs["flip_time_s"] > rt["start_s"] + 0.05) & (recs["flip_time_s"] <= rt["stop_s"])
        shown = recs[span & (recs["state_stamp_s"] >= rt["start_s"])]
    else:
        shown = recs
    # each sample's latency: from its stamp to the first flip that showed it
    _, first = np.unique(shown["state_stamp_s"], return_index=True) if shown.size else (0, [])
    firsts = shown[np.sort(np.asarray(first, dtype=int))] if shown.size else shown
    lat = (firsts["flip_time_s"] - firsts["state_stamp_s"]) * 1e3 if shown.size else np.empty(0)
    lat = lat[np.isfinite(lat)]
    flips = np.diff(shown["flip_time_s"]) * 1e3 if shown.size > 1 else np.empty(0)
    out.update(
        loop_late_fraction_with_display=rt["late_fraction"],
        display_frame_interval_p99_ms=float(np.percentile(flips, 99)) if flips.size else math.nan,
        display_state_latency_median_ms=float(np.median(lat)) if lat.size else math.nan,
        display_state_latency_p99_ms=float(np.percentile(lat, 99)) if lat.size else math.nan,
        display_refresh_hz=refresh,
        display_frames=int(shown.size),
        display_dropped=int(shown["dropped"].sum()) if shown.size else 0,
        targets=dict(TARGETS),
    )
    return out
