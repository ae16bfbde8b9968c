"""The session's live side: the state machine, the live gate, the dots' seed streams."""

from __future__ import annotations

import math

import numpy as np
import pytest

from soie import InputError
from soie.data.live import LiveReader, phase_name, state_name
from soie.session import plan_session
from soie.session.feed import LiveGate, SessionFeed, trial_dots
from soie.session.phases import sim_handle_path
from soie.session.plan import planned_spec
from soie.session.state import SessionMachine


def test_state_machine_moves_and_refusals() -> None:
    seen = []
    m = SessionMachine(on_change=seen.append)
    assert m.state == "running" and m.next_trial() and m.code == 0
    m.pause()
    assert m.state == "pausing" and not m.next_trial()
    m.trial_ended()
    assert m.state == "paused" and m.pause_reason == "experimenter"
    m.resume()
    assert m.state == "running" and m.pause_reason is None
    m.request("participant asked for a pause")
    assert m.state == "running"  # a request is not a pause
    m.dismiss_request()
    with pytest.raises(InputError, match="no pause request"):
        m.confirm_request()
    m.request("participant asked for a pause")
    m.confirm_request()
    assert m.state == "pausing" and m.pause_reason == "participant asked for a pause"
    m.abort()
    assert m.state == "aborting" and not m.wait_until_running(0.01)
    with pytest.raises(InputError, match="aborting cannot resume"):
        m.resume()
    assert [(t.before, t.after) for t in seen] == [
        ("running", "pausing"),
        ("pausing", "paused"),
        ("paused", "running"),
        ("running", "pausing"),
        ("pausing", "aborting"),
    ]


def test_live_gate_waits_for_the_centre_and_restarts_the_countdown() -> None:
    g = LiveGate(countdown_s=3.0, tolerance_deg=1.0)
    assert g.update(0.0, 5.0)[0] == "gate"
    assert g.update(1.0, 0.5) == ("countdown", 3.0)
    assert g.update(2.0, 0.0)[0] == "countdown"
    assert g.update(2.5, 2.0)[0] == "gate"  # left the centre: the countdown restarts
    assert g.update(3.0, 0.0) == ("countdown", 3.0)
    assert g.update(6.0, 0.0) == ("go", 0.0)
    assert (g.centre_wait_s, g.restarts) == (1.0, 1)
    assert math.isnan(LiveGate(1.0).update(0.0, math.nan)[1])  # no reading: not at the centre


@pytest.mark.parametrize(("wait", "restarts"), [(0.0, 0), (2.5, 0), (1.0, 2)])
def test_simulated_handle_reproduces_the_timeline_through_the_live_gate(
    wait: float, restarts: int
) -> None:
    rest, cd, away = 5.0, 3.0, 0.7
    row = {
        "rest_start_s": 100.0,
        "centre_wait_s": wait,
        "countdown_restarts": restarts,
        "start_s": 100.0 + rest + wait + restarts * (cd + away) + cd,
    }
    handle = sim_handle_path(row, rest, cd)
    gate = LiveGate(cd)
    total = row["start_s"] - row["rest_start_s"] - rest
    grid = np.arange(0.0, total + 0.01, 0.001)
    phases = [gate.update(t, handle(t))[0] for t in grid]
    opened = grid[phases.index("go")]
    # it opens at the row's start_s, within the 1 ms grid (a return can land 1 ms late)
    assert total - 1e-9 <= opened <= total + 0.0025, (opened, total)
    assert gate.restarts == restarts and gate.centre_wait_s == pytest.approx(wait, abs=1e-3)


