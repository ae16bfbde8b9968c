"""The session with the participant's screen, under Xvfb: phases, flips, dots, faults."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from soie.data.live import LiveReader, phase_name
from soie.data.store import SessionStore
from soie.display.geometry import FrameTiming
from soie.display.scene import cloud_dots_at_frame
from soie.session import plan_session, run_session
from soie.session.feed import DISPLAY_LOST, SessionFeed, trial_dots
from soie.session.plan import planned_spec

ORDER = ["rest", "condition_change", "gate", "countdown", "trial", "score"]
SID = "human-robot-P01"
#: The screen of a test where its loss is not the subject: 3 s without a flip before it
#: counts as lost (0.5 s by default), so a display process descheduled on a loaded machine
#: does not end a trial that must stay valid.
HEALTHY = {"windowed": True, "stall_s": 3.0}


def _phases_in_order(phases: pd.Series) -> list[str]:
    """The phases in the order they were first drawn (runs of equal phases merged)."""
    runs = [p for i, p in enumerate(phases) if i == 0 or p != phases.iloc[i - 1]]
    return runs


@pytest.mark.slow
def test_end_to_end_three_trials_with_the_screen(xvfb: str, tmp_path: Path) -> None:
    """``soie session run --device sim --display --window --speed 5`` of 3 trials."""
    store = tmp_path / "store"
    cmd = [sys.executable, "-m", "soie", "session", "run", "--participant", "P01"]
    cmd += ["--store", str(store), "--device", "sim", "--display", "--window"]
    cmd += ["--speed", "5", "--quick", "--trials", "3", "--json"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=240, env=os.environ)
    assert p.returncode == 0, p.stderr
    st = SessionStore(store)
    stored = []
    for i in range(3):
        fr = st.read_trial_frames(SID, i)
        assert fr is not None and len(fr) > 10
        assert np.all(np.diff(fr["frame"].to_numpy()) == 1)  # every flip, none twice
        stored.append(fr)
    every = pd.concat(stored).sort_values("frame")
    for i in range(3):
        # A trial's flips by the trial they were drawn in (its score screen may be stored
        # with the next trial, the calibration with the first; the last score comes after
        # the last trial is stored): every phase drawn, in the protocol's order, each once
        # (the simulated participant brought the cursor to the centre, so the gate opened
        # and the countdown ran).
        fr = every[every["shown_trial"] == i]
        runs = [r for r in _phases_in_order(fr["phase"]) if r not in ("gate", "calibration")]
        want = ["rest", "countdown", "trial", "score"]
        assert runs == want or (i == 2 and runs == want[:3]), (i, runs)
        phases = list(_phases_in_order(fr["phase"]))
        assert phases.index("gate") < phases.index("countdown") < phases.index("trial")
        shown = fr[fr["phase"] == "trial"]
        assert shown["target_shown_deg"].notna().all() and (shown["n_dots"] == 0).all()
        assert fr.loc[fr["phase"] != "trial", "target_shown_deg"].isna().all()
    out = tmp_path / "out"
    e = subprocess.run(
        [
            sys.executable,
            "-m",
            "soie",
            "session",
            "export",
            "--store",
            str(store),
            "--out",
            str(out),
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert e.returncode == 0, e.stderr
    frames = pd.read_parquet(out / "frames.parquet")
    trials = pd.read_parquet(out / "trials.parquet")
    assert list(frames.columns) == [
        "session_id",
        "trial_index",
        "frame",
        "flip_time_s",
        "phase",
        "target_shown_deg",
        "cursor_deg",
        "n_dots",
        "dot_angles_deg",
        "dropped",
        "shown_trial",
    ]
    assert len(frames) == trials["display_frames"].sum() and frames["frame"].is_unique
    # No flip is lost between trials: from the first stored flip to the last, every frame
    # number once (the score screen drawn while a trial is stored goes with the next one).
    numbers = np.sort(frames["frame"].to_numpy())
    assert np.all(np.diff(numbers) == 1)
    assert set(frames["shown_trial"]) <= {-1, 0, 1, 2}
    assert (trials["display_dropped"] == frames.groupby("trial_index")["dropped"].sum()).all()
    assert len(pd.read_parquet(out / "emg.parquet")) == 0  # no EMG in this session


def _pause_after(feed: SessionFeed, index: int):
    def on_trial(spec, outcome) -> None:
        if spec.index == index:
            feed.machine.pause()

    return on_trial


def _first_trial_without_screen(root: Path, trials: int) -> None:
    """Calibration and trial 0 as fast as possible: the screen's tests start at trial 1."""
    feed = SessionFeed(speed=0)
    try:
        res = run_session(
            root,
            "P01",
            speed=0,
            quick=True,
            trials=trials,
            feed=feed,
            on_trial=_pause_after(feed, 0),
        )
    finally:
        feed.close()
    assert res.recorded == [0]


