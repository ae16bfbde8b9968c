"""A device session live: the link at zero torque between trials, the gate on the handle."""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path

import numpy as np

from soie.data.live import LiveReader, phase_name
from soie.data.store import SessionStore
from soie.device.sim_server import SimHi5Server
from soie.session import run_session
from soie.session.feed import SessionFeed
from soie.sim.target import HUMAN_ROBOT_TARGET

# --quick trials last 1 s: the simulated partner follows the target for 1 s after each
# reset and holds the centre between trials (soie.device.sim_server).
TARGET = HUMAN_ROBOT_TARGET.__class__(**{**HUMAN_ROBOT_TARGET.__dict__, "duration_s": 1.0})
SID = "human-robot-P01"
#: A device trial records every 10th cycle (soie.session.record.run_device_trial).
EVERY = 10


def _watch(name: str, stop: threading.Event, seen: list[dict]) -> None:
    r = LiveReader(name)
    try:
        while not stop.is_set():
            seen.append(r.state_sample())
            time.sleep(0.002)
    finally:
        r.close()


def test_between_trials_the_link_runs_and_the_gate_is_live_and_recorded(tmp_path: Path) -> None:
    with SimHi5Server(host="127.0.0.1", seed=0, target=TARGET) as srv:
        feed = SessionFeed(speed=1)
        seen: list[dict] = []
        stop = threading.Event()
        th = threading.Thread(target=_watch, args=(feed.writer.name, stop, seen), daemon=True)
        th.start()
        try:

            def pause_after_first(spec, outcome) -> None:
                if spec.index == 0:
                    feed.machine.pause()

            res = run_session(
                tmp_path,
                "P01",
                device=srv.url,
                speed=1,
                quick=True,
                trials=3,
                feed=feed,
                on_trial=pause_after_first,
            )
        finally:
            stop.set()
            th.join(5.0)
            feed.close()
        assert res.recorded == [0] and res.stopped == "paused: experimenter"
        phases = [phase_name(s["phase"]) for s in seen]
        # rest, then the gate or straight into the countdown (the partner is at the centre),
        # then the trial: all live on the link
        assert "rest" in phases and "countdown" in phases and "trial" in phases
        assert phases.index("rest") < phases.index("countdown") < phases.index("trial")
        cd = [s for s, p in zip(seen, phases, strict=True) if p == "countdown"]
        assert all(abs(s["human_deg"]) <= 1.0 for s in cd)  # the measured handle is centred
        # The trial's samples as published, each cycle once (the reader may see one twice).
        tr = {int(s["cycle"]): s for s, p in zip(seen, phases, strict=True) if p == "trial"}
        good = {
            c: math.isfinite(s["target_deg"]) and math.isfinite(s["robot_deg"])
            for c, s in tr.items()
        }
        st = SessionStore(tmp_path)
        flags = st.trial_table(SID).set_index("trial_index").loc[0]
        cycles, invalid = int(flags["flag_cycles"]), int(flags["flag_invalid_cycles"])
        rec = st.read_trial(SID, 0)
        assert len(rec) == -(-cycles // EVERY)  # its recorded rows: cycle EVERY * row
        # Every cycle is published, one sample each: a recorded cycle seen live (by its time
        # from the trial's start) is as many published samples after another as the control
        # cycles between them.
        row_of = {float(x): i for i, x in enumerate(rec["time_s"]) if math.isfinite(x)}
        # A state change after the trial (the pause here) republishes the newest sample, the
        # last cycle's (phase trial, its time), under the next cycle numbers: that time is
        # not one cycle's, so it is left out of the matching when the last cycle was a
        # recorded one.
        if (cycles - 1) % EVERY == 0:
            row_of.pop(float(rec["time_s"].iloc[-1]), None)
        both = [(c, row_of[x]) for c, s in tr.items() if (x := float(s["trial_time_s"])) in row_of]
        offsets = {c - EVERY * i for c, i in both}
        assert len(both) >= 2 and len(offsets) == 1, both
        c0 = offsets.pop()  # the trial's first cycle, as published
        assert min(tr) >= c0
        # after its cycles, only such republished samples: all with one time, the latest
        after = {float(s["trial_time_s"]) for c, s in tr.items() if c >= c0 + cycles}
        tr = {c: s for c, s in tr.items() if c < c0 + cycles}
        assert len(after) <= 1 and all(
            t >= float(s["trial_time_s"]) for t in after for s in tr.values()
        )
        good = {c: good[c] for c in tr}
        # One without a fresh packet (a stale read) carries NaN: where the recorded row says
        # invalid, and only as often as the trial counted stale reads.
        assert all(good[c] == bool(rec["valid"].iloc[i]) for c, i in both)
        n_good = sum(good.values())
        assert len(tr) - n_good <= invalid and n_good <= cycles - invalid, (len(tr), n_good)
        # resume: the next trial's timeline goes on from the recorded one
        res = run_session(tmp_path, "P01", device=srv.url, speed=1, quick=True, trials=3)
    assert res.recorded == [1, 2] and res.stopped is None
    t = SessionStore(tmp_path).trial_table(SID).set_index("trial_index")
    for i in (1, 2):
        assert t.loc[i, "rest_start_s"] == t.loc[i - 1, "stop_s"]
        assert np.isclose(t.loc[i, "stop_s"] - t.loc[i, "start_s"], 1.0, rtol=0, atol=1e-12)
        # The gate opened at once: the server holds the partner at the centre between
        # trials, so the handle, once there, stays there through the countdown (no restart),
        # and the gate's wait for the centre is 0, or the stale (NaN) first reads of a
        # loaded machine (0.12 s once, beside the rest of the lab tests), where waiting for a
        # handle to come back would take seconds. The wait is the 0.25 s rest, the gate's
        # wait and the countdown (0.15 s quick), as recorded; the phases keep to absolute
        # deadlines, so the rest of it is late wake-ups (0.55 s in all once, with the whole
        # test suite beside it). A new link's gate (trial 1) waits for its stream too, and,
        # starved of CPU, for a simulated partner that strayed off the centre meanwhile.
        wait = t.loc[i, "start_s"] - t.loc[i, "rest_start_s"]
        assert t.loc[i, "countdown_restarts"] == 0 and t.loc[i, "gate_opened"]
        centre = t.loc[i, "centre_wait_s"]
        assert 0.0 <= centre and 0.25 + centre + 0.15 <= wait + 1e-6, (centre, wait)
        if i == 2:  # (trial 1 opens a new link: its first reads wait for the stream)
            assert 0.25 + 0.15 <= wait < 3.0, wait
        assert 0.4 <= wait < 5.0, wait


def test_a_device_that_never_answers_ends_the_session_with_one_line(tmp_path: Path) -> None:
    # Nothing listens on port 9: the live gate would wait for a handle that never reports.
    import subprocess
    import sys

    argv = ["session", "run", "--participant=P01", f"--store={tmp_path}", "--speed=50"]
    argv += ["--trials=2", "--device=udp://127.0.0.1:9", "--json"]
    p = subprocess.run(
        [sys.executable, "-m", "soie", *argv], capture_output=True, text=True, timeout=120
    )
    assert p.returncode == 2 and p.stdout == ""
    assert len(p.stderr.splitlines()) == 1 and "no answer from the device" in p.stderr