def test_dots_of_a_simulated_trial_are_the_ones_its_human_saw(monkeypatch) -> None:
    """trial_dots replays the stream simulate_trials draws the cloud from."""
    from soie.session.record import simulated_participant
    from soie.sim import wrist_trial
    from soie.sim.population import draw_humans
    from soie.sim.visual import DotCloud

    plan = plan_session("P01", quick=True, trials=11)
    spec = planned_spec(plan.planned[10])
    assert spec.human_noisy
    human = draw_humans(1, seed=0)[0]
    drawn = []
    real = DotCloud.draw

    def capture(self, rng, n_trials=1, *, duration_s=20.0):
        out = real(self, rng, n_trials, duration_s=duration_s)
        drawn.append(out)
        return out

    monkeypatch.setattr(wrist_trial.DotCloud, "draw", capture)
    p = simulated_participant(human, plan.settings)
    p.calibration = p.calibrate(plan.protocol_spec.calibration)
    p.run_trial(spec)
    assert drawn  # the trial drew its cloud
    dots, key = trial_dots(spec, seed=0, participant=0, human=human, settings=plan.settings)
    assert dots is not None and key == (0, 0, 2, 10)
    for name in ("angle_deg", "velocity_deg_s", "vertical_mm"):
        np.testing.assert_array_equal(getattr(dots, name), getattr(drawn[-1], name))
    # on a device the dots come from the trial's own stream (participant, 11, trial)
    dev, key = trial_dots(spec, seed=0, participant=0)
    assert key == (0, 0, 11, 10) and dev is not None
    assert not np.array_equal(dev.angle_deg, dots.angle_deg)
    again, _ = trial_dots(spec, seed=0, participant=0)
    np.testing.assert_array_equal(again.angle_deg, dev.angle_deg)  # deterministic
    assert trial_dots(planned_spec(plan.planned[0]), seed=0, participant=0)[0] is None


def test_the_session_always_publishes_its_state(tmp_path) -> None:
    """Without a screen and without EMG the live channel carries the phases and samples."""
    from soie.session import run_session

    feed = SessionFeed(speed=0)
    r = LiveReader(feed.writer.name)
    seen: list[tuple[str, int]] = []

    def on_trial(spec, outcome) -> None:
        s = r.state_sample()
        seen.append((phase_name(s["phase"]), s["trial"]))
        assert math.isfinite(s["human_deg"]) and math.isfinite(s["target_deg"])
        assert state_name(s["session_state"]) == "running" and s["stamp_s"] > 0

    try:
        run_session(tmp_path, "P01", speed=0, quick=True, trials=2, feed=feed, on_trial=on_trial)
    finally:
        r.close()
        feed.close()
    assert seen == [("score", 0), ("score", 1)]


@pytest.mark.parametrize("new_condition", [False, True])
def test_a_trials_index_comes_with_its_rests_phase(new_condition: bool) -> None:
    # Published apart, a flip between the two records would show the previous trial's
    # score screen as this trial's (shown_trial of the next trial, phase "score").
    from soie.session.phases import publish_trial_start

    plan = plan_session("P01", quick=True, trials=3)
    spec = planned_spec(plan.planned[2])
    feed = SessionFeed(speed=0)
    r = LiveReader(feed.writer.name)
    try:
        feed.publish(trial=1, phase="score", score_deg=2.0)
        before = r.state_sample()["cycle"]
        publish_trial_start(feed, plan, spec, None, new_condition=new_condition)
        s = r.state_sample()
    finally:
        r.close()
        feed.close()
    assert s["cycle"] == before + 1  # one record
    assert s["trial"] == spec.index
    assert phase_name(s["phase"]) == ("condition_change" if new_condition else "rest")


class _Clock:
    """The feed module's clocks, set by hand: its stall limits are judged on the stamps and
    times the tests set, not on how long this machine took between two statements."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        import time
        import types

        from soie.session import feed as feed_module

        self.now_s = 1000.0  # the LSL clock, s
        self.offset_s = 5000.0  # time.monotonic ahead of it: a swapped clock shows
        clock = types.SimpleNamespace(
            monotonic=lambda: self.now_s + self.offset_s,
            perf_counter=time.perf_counter,
            sleep=time.sleep,
        )
        monkeypatch.setattr(feed_module, "time", clock)  # the feed module's only
        monkeypatch.setattr(feed_module, "clock_s", lambda: self.now_s)

    @property
    def monotonic_s(self) -> float:
        """The feed module's ``time.monotonic()``, s."""
        return self.now_s + self.offset_s