def _wait_phase(name: str, trial: int, phase: str, timeout_s: float = 60.0) -> bool:
    r = LiveReader(name)
    try:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            s = r.state_sample()
            if s["trial"] == trial and phase_name(s["phase"]) == phase:
                return True
            time.sleep(0.005)
        return False
    finally:
        r.close()


def test_dots_shown_frame_by_frame_are_the_simulated_humans(xvfb: str, tmp_path: Path) -> None:
    """Trial 10 of P01 is noisy: every flip shows the dots of that trial's own stream."""
    feed = SessionFeed(speed=0)
    res = run_session(
        tmp_path, "P01", speed=0, quick=True, trials=11, feed=feed, on_trial=_pause_after(feed, 9)
    )
    feed.close()
    assert res.stopped == "paused: experimenter" and res.recorded == list(range(10))
    res = run_session(tmp_path, "P01", speed=1, quick=True, trials=11, display=HEALTHY)
    assert res.recorded == [10] and res.stopped is None
    st = SessionStore(tmp_path)
    fr = st.read_trial_frames(SID, 10)
    flags = st.trial_table(SID).set_index("trial_index").loc[10]
    timing = FrameTiming(float(flags["flag_display_refresh_hz"]))
    shown = fr[fr["phase"] == "trial"]
    assert len(shown) > 30 and (shown["n_dots"] == 8).all()
    plan = plan_session("P01", quick=True, trials=11)
    from soie.sim.population import draw_humans

    human = draw_humans(1, seed=0)[0]
    dots, _ = trial_dots(
        planned_spec(plan.planned[10]), seed=0, participant=0, human=human, settings=plan.settings
    )
    assert dots is not None
    first = int(shown["frame"].iloc[0])
    for frame, target, angles in zip(
        shown["frame"], shown["target_shown_deg"], shown["dot_angles_deg"], strict=True
    ):
        want, _ = cloud_dots_at_frame(dots, int(frame) - first, timing)
        np.testing.assert_allclose(np.asarray(angles) - target, want, atol=1e-9)


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGSTOP], ids=["killed", "hung"])
def test_killed_display_gives_an_invalid_trial_and_a_paused_session(
    xvfb: str, tmp_path: Path, sig: int
) -> None:
    # The screen stops flipping 0.1 s into trial 2's 1 s: killed (the OS may report the exit
    # seconds later on a loaded machine, 4.3 s once beside 6 busy processes on 2 cores) or
    # hung (it never exits). Either way it has not flipped for DISPLAY_STALL_S (0.5 s) before
    # the trial ends: the trial is invalid and the session pauses after it.
    _first_trial_without_screen(tmp_path, 4)
    feed = SessionFeed(speed=1, display={"windowed": True})

    def killer() -> None:
        if _wait_phase(feed.writer.name, 2, "trial"):
            time.sleep(0.1)
            feed.kill_display(int(sig))

    th = threading.Thread(target=killer, daemon=True)
    th.start()
    try:
        res = run_session(tmp_path, "P01", speed=1, quick=True, trials=4, feed=feed)
    finally:
        feed.close()
    th.join(5.0)
    assert res.stopped == f"paused: {DISPLAY_LOST}" and res.recorded == [1, 2]
    st = SessionStore(tmp_path)
    table = st.trial_table(SID).set_index("trial_index")
    assert table.loc[1, "flag_valid"] == True  # noqa: E712
    assert table.loc[2, "flag_valid"] == False  # noqa: E712
    assert table.loc[2, "flag_invalid_reason"] == DISPLAY_LOST
    assert len(st.read_trial(SID, 2)) == 100  # the trial's samples are all kept
    assert (st.read_trial_frames(SID, 2)["phase"] == "trial").any()  # flips until the kill
    # resuming reopens the screen and runs the rest: nothing lost
    res = run_session(tmp_path, "P01", speed=1, quick=True, trials=4, display=HEALTHY)
    assert res.recorded == [3] and res.stopped is None
    assert st.completed(SID) == {0, 1, 2, 3}


