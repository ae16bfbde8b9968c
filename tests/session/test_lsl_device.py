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

    def slow_loop(*args: Any, **kw: Any) -> Any:
        time.sleep(SETUP_S)  # a slower device reset: the loop starts later still
        before.append(pylsl.local_clock())
        return real_loop(*args, **kw)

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
    assert len(before) == 1
    row = SessionStore(store).trial_table(SID).set_index("index").loc[1]
    cycles, missed = int(row["flag_cycles"]), int(row["flag_missed_deadlines"])
    # A 1 s trial at 1 kHz: 1000 deadlines, each a cycle unless a loaded machine skipped it.
    assert cycles + missed == 1000 and cycles >= 800
    x, ts = np.concatenate(rows), np.concatenate(stamps)
    # One sample per cycle; at most 2 % lost when the session closes its outlet.
    assert 0.98 * cycles <= len(ts) <= cycles
    assert np.all(np.diff(ts) > 0)
    assert 0.9 < ts[-1] - ts[0] < 1.05  # the trial's second, in the cycles' own times
    # Never early: the first cycle starts after the loop was called (3 ms for the clocks),
    # not SETUP_S or more before, as a stamp from before the device's reset would be.
    assert ts[0] >= before[0] - 0.003
    # ... and not long after: under a second, the trial's own length (gc.collect and the
    # device's reset on a loaded machine have taken 0.54 s; a stamp from another trial or
    # from the end of this one would be a second or more late).
    assert ts[0] < before[0] + 1.0
    tau = x[:, 1]
    # tau is the measured interaction torque: NaN only in a cycle without a fresh sample.
    assert np.sum(~np.isfinite(tau)) <= int(row["flag_invalid_cycles"])
    assert np.isfinite(tau).mean() > 0.5
    # The 100 Hz record is on the same clock: each recorded sample is a published cycle.
    rec = SessionStore(store).read_trial(SID, 1)
    lsl_t = rec["lsl_time_s"].to_numpy()
    k = np.clip(np.searchsorted(ts, lsl_t - 1e-7), 0, len(ts) - 1)
    same = np.abs(ts[k] - lsl_t) < 1e-6
    assert same.mean() > 0.95
    ok = same & rec["valid"].to_numpy()
    np.testing.assert_allclose(x[k[ok], 0], rec["robot_deg"].to_numpy()[ok] / DEG_PER_RAD)
    assert rec["time_s"].iloc[0] < 0.002  # the first recorded cycle is the loop's first