@pytest.fixture
def screen_process(monkeypatch: pytest.MonkeyPatch):
    """A feed whose 'screen' is a real process that never flips (nothing is drawn), and
    the feed module's hand-set clock."""
    import subprocess
    import sys

    clock = _Clock(monkeypatch)
    feed = SessionFeed(speed=0)
    proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    feed._proc, feed._display_opts = proc, {}
    feed.writer.back.write({"pid": proc.pid, "refresh_hz": 60.0, "frames": 0, "closed": 0})
    # as open_display does when the refresh comes: here 1 s ago, within the first flip's limit
    feed._opened_at, feed._opened_stamp = clock.monotonic_s - 1.0, clock.now_s - 1.0
    yield feed, proc, clock
    proc.kill()
    proc.wait(10.0)
    feed.writer.close()


def _closed(feed: SessionFeed) -> int:
    reader = LiveReader(feed.writer.name)
    try:
        rec, fresh = reader.back.read()
        assert fresh  # a whole record: the counter is even
        return int(rec["closed"][0])
    finally:
        reader.close()


def test_a_screen_that_stops_flipping_is_lost_and_ended(screen_process) -> None:
    from soie.session.feed import DISPLAY_LOST, DISPLAY_STALL_S

    feed, proc, clock = screen_process
    # Not flipped yet since its refresh came (1 s ago, under 2.5 s): not frozen.
    feed.poll()
    assert not feed.lost and proc.poll() is None
    # Flipping: its last flip well under the limit ago.
    feed.writer.back.write({"frames": 5, "flip_stamp_s": clock.now_s - 0.2 * DISPLAY_STALL_S})
    feed.poll()
    assert not feed.lost and feed.machine.state == "running"
    # Its last flip over the limit ago, the process alive (as a hung or dying one is):
    # lost, its process ended, the channel says closed, the session pauses.
    feed.writer.back.write({"frames": 6, "flip_stamp_s": clock.now_s - 1.2 * DISPLAY_STALL_S})
    feed.poll()
    assert feed.lost and proc.wait(10.0) != 0 and _closed(feed) == 1
    assert feed.machine.state == "pausing" and feed.machine.pause_reason == DISPLAY_LOST
    # Resumed with the screen still lost: paused again at the next look.
    feed.machine.resume()
    feed.poll()
    assert feed.machine.state == "pausing"


def test_a_write_in_flight_is_judged_on_its_newest_stamp(screen_process) -> None:
    from soie.session.feed import DISPLAY_STALL_S

    feed, proc, clock = screen_process
    # The feed's last whole copy of the record is old (from before a trial run without
    # looking), and the display is writing its newest flip right now.
    feed.writer.back.write({"frames": 6, "flip_stamp_s": clock.now_s - 10.0})
    feed.writer.back_sample()
    feed.writer.back.write({"frames": 7, "flip_stamp_s": clock.now_s})
    feed.writer.back.seq[0] += 1  # a write in flight
    feed.poll()
    assert not feed.lost and proc.poll() is None
    # The display stopped there, mid-write: its stamp ages past the limit.
    clock.now_s += 1.2 * DISPLAY_STALL_S
    feed.poll()
    assert feed.lost and proc.wait(10.0) != 0
    assert _closed(feed) == 1  # written whole over the dead writer's half write


def test_a_screen_that_never_flips_after_its_refresh_is_lost(screen_process) -> None:
    from soie.session.feed import DISPLAY_STALL_S, FIRST_FLIP_STALLS

    feed, proc, clock = screen_process
    feed._opened_at = clock.monotonic_s - 0.8 * FIRST_FLIP_STALLS * DISPLAY_STALL_S
    # its first flip being written: the count new, the stamp still the reset's 0
    feed.writer.back.write({"frames": 1, "flip_stamp_s": 0.0})
    feed.poll()
    assert not feed.lost
    feed._opened_at = clock.monotonic_s - 1.2 * FIRST_FLIP_STALLS * DISPLAY_STALL_S
    feed.poll()
    assert feed.lost and proc.wait(10.0) != 0
