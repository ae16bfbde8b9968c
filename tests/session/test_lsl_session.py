"""A session on LSL loopback: EMG in during the trials, markers out, a lost outlet."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from soie.analysis.emg import CalibrationProtocol
from soie.data.store import SessionStore
from soie.data.streams import decode_marker
from soie.device.lsl import configure_lsl, liblsl_problem

PROBLEM = liblsl_problem()
pytestmark = pytest.mark.skipif(PROBLEM is not None, reason=f"liblsl cannot load: {PROBLEM}")
SID = "human-robot-P01"
SHORT = CalibrationProtocol(levels_Nm=(1.0, 2.0), hold_s=1.0, rest_s=0.2)  # 5.0 s
FS = 1000.0


@pytest.fixture(autouse=True)
def _loopback() -> None:
    configure_lsl(known_peers=["127.0.0.1"], resolve_scope="machine")


def _name(kind: str) -> str:
    return f"soie-test-{kind}-{uuid.uuid4().hex[:10]}"


def _run(store: Path, emg: str, **kw: Any) -> Any:
    from soie.session import run_session

    opts = {"calibration": SHORT} | kw.pop("lsl_options", {})
    return run_session(
        store, "P01", speed=0, quick=True, trials=2, emg=f"lsl:{emg}", lsl_options=opts, **kw
    )


def test_the_stored_emg_is_what_was_sent_and_every_marker_arrives(
    tmp_path: Path, monkeypatch: Any
) -> None:
    import pylsl

    import soie.session.lsl_link as lsl_link
    from soie.device.lsl_outlets import SimulatedEmgOutlet

    name, markers = _name("emg"), _name("markers")
    got: list[str] = []
    out: dict[str, Any] = {}
    # Each window waits until a sample stamped at or after its end has arrived (the sample
    # before it then has too): up to 5 s here rather than the session's 0.5 s, so that a
    # loaded machine's late EMG is waited for and every window is whole.
    monkeypatch.setattr(lsl_link, "_SETTLE_S", 5.0)
    windows: list[tuple[float, float]] = []  # (start, stop) of each EMG window, LSL clock
    real_window = lsl_link.LslSession.emg_window

    def emg_window(self: Any, start_s: float, stop_s: float) -> Any:
        windows.append((start_s, stop_s))
        return real_window(self, start_s, stop_s)

    monkeypatch.setattr(lsl_link.LslSession, "emg_window", emg_window)
    with SimulatedEmgOutlet(name, duration_s=30.0, fs_hz=FS) as outlet:
        outlet.start()

        def session() -> None:
            out["res"] = _run(
                tmp_path / "s",
                name,
                lsl_options={"marker_name": markers, "wait_s": 20.0, "state_name": _name("st")},
            )

        th = threading.Thread(target=session)
        th.start()
        found = pylsl.resolve_byprop("name", markers, 1, 20.0)
        inlet = pylsl.StreamInlet(found[0], recover=False)
        inlet.open_stream(20.0)
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:
            sample, _ = inlet.pull_sample(timeout=0.2)
            if sample is not None:
                got.append(sample[0])
                if decode_marker(sample[0]).event == "session_end":
                    break
        th.join(60.0)
        del inlet
        t0 = outlet._t0  # the outlet's first stamp, to index what it sent
        sent = outlet.emg_mV.copy()
    res = out["res"]
    assert res.stopped is None and res.recorded == [0, 1]
    events = [decode_marker(m) for m in got]
    assert [e.event for e in events] == [
        "session_start",
        "calibration_start",
        *[e for _ in range(4) for e in ("hold_start", "hold_end")],
        "calibration_end",
        "trial_start",
        "trial_end",
        "trial_start",
        "trial_end",
        "session_end",
    ]
    assert events[0].fields == {"session": SID, "participant": "P01"}
    assert [e.fields["trial"] for e in events if e.event == "trial_start"] == [0, 1]
    st = SessionStore(tmp_path / "s")
    assert t0 is not None
    holds = [e.fields for e in events if e.event == "hold_start"]
    assert [(h["direction"], h["level_Nm"]) for h in holds] == [
        ("flexion", 1.0),
        ("flexion", 2.0),
        ("extension", 1.0),
        ("extension", 2.0),
    ]
    cal = st.calibration(SID)
    assert cal is not None and set(cal["quality"]) == {"flexor", "extensor"}
    data = st.read_calibration_data(SID, 1)
    k = np.rint((data["lsl_time_s"].to_numpy() - t0) * FS).astype(int)
    assert len(data) > 4.5 * FS and np.array_equal(np.diff(k), np.ones(k.size - 1, dtype=int))
    np.testing.assert_array_equal(data[["emg_flexor_mV", "emg_extensor_mV"]], sent[k])
    assert len(windows) == 3  # the calibration's, then one per trial
    for i in range(2):
        start, stop = windows[1 + i]
        emg = st.read_trial_emg(SID, i)
        assert emg is not None
        ts = emg["lsl_time_s"].to_numpy()
        assert np.all(np.diff(ts) > 0)
        k = np.rint((ts - t0) * FS).astype(int)
        assert np.array_equal(np.diff(k), np.ones(k.size - 1, dtype=int))  # none skipped
        np.testing.assert_array_equal(emg[["emg_flexor_mV", "emg_extensor_mV"]], sent[k])
        # Exactly the trial's samples: those stamped in its window, a 1 s trial at 1 kHz
        # (one more or less where the clock offset's estimate moved across its ends).
        duration = float(st.planned(SID)[i]["duration_s"])
        assert stop - start == pytest.approx(duration, abs=1e-6)
        assert start <= ts[0] and ts[-1] < stop
        assert abs(len(emg) - round(duration * FS)) <= 1
        samples = st.read_trial(SID, i)
        lsl_t = samples["lsl_time_s"].to_numpy()
        assert np.all(np.diff(lsl_t) > 0)
        # The trial's samples count from its window's start, the trial's time 0.
        t_s = samples["time_s"].to_numpy()
        np.testing.assert_allclose(lsl_t - t_s, start, rtol=0, atol=1e-6)
    table = st.trial_table(SID)
    assert table["flag_valid"].all()


def test_a_lost_emg_outlet_marks_the_trial_invalid_and_stops(
    tmp_path: Path, monkeypatch: Any
) -> None:
    import soie.session.lsl_link as lsl_link
    from soie.device.lsl_outlets import SimulatedEmgOutlet

    name = _name("emg")
    outlet = SimulatedEmgOutlet(name, duration_s=30.0, fs_hz=FS)
    outlet.start()
    killed: list[float] = []  # the time 0 of the trial in which the outlet was closed, LSL clock
    flushed_trials: list[float] = []  # time 0 of each trial whose pushes passed 0.7 s
    real_flush = lsl_link.TrialState.flush

    def flush(self: Any, until_s: float = math.inf) -> int:
        # A trial pushes its state as the cycles' times come (every 10 ms or so): the first
        # push 0.2 s or more into the first trial kills the EMG outlet, mid-trial by the
        # session's own clock, leaving the trial's last 0.3 s or more to see the loss.
        if not killed and not flushed_trials and self.t0_s + 0.2 <= until_s < self.t0_s + 0.7:
            outlet.close()
            killed.append(self.t0_s)
        if until_s >= self.t0_s + 0.7 and self.t0_s not in flushed_trials:
            flushed_trials.append(self.t0_s)  # past the kill's window: no later trial kills
        return real_flush(self, until_s)

    monkeypatch.setattr(lsl_link.TrialState, "flush", flush)
    try:
        res = _run(tmp_path / "s", name)
    finally:
        outlet.close()
    assert len(killed) == 1, "the first trial pushed no state from 0.2 s to 0.7 s into it"
    assert res.stopped is not None and "lost" in res.stopped
    assert res.recorded == [0]
    st = SessionStore(tmp_path / "s")
    row = st.trial_table(SID).iloc[0]
    assert not row["flag_valid"] and row["flag_invalid_reason"] == res.stopped
    emg = st.read_trial_emg(SID, 0)
    assert emg is not None  # the EMG it did receive, and only that:
    ts = emg["lsl_time_s"].to_numpy()
    assert np.all(ts >= killed[0])  # the trial's ...
    x = emg[["emg_flexor_mV", "emg_extensor_mV"]].to_numpy()
    assert not np.any(np.all(x == 0, axis=1))  # never zeros
    # ... samples the outlet sent before it was closed, none skipped, none made up; the
    # trial's EMG ends with the outlet, 0.7 s into it at the latest.
    assert outlet._t0 is not None
    k = np.rint((ts - outlet._t0) * FS).astype(int)
    assert np.array_equal(np.diff(k), np.ones(k.size - 1, dtype=int))
    assert np.all(k < outlet.sent)
    np.testing.assert_array_equal(x, outlet.emg_mV[k])
    assert len(emg) < 0.9 * FS


def test_the_state_stream_is_live_with_a_sample_per_control_cycle(tmp_path: Path) -> None:
    import pylsl

    from soie.device.lsl_outlets import STATE_CHANNELS, SimulatedEmgOutlet
    from soie.model import DEG_PER_RAD

    name, state = _name("emg"), _name("state")
    out: dict[str, Any] = {}
    rows: list[np.ndarray] = []
    stamps: list[np.ndarray] = []
    pulled: list[np.ndarray] = []  # when each sample was pulled here, LSL clock, s
    with SimulatedEmgOutlet(name, duration_s=30.0, fs_hz=FS) as outlet:
        outlet.start()
        th = threading.Thread(
            target=lambda: out.update(
                # The first trial waits for this inlet (bounded), not on the calibration's 5 s.
                res=_run(
                    tmp_path / "s", name, lsl_options={"state_name": state, "state_wait_s": 30.0}
                )
            )
        )
        th.start()
        found = pylsl.resolve_byprop("name", state, 1, 20.0)
        assert found, "the state stream was not found"
        # recover=True: the session's end must not drop samples still queued here.
        inlet = pylsl.StreamInlet(found[0])
        inlet.open_stream(20.0)  # long before the first trial: the calibration lasts 5 s
        labels = inlet.info(20.0).get_channel_labels()
        deadline = time.monotonic() + 90.0
        quiet = 0
        while time.monotonic() < deadline and quiet < 5:
            x, ts = inlet.pull_chunk(timeout=0.2)
            now = pylsl.local_clock()
            if ts:
                rows.append(np.asarray(x, dtype=float))
                stamps.append(np.asarray(ts, dtype=float))
                pulled.append(np.full(len(ts), now))
            quiet = 0 if ts or th.is_alive() else quiet + 1
        th.join(60.0)
        del inlet
    res = out["res"]
    assert res.stopped is None and res.recorded == [0, 1]
    assert labels == list(STATE_CHANNELS)
    x, ts, at = np.concatenate(rows), np.concatenate(stamps), np.concatenate(pulled)
    # Two 1 s trials at 1 kHz: 2000 cycles, every one of them (the outlet lingers after its
    # last push while this inlet is connected, so the session's end loses none).
    assert len(ts) == 2000
    assert np.all(np.diff(ts) > 0)
    assert np.median(np.diff(ts)) == pytest.approx(0.001, abs=1e-6)
    assert np.all(np.isfinite(x[:, 1]))  # tau: the measured interaction torque, never NaN
    assert set(np.unique(x[:, 3])) == {0.0}  # no watchdog trip in a simulated trial
    assert np.all(at - ts > -0.02)  # never sent before its cycle's time: live
    st = SessionStore(tmp_path / "s")
    for i in range(2):
        spec = st.planned(SID)[i]
        n = round(float(spec["duration_s"]) / 0.001)  # the trial's cycles
        cyc = slice(i * n, (i + 1) * n)
        rec = st.read_trial(SID, i)
        # The 100 Hz record is every tenth published cycle, stamped the same.
        assert len(rec) == n // 10
        np.testing.assert_array_equal(ts[cyc][::10], rec["lsl_time_s"].to_numpy())
        got = x[cyc][::10]
        np.testing.assert_allclose(got[:, 0], rec["robot_deg"] / DEG_PER_RAD, rtol=1e-12)
        np.testing.assert_allclose(got[:, 1], rec["interaction_torque_Nm"], rtol=1e-12)
        assert np.all(x[cyc, 2] == spec["robot_stiffness_Nm_per_rad"] / DEG_PER_RAD)
        # ... and while the trial runs: most of its cycles were pulled here before its last
        # cycle's time, which none pushed only after the trial could be (nor more than the
        # few whose times have come while the simulation computes the trial).
        assert np.mean(at[cyc] < ts[cyc][-1]) > 0.5


def test_recalibrate_records_the_holds_from_the_emg_stream(tmp_path: Path) -> None:
    import pylsl

    from soie.device.lsl_outlets import SimulatedEmgOutlet
    from soie.session import recalibrate_session, run_session

    store = tmp_path / "s"
    run_session(store, "P01", speed=0, quick=True, trials=2)  # v1: the simulated one
    name, markers = _name("emg"), _name("markers")
    got: list[str] = []
    out: dict[str, Any] = {}
    with SimulatedEmgOutlet(name, duration_s=30.0, fs_hz=FS) as outlet:
        outlet.start()
        opts = {"calibration": SHORT, "marker_name": markers, "wait_s": 20.0}
        th = threading.Thread(
            target=lambda: out.update(
                d=recalibrate_session(
                    store, "P01", emg=f"lsl:{name}", emg_channels=("FCR", "ECRL"), lsl_options=opts
                )
            )
        )
        th.start()
        found = pylsl.resolve_byprop("name", markers, 1, 20.0)
        assert found, "the marker stream was not found"
        inlet = pylsl.StreamInlet(found[0])
        inlet.open_stream(20.0)
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and (th.is_alive() or len(got) < 10):
            sample, _ = inlet.pull_sample(timeout=0.2)
            if sample is not None:
                got.append(sample[0])
                if decode_marker(sample[0]).event == "calibration_end":
                    break
        th.join(60.0)
        del inlet
        t0 = outlet._t0
        sent = outlet.emg_mV.copy()
    d = out["d"]
    assert d["version"] == 2 and d["versions"] == [1, 2]
    assert [decode_marker(m).event for m in got] == [
        "calibration_start",
        *[e for _ in range(4) for e in ("hold_start", "hold_end")],
        "calibration_end",
    ]
    assert set(d["quality"]) == {"flexor", "extensor"}
    st = SessionStore(store)
    data = st.read_calibration_data(SID, 2)
    assert t0 is not None and len(data) > 4.5 * FS  # the 5 s protocol at 1 kHz
    k = np.rint((data["lsl_time_s"].to_numpy() - t0) * FS).astype(int)
    np.testing.assert_array_equal(data[["emg_flexor_mV", "emg_extensor_mV"]], sent[k])
    assert np.isfinite(d["fit"]["flexor"]["a"]) and np.isfinite(d["fit"]["extensor"]["a"])


def _soie(args: list[str], cwd: Path) -> Any:
    """``python -m soie ARGS`` in a subprocess, this test's code, LSL on loopback only."""
    cfg = cwd / "lsl_api.cfg"  # the child's liblsl: this machine only, no multicast needed
    cfg.write_text("[lab]\nKnownPeers = {127.0.0.1}\n\n[multicast]\nResolveScope = machine\n")
    src = str(Path(__file__).resolve().parents[2] / "src")
    env = dict(os.environ, LSLAPICFG=str(cfg), MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join([src, *filter(None, [env.get("PYTHONPATH")])])
    return subprocess.run(
        [sys.executable, "-m", "soie", *args],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        cwd=cwd,
    )


def test_session_run_emg_lsl_on_the_command_line(tmp_path: Path) -> None:
    from soie.device.lsl_outlets import SimulatedEmgOutlet
    from soie.session import run_session

    store = tmp_path / "s"

    class Stop(Exception):
        pass

    def stop(spec: Any, outcome: Any) -> None:
        raise Stop

    # Trial 0 and the calibration in this process (the paper's holds would take 61 s on
    # LSL); the command resumes at trial 1, whose EMG it reads from the stream.
    with pytest.raises(Stop):
        run_session(store, "P01", speed=0, quick=True, trials=2, on_trial=stop)
    name = _name("emg")
    with SimulatedEmgOutlet(name, duration_s=60.0, fs_hz=FS) as outlet:
        outlet.start()
        p = _soie(
            [
                *("session", "run", "--store", str(store), "--participant", "P01"),
                *("--quick", "--trials", "2", "--speed", "0", "--json"),
                *("--emg", f"lsl:{name}", "--emg-channels", "FCR,ECRL"),
            ],
            tmp_path,
        )
    assert p.returncode == 0, p.stderr
    # Nothing at all: the child's lsl_api.cfg has no [log], so soie sets liblsl's level to
    # -3 (fatal only), which prints none of liblsl's INFO lines (at level 0 it prints two).
    assert p.stderr == ""
    d = json.loads(p.stdout)
    assert d["recorded_now"] == 1 and d["calibration_reused"] and d["stopped"] is None
    st = SessionStore(store)
    assert st.read_trial_emg(SID, 0) is None  # recorded without --emg
    emg = st.read_trial_emg(SID, 1)
    # Most of the 1 s trial: the session waits up to 0.5 s for the EMG stamped before the
    # trial's end (the window stops at the first sample at or after it).
    assert emg is not None and len(emg) > 0.8 * FS
    assert np.all(np.isfinite(emg[["emg_flexor_mV", "emg_extensor_mV"]].to_numpy()))
    # The trial's EMG: from the first sample at or after its time 0 (that of its samples),
    # each 1 ms after the one before, none skipped, up to the last that had come when the
    # trial ended, before its end (the session waits up to 0.5 s for late EMG;
    # test_the_stored_emg_is_what_was_sent_... waits for all of it).
    ts = emg["lsl_time_s"].to_numpy()
    samples = st.read_trial(SID, 1)
    t0 = float(samples["lsl_time_s"].iloc[0] - samples["time_s"].iloc[0])
    stop = t0 + float(st.planned(SID)[1]["duration_s"])
    assert t0 - 1e-6 <= ts[0] < t0 + 1.5 / FS and ts[-1] < stop + 1e-6
    assert np.array_equal(np.rint(np.diff(ts) * FS), np.ones(ts.size - 1))
    row = st.trial_table(SID).set_index("index").loc[1]
    assert int(row["flag_emg_samples"]) == len(emg) and bool(row["flag_valid"])


@pytest.mark.parametrize("action", ["run", "recalibrate"])
def test_a_bad_emg_source_is_one_line_and_exit_2(tmp_path: Path, action: str) -> None:
    p = _soie(
        ["session", action, "--store", str(tmp_path / "s"), "--participant", "P01", "--emg", "foo"],
        tmp_path,
    )
    assert p.returncode == 2 and p.stdout == ""
    assert p.stderr.count("\n") == 1 and "foo" in p.stderr and "lsl:NAME" in p.stderr
