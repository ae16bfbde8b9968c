"""The session's live side: its state on the live channel, the display process, the dots.

Every ``soie session run`` publishes its state on the live channel (:mod:`soie.data.live`),
with or without EMG and with or without a screen: :class:`SessionFeed` owns the channel's
writer and the session's :class:`soie.session.state.SessionMachine`, publishes each phase
and each sample (stamped on LSL's clock, with a cycle counter), and, with ``--display``,
starts the participant's screen (``python -m soie.display``) in its own process, reads its
flips back from the spool after each trial, notices when it is lost and turns its Esc into
a pending pause request.

The dots of a trial (:func:`trial_dots`) come from the trial's own seed stream: on a
device ``SeedSequence(seed, spawn_key=(participant, 11, trial))``; on ``sim`` the stream the
simulated participant of that trial sees (``(participant, 2, trial)`` after its first two
draws, :func:`soie.experiments.human_robot_sim.simulate_trials`), so that the dots on the
screen are exactly those the simulated human saw.

The start gate (:class:`LiveGate`) runs on the measured handle angle: the countdown starts
when the cursor is within the centre's tolerance and restarts when it leaves.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from soie._errors import InputError
from soie.data.frames import FRAME_DTYPE, frames_frame, read_frames
from soie.data.live import LiveWriter, clock_s
from soie.experiments.protocol import TrialSpec
from soie.session.state import SessionMachine, Transition
from soie.sim.visual import CloudTrials, DotCloud

__all__ = [
    "CENTRE_TOLERANCE_DEG",
    "DISPLAY_LOST",
    "DISPLAY_STALL_S",
    "DOT_STREAM",
    "FIRST_FLIP_STALLS",
    "LiveGate",
    "SessionFeed",
    "trial_dots",
]

#: Why a trial is invalid when the participant's screen went away during it.
DISPLAY_LOST = "display lost"
#: A screen that has not flipped for this long, s, is lost: frozen for 30 frames at 60 Hz,
#: it shows the participant nothing of the trial. A killed one stops flipping at once, seconds
#: before the OS may report its exit on a loaded machine; a hung one never exits. (A window
#: being dragged may stop flipping on some systems, and is lost too.)
DISPLAY_STALL_S = 0.5
#: The first flip after the refresh is measured may take this many stall limits (the
#: window's first scene and the spool opening).
FIRST_FLIP_STALLS = 5
#: Spawn-key stream of a trial's dots on a device.
DOT_STREAM = 11
#: Half-width of the start position, deg of wrist angle (our choice: the paper gives none).
CENTRE_TOLERANCE_DEG = 1.0
_POLL_S = 0.02


def trial_dots(
    spec: TrialSpec, *, seed: int, participant: int, human: Any = None, settings: Any = None
) -> tuple[CloudTrials | None, tuple[int, int, int, int]]:
    """A noisy trial's dots, from the trial's own seed stream (module docstring).

    Parameters
    ----------
    spec : TrialSpec
        The trial (its ``human_noisy``: the participant sees the cloud).
    seed : int
        The session's seed.
    participant : int
        The participant's number in the cohort, 0-based.
    human : soie.sim.population.SimulatedHuman, optional
        On ``sim``: the simulated participant (its stream ``(participant, 2, trial)``).
    settings : soie.experiments.human_robot_sim.HumanRobotSettings, optional
        On ``sim``: the set-up (the target's start phases, the cloud).

    Returns
    -------
    dots : soie.sim.visual.CloudTrials or None
        One trial's dots covering ``spec.duration_s`` (None in a sharp trial).
    key : (int, int, int, int)
        ``(seed, *spawn_key)`` of the stream.
    """
    if human is not None:
        key = (int(seed), int(participant), 2, int(spec.index))
        g = human.rng(2, spec.index)
        g.standard_normal()  # the wrist's cocontraction draw
        g.integers(0, settings.target.zeros().size)  # the target's start phase
        cloud = settings.cloud
        duration = float(settings.target.duration_s)
    else:
        key = (int(seed), int(participant), DOT_STREAM, int(spec.index))
        g = np.random.default_rng(np.random.SeedSequence(key[0], spawn_key=key[1:]))
        cloud = DotCloud()
        duration = float(spec.duration_s)
    if not spec.human_noisy:
        return None, key
    return cloud.draw(g, duration_s=duration), key


class LiveGate:
    """The start gate and countdown on the measured handle angle.

    Parameters
    ----------
    countdown_s : float
        The countdown, s.
    tolerance_deg : float
        The centre's half-width, deg.
    """

    def __init__(self, countdown_s: float, tolerance_deg: float = CENTRE_TOLERANCE_DEG) -> None:
        self.countdown_s = float(countdown_s)
        self.tolerance_deg = float(tolerance_deg)
        self.restarts = 0
        self.centre_wait_s = math.nan
        self._t0 = math.nan
        self._since = math.nan

    def update(self, t_s: float, handle_deg: float) -> tuple[str, float]:
        """The phase at time ``t_s`` (from the gate's opening) with the handle there.

        Parameters
        ----------
        t_s : float
            Time since the gate opened, s.
        handle_deg : float
            The measured handle angle, deg.

        Returns
        -------
        phase : {"gate", "countdown", "go"}
        left_s : float
            The countdown's time left, s (NaN at the gate).
        """
        if math.isnan(self._t0):
            self._t0 = t_s
        inside = math.isfinite(handle_deg) and abs(handle_deg) <= self.tolerance_deg
        if not inside:
            if not math.isnan(self._since):
                self.restarts += 1
            self._since = math.nan
            return "gate", math.nan
        if math.isnan(self._since):
            self._since = t_s
            if math.isnan(self.centre_wait_s):
                self.centre_wait_s = t_s - self._t0
        left = self.countdown_s - (t_s - self._since)
        return ("go", 0.0) if left <= 1e-9 else ("countdown", left)  # 1e-9 s: float sums


class SessionFeed:
    """The live channel of one session run, and its display process.

    Parameters
    ----------
    speed : float
        The session's pacing, session time per wall-clock time (dimensionless; X > 0 runs X
        times faster than real time; 0: as fast as possible; nothing is waited out).
    display : dict, optional
        Open the participant's screen: keywords ``windowed`` (bool), ``screen`` (int),
        ``photodiode`` (bool: draw the photodiode patch), ``geometry`` (dict of
        :class:`soie.display.geometry.ScreenGeometry`), ``timeout_s`` (its start-up,
        default 60), ``stall_s`` (no flip for this long, s, and the screen is lost; default
        :data:`DISPLAY_STALL_S`).
    on_pause_request : callable, optional
        ``on_pause_request(machine)`` when the participant asks for a pause (Esc): the
        experimenter's side confirms (``machine.confirm_request()``) or dismisses it.
    """

    def __init__(
        self,
        *,
        speed: float = 1.0,
        display: dict[str, Any] | None = None,
        on_pause_request: Callable[[SessionMachine], None] | None = None,
    ) -> None:
        self.speed = float(speed)
        self.writer = LiveWriter()
        self._publishing = threading.Lock()  # the runner's and the controls' threads publish
        self.machine = SessionMachine(on_change=self._state_changed)
        self._on_request = on_pause_request
        self._cycle = 0
        self._requests = 0
        self._display_opts = display
        self._proc: subprocess.Popen[bytes] | None = None
        self._spool: Path | None = None
        self._spool_at = 0
        self._tmp: tempfile.TemporaryDirectory[str] | None = None
        self.refresh_hz = math.nan
        self.lost = False
        self._stall_s = DISPLAY_STALL_S
        self._opened_at = math.inf  # when the screen reported its refresh (monotonic)
        self._opened_stamp = math.inf  # the same moment on the LSL clock
        self.publish(phase="idle", session_state=self.machine.code)
        if display is not None:
            self.open_display()

    @property
    def has_display(self) -> bool:
        """Whether a participant's screen was opened."""
        return self._display_opts is not None

    # --------------------------------------------------------------- the channel
    def _state_changed(self, tr: Transition) -> None:
        self.publish(session_state=self.machine.code)

    def publish(self, **fields: Any) -> None:
        """Publish one sample (stamped now, the next cycle number) with these fields.

        Parameters
        ----------
        **fields : Any
            Fields of :data:`soie.data.live.STATE_DTYPE`.
        """
        with self._publishing:
            self.writer.publish(stamp_s=clock_s(), cycle=self._cycle, **fields)
            self._cycle += 1

    def wait(self, seconds: float, step: Callable[[float], dict[str, Any]] | None = None) -> None:
        """Wait out ``seconds`` of session time (scaled by the speed), publishing meanwhile.

        An abort (the machine's ``aborting``) ends the wait at its next poll.

        Parameters
        ----------
        seconds : float
            Session time, s.
        step : callable, optional
            ``step(t_s) -> fields`` for session time ``t_s`` from the wait's start: what to
            publish at each poll (every 20 ms of wall time).
        """
        if self.speed <= 0 or seconds <= 0:
            if step is not None:
                self.publish(**step(max(seconds, 0.0)))
            return
        start = time.perf_counter()
        end = start + seconds / self.speed
        while True:
            now = time.perf_counter()
            t = min((now - start) * self.speed, seconds)
            if step is not None:
                self.publish(**step(t))
            self.poll()
            if now >= end or self.machine.state == "aborting":
                return
            time.sleep(min(_POLL_S, end - now))

    def _frozen(self) -> bool:
        """Whether the screen has shown nothing new for ``stall_s`` (see :meth:`poll`).

        The flip stamp is read from the record itself, an aligned 8-byte field, not from a
        whole copy: a copy taken while the display writes is this reader's previous one,
        which after a trial run without looking is from before it and would make a healthy
        screen look frozen. Mid-write the stamp is its old or its new value, both a flip's;
        a display stopped mid-write leaves it to age. Before the screen reported its
        refresh, ``_opened_stamp`` is infinite: never frozen.
        """
        stamp = float(self.writer.back.rec["flip_stamp_s"][0])
        if stamp < self._opened_stamp:  # its loop's first flip still to come (the reset's 0)
            return time.monotonic() - self._opened_at > FIRST_FLIP_STALLS * self._stall_s
        return clock_s() - stamp > self._stall_s

    def poll(self) -> None:
        """Look at the display: a new Esc is a pause request; a dead or frozen one is lost.

        Frozen: its last flip, stamped by the display on the LSL clock, is more than
        ``stall_s`` (:data:`DISPLAY_STALL_S`) old, or its first flip has not come
        :data:`FIRST_FLIP_STALLS` times that after it measured its refresh. A frozen
        screen's process is ended, a lost screen's channel marked closed (what the console
        shows), and while it stays lost a running session is paused again.
        """
        if self._proc is None:
            return
        back = self.writer.back_sample()
        n = int(back["pause_requests"])
        if n > self._requests:
            self._requests = n
            self.machine.request("participant asked for a pause")
            if self._on_request is not None:
                self._on_request(self.machine)
        if not self.lost:
            frozen = self._frozen()
            if frozen or back["closed"] or self._proc.poll() is not None:
                self.lost = True
                if frozen and self._proc.poll() is None:
                    self._proc.kill()
                    try:  # dead before its channel is written: one writer at a time
                        self._proc.wait(0.2)
                    except subprocess.TimeoutExpired:
                        pass  # killed, not yet reaped: it runs no more code
                if not back["closed"]:
                    self.writer.back.write_orphaned({"closed": 1})
        if self.lost and self.machine.state == "running":
            try:
                self.machine.pause(DISPLAY_LOST)
            except InputError:  # aborted meanwhile from the controls' thread
                pass

    # --------------------------------------------------------------- the display
    def open_display(self) -> None:
        """Start the participant's screen and wait until it has measured its refresh.

        Raises
        ------
        soie.InputError
            It could not start (no pyglet, no screen): its own message.
        """
        opts = dict(self._display_opts or {})
        if self._tmp is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="soie-display-")
        self._spool = Path(self._tmp.name) / "frames.bin"
        self._spool.unlink(missing_ok=True)
        self._spool_at = 0
        cmd = [sys.executable, "-m", "soie.display", "--channel", self.writer.name]
        cmd += ["--spool", str(self._spool), "--screen", str(int(opts.get("screen", 0)))]
        if opts.get("windowed"):
            cmd.append("--window")
        if opts.get("photodiode"):
            cmd.append("--photodiode")
        for k, v in dict(opts.get("geometry") or {}).items():
            cmd += ["--" + k.replace("_", "-"), repr(float(v))]
        reset = {"pid": 0, "refresh_hz": 0.0, "closed": 0, "pause_requests": 0}
        reset |= {"frames": 0, "flip_stamp_s": 0.0}
        self.writer.back.write(reset)
        self._requests = 0
        stall = opts.get("stall_s", DISPLAY_STALL_S)
        if not (isinstance(stall, int | float) and math.isfinite(stall) and stall > 0):
            raise InputError(f"the display's stall_s must be a number > 0 s, got {stall!r}")
        self._stall_s = float(stall)
        self.writer.publish(display_stop=0)
        self._proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        deadline = time.monotonic() + float(opts.get("timeout_s", 60.0))
        while time.monotonic() < deadline:
            back = self.writer.back_sample()
            if back["pid"] == self._proc.pid and back["refresh_hz"] > 0:
                self.refresh_hz = float(back["refresh_hz"])
                self.lost = False
                self._opened_at, self._opened_stamp = time.monotonic(), clock_s()
                self._pass_stderr()
                return
            if self._proc.poll() is not None:
                err = (self._proc.stderr.read() if self._proc.stderr else b"").decode()
                last = (err.strip().splitlines() or ["it exited"])[-1]
                raise InputError(f"the participant's screen did not start: {last}")
            time.sleep(0.02)
        self._proc.kill()
        raise InputError("the participant's screen did not start in time")

    def _pass_stderr(self) -> None:
        """Forward the display's stderr (its refresh warning) to ours, from a thread."""
        import threading

        proc = self._proc

        def forward() -> None:
            assert proc is not None and proc.stderr is not None
            for line in proc.stderr:
                sys.stderr.write(line.decode(errors="replace"))

        threading.Thread(target=forward, name="soie-display-stderr", daemon=True).start()

    def display_alive(self) -> bool:
        """Whether the screen is up (False without one)."""
        self.poll()
        return self._proc is not None and not self.lost

    def kill_display(self, sig: int = signal.SIGKILL) -> None:
        """Send the display process a signal (the fault tests): SIGKILL, or SIGSTOP to hang it.

        Parameters
        ----------
        sig : int
            The signal. After SIGKILL this waits (5 s at most) for the process to end.
        """
        if self._proc is not None and self._proc.poll() is None:
            os.kill(self._proc.pid, sig)
            if sig == signal.SIGKILL:
                self._proc.wait(5.0)

    def frames_since(self, trial: int) -> pd.DataFrame | None:
        """Every flip recorded since the last call, stored with ``trial`` (None: no screen).

        No flip is left out: the flips drawn after the previous trial was stored (its score
        screen while the store wrote it, the calibration before the first trial) come with
        this one, each with the trial it was drawn in as ``shown_trial``.

        Parameters
        ----------
        trial : int
            The trial index.

        Returns
        -------
        pandas.DataFrame or None
            :func:`soie.data.frames.frames_frame` of those flips.
        """
        if self._spool is None:
            return None
        recs, self._spool_at = read_frames(self._spool, self._spool_at)
        return frames_frame(recs)

    def flips(self) -> np.ndarray:
        """Every flip recorded by the screen so far (:data:`soie.data.frames.FRAME_DTYPE`)."""
        if self._spool is None:
            return np.zeros(0, FRAME_DTYPE)
        return read_frames(self._spool)[0]

    def close(self) -> None:
        """Tell the screen to close, wait for it (5 s, then kill), drop the channel."""
        self.writer.publish(display_stop=1, phase="done")
        if self._proc is not None:
            try:
                self._proc.wait(5.0)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait(5.0)
        self.writer.close()
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None
