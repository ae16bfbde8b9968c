"""The live controller-state stream of a session on a device: the UDP simulated server on
loopback, LSL on loopback; a sample per control cycle, stamped from the loop's start."""

from __future__ import annotations

import threading
import time
import uuid
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from soie.data.store import SessionStore
from soie.device.lsl import configure_lsl, liblsl_problem

PROBLEM = liblsl_problem()
pytestmark = pytest.mark.skipif(PROBLEM is not None, reason=f"liblsl cannot load: {PROBLEM}")
SID = "human-robot-P01"
FS = 1000.0
SETUP_S = 0.05  # extra set-up before the trial's loop, s: stamps from before it are early


@pytest.fixture(autouse=True)
def _loopback() -> None:
    configure_lsl(known_peers=["127.0.0.1"], resolve_scope="machine")


def _name(kind: str) -> str:
    return f"soie-test-{kind}-{uuid.uuid4().hex[:10]}"


def test_a_device_session_streams_each_cycle_stamped_from_the_loops_start(
    tmp_path: Path, monkeypatch: Any
) -> None:
    import pylsl

    import soie.session.lsl_link as lsl_link
    import soie.session.record as record
    from soie.device.lsl_outlets import SimulatedEmgOutlet
    from soie.model import DEG_PER_RAD
    from soie.session import run_session
    from soie.session.soak import LoopbackRig

    store = tmp_path / "s"

    class Stop(Exception):
        pass

    def stop(spec: Any, outcome: Any) -> None:
        raise Stop

    real_loop = record.run_loop
    before: list[float] = []  # LSL time just before each trial's loop is called, s
    loop_s: list[float] = []  # each loop's run, from its time 0 to its return, s
    t0: list[float] = []  # each trial's time 0 on the LSL clock, as the session stamped it

    def slow_loop(*args: Any, **kw: Any) -> Any:
        time.sleep(SETUP_S)  # a slower device reset: the loop starts later still
        before.append(pylsl.local_clock())
        start: list[int] = []
        on_start = kw["on_start"]

        def started(start_ns: int) -> None:
            start.append(start_ns)  # the loop's time 0 on its own clock
            on_start(start_ns)

        res = real_loop(*args, **(kw | {"on_start": started}))
        loop_s.append((time.perf_counter_ns() - start[0]) * 1e-9)
        return res

    real_start = lsl_link.TrialState.start

    def trial_start(self: Any) -> None:
        real_start(self)
        t0.append(self.t0_s)

    name, state = _name("emg"), _name("state")
    out: dict[str, Any] = {}
    rows: list[np.ndarray] = []
    stamps: list[np.ndarray] = []
    # Trial 0 and the (empty) device calibration without LSL; the run below resumes at trial
    # 1 with the state stream. The simulated server serves one link (its command sequence):
    # a fresh one for each run.
    with LoopbackRig(seed=1) as rig, pytest.raises(Stop):
        run_session(store, "P01", device=rig.url, speed=0, quick=True, trials=2, on_trial=stop)
    with LoopbackRig(seed=2) as rig, SimulatedEmgOutlet(name, duration_s=60.0, fs_hz=FS) as emg:
        emg.start()
        monkeypatch.setattr(record, "run_loop", slow_loop)
        monkeypatch.setattr(lsl_link.TrialState, "start", trial_start)
        opts = {"state_name": state, "state_wait_s": 30.0}  # no cycle before the inlet is in

        def session() -> None:
            out["res"] = run_session(
                store,
                "P01",
                device=rig.url,
                speed=0,
                quick=True,
                trials=2,
                emg=f"lsl:{name}",
                lsl_options=opts,
            )

        th = threading.Thread(target=session)
        th.start()
        found = pylsl.resolve_byprop("name", state, 1, 20.0)
        assert found, "the state stream was not found"
        inlet = pylsl.StreamInlet(found[0])  # recover=True: keep what is queued at the end
        inlet.open_stream(20.0)
        deadline = time.monotonic() + 90.0
        quiet = 0
        while time.monotonic() < deadline and quiet < 5:
            x, ts = inlet.pull_chunk(timeout=0.2)
            if ts:
                rows.append(np.asarray(x, dtype=float))
                stamps.append(np.asarray(ts, dtype=float))
            quiet = 0 if ts or th.is_alive() else quiet + 1
        th.join(60.0)
        del inlet
    res = out["res"]
    assert res.stopped is None and res.recorded == [1]
    assert len(before) == len(loop_s) == len(t0) == 1
    row = SessionStore(store).trial_table(SID).set_index("index").loc[1]
    cycles, missed = int(row["flag_cycles"]), int(row["flag_missed_deadlines"])
    late = int(row["flag_late_cycles"])
    # A 1 s trial at 1 kHz: 1000 deadlines, each a cycle unless a loaded machine skipped it
    # (a loop beside another test worker on 2 cores has run 577); at least 300, as in the
    # soak test.
    assert cycles + missed == 1000 and cycles >= 300
    x, ts = np.concatenate(rows), np.concatenate(stamps)
    # One sample per cycle, every one of them: the outlet lingers after its last push while
    # this inlet is connected, so the session's end loses none.
    assert len(ts) == cycles
    assert np.all(np.diff(ts) > 0)
    # The stamps are the cycles' own times: t0 (the loop's time 0 on the LSL clock) plus the
    # cycle's start from it. Cycle j runs at or after its deadline, j periods or more
    # (skipped deadlines only push it later), and within the loop's run.
    t_loop = ts - t0[0]
    assert np.all(t_loop >= 1e-3 * np.arange(cycles) - 1e-6)  # 1e-6: the clock's rounding
    assert t_loop[-1] <= loop_s[0] + 1e-6
    # Every gap between consecutive stamps is deadlines the loop skipped (missed) or a cycle
    # it counted late (started over 0.5 ms after its deadline). A cycle that is not late
    # starts within half a period of its deadline, so after a gap d its deadline is at most
    # ceil(d / P - 0.5) periods after the one before: ceil(d / P - 0.5) - 1 skipped. Left
    # out the `late` widest gaps (the late cycles' ones, at most), the rest are all missed
    # deadlines.
    spans = np.ceil(np.diff(t_loop) / 1e-3 - 0.5 - 1e-3).astype(int)
    skipped = np.sort(np.maximum(spans - 1, 0))
    assert skipped[: max(skipped.size - late, 0)].sum() <= missed
    # Never early: the first cycle starts after the loop was called, not SETUP_S or more
    # before, as a stamp from before the device's reset would be; and the last one within the
    # loop's run (above), not a second or more later, as one from another trial would be.
    assert before[0] <= t0[0] <= ts[0]
    q, tau = x[:, 0], x[:, 1]
    # tau is the measured interaction torque: NaN only in a cycle without a fresh sample.
    assert np.sum(~np.isfinite(tau)) <= int(row["flag_invalid_cycles"])
    assert np.isfinite(tau).mean() > 0.5
    # The 100 Hz record is on the same clock: its samples are cycles 0, 10, 20, ... of the
    # loop, so exactly every tenth published cycle, at the same time.
    rec = SessionStore(store).read_trial(SID, 1)
    assert len(rec) == -(-cycles // 10) == int(row["n_samples"])
    lsl_t = rec["lsl_time_s"].to_numpy()
    np.testing.assert_array_equal(ts[::10], lsl_t)
    np.testing.assert_allclose(lsl_t - rec["time_s"].to_numpy(), t0[0], rtol=0, atol=1e-6)
    ok = rec["valid"].to_numpy()
    np.testing.assert_allclose(q[::10][ok], rec["robot_deg"].to_numpy()[ok] / DEG_PER_RAD)
    # (the record's first row is the loop's first cycle: ts[::10] == lsl_t above)