def test_escape_asks_to_confirm_a_pause(xvfb: str, tmp_path: Path, press_escape) -> None:
    """A real Esc in the window: the session asks, the answer pauses after the trial."""
    asked: list[str] = []

    def confirm(machine) -> None:
        asked.append(machine.pending_request)
        machine.confirm_request()

    _first_trial_without_screen(tmp_path, 3)
    feed = SessionFeed(speed=1, display=HEALTHY, on_pause_request=confirm)

    def escape() -> None:
        if _wait_phase(feed.writer.name, 1, "trial"):
            press_escape()

    th = threading.Thread(target=escape, daemon=True)
    th.start()
    try:
        res = run_session(tmp_path, "P01", speed=1, quick=True, trials=3, feed=feed)
    finally:
        feed.close()
    th.join(5.0)
    assert asked == ["participant asked for a pause"]
    assert res.recorded == [1] and res.stopped == "paused: participant asked for a pause"
    moves = [(t.before, t.after) for t in feed.machine.history]
    assert moves == [("running", "pausing"), ("pausing", "paused")]
    # the window stayed open through the Esc: the screen was never lost
    table = SessionStore(tmp_path).trial_table(SID).set_index("trial_index")
    assert table.loc[1, "flag_valid"] == True  # noqa: E712


def test_a_screen_hung_in_a_device_trial_makes_it_invalid(xvfb: str, tmp_path: Path) -> None:
    # A device trial runs its 1 kHz loop without looking at the screen: the loss is seen
    # when the trial is stored (its last flip then 0.9 s old, over DISPLAY_STALL_S).
    from soie.device.sim_server import SimHi5Server
    from soie.sim.target import HUMAN_ROBOT_TARGET

    target = HUMAN_ROBOT_TARGET.__class__(**{**HUMAN_ROBOT_TARGET.__dict__, "duration_s": 1.0})
    with SimHi5Server(host="127.0.0.1", seed=0, target=target) as srv:
        feed = SessionFeed(speed=1, display={"windowed": True})

        def hang() -> None:
            if _wait_phase(feed.writer.name, 0, "trial"):
                time.sleep(0.1)
                feed.kill_display(int(signal.SIGSTOP))

        th = threading.Thread(target=hang, daemon=True)
        th.start()
        try:
            res = run_session(
                tmp_path, "P01", device=srv.url, speed=1, quick=True, trials=2, feed=feed
            )
        finally:
            feed.close()
        th.join(5.0)
    assert res.stopped == f"paused: {DISPLAY_LOST}" and res.recorded == [0]
    table = SessionStore(tmp_path).trial_table(SID).set_index("trial_index")
    assert table.loc[0, "flag_valid"] == False  # noqa: E712
    assert table.loc[0, "flag_invalid_reason"] == DISPLAY_LOST
