"""The LSL link on loopback: EMG in sample for sample, markers in order, a lost outlet.

Every stream here has a unique name and discovery is limited to this machine
(``ResolveScope = machine``, ``KnownPeers = {127.0.0.1}``), so parallel workers and other
computers never see each other's streams. Waits are bounded and generous (a loaded 2-core
machine), and each test takes about a second.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import types
import uuid
from pathlib import Path

import numpy as np
import pytest

from soie._errors import InputError
from soie.data.streams import EVENTS, decode_marker
from soie.device.lsl import (
    EmgInlet,
    StreamLost,
    configure_lsl,
    liblsl_problem,
    lsl_config_text,
    parse_emg_source,
)

PROBLEM = liblsl_problem()
needs_lsl = pytest.mark.skipif(PROBLEM is not None, reason=f"LSL unavailable: {PROBLEM}")
LOOPBACK = {"known_peers": ["127.0.0.1"], "resolve_scope": "machine"}
TIMEOUT_S = 20.0  # the most any wait here may take


def _name(kind: str) -> str:
    return f"soie-test-{kind}-{uuid.uuid4().hex[:10]}"


@pytest.fixture(autouse=True)
def _loopback() -> None:
    if PROBLEM is None:
        configure_lsl(**LOOPBACK)


def _pull_until(inlet: EmgInlet, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Pull until n samples arrived (or TIMEOUT_S passed)."""
    emg, stamps = [], []
    deadline = time.monotonic() + TIMEOUT_S
    got = 0
    while got < n and time.monotonic() < deadline:
        chunk = inlet.pull(timeout_s=0.2, max_samples=n - got)
        emg.append(chunk.emg_mV)
        stamps.append(chunk.timestamps_s)
        got += chunk.n_samples
    return np.concatenate(emg), np.concatenate(stamps)


# ------------------------------------------------------------------------- no device needed


def test_parse_emg_source() -> None:
    assert parse_emg_source("lsl:Delsys EMG") == "Delsys EMG"
    for bad in ("Delsys", "udp:x", "lsl:", "lsl: "):
        with pytest.raises(InputError, match="lsl:NAME"):
            parse_emg_source(bad)


def test_config_text_is_quiet_and_keeps_the_users_file(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("LSLAPICFG", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    assert "level = -3" in lsl_config_text()
    cfg = tmp_path / "mine.cfg"
    cfg.write_text("[lab]\nKnownPeers = {10.0.0.2}\nSessionID = labA\n[log]\nlevel = -1\n")
    monkeypatch.setenv("LSLAPICFG", str(cfg))
    text = lsl_config_text()
    assert "KnownPeers = {10.0.0.2}" in text and "SessionID = labA" in text
    assert "level = -1" in text  # a [log] section of the user's own is asked for: kept
    text = lsl_config_text(log_file=tmp_path / "lsl.log", known_peers=["10.0.0.3", "amp"])
    assert "level = -3" in text and f"file = {tmp_path / 'lsl.log'}" in text
    assert "KnownPeers = {10.0.0.3, amp}" in text
    for bad in ({"log_level": 12}, {"known_peers": ["a b"]}, {"resolve_scope": "planet"}):
        with pytest.raises(InputError):
            lsl_config_text(**bad)


def test_missing_pylsl_is_one_clear_line(monkeypatch) -> None:
    import soie.device.lsl as lsl

    monkeypatch.setitem(sys.modules, "pylsl", None)
    monkeypatch.setattr(lsl, "_STATE", {**lsl._STATE, "checked": False, "problem": None})
    problem = lsl.liblsl_problem()
    assert problem is not None and "soie[lsl]" in problem and "\n" not in problem


# ------------------------------------------------------------------------------- loopback


@needs_lsl
def test_simulated_emg_arrives_sample_for_sample() -> None:
    from soie.device.lsl_outlets import SimulatedEmgOutlet

    name = _name("emg")
    with SimulatedEmgOutlet(name, duration_s=1.5, seed=3) as outlet:
        with EmgInlet(name, ("FCR", "ECRL"), timeout_s=TIMEOUT_S) as inlet:
            assert inlet.fs_hz == 1000.0 and inlet.channels == (0, 1)
            assert outlet.wait_for_consumers(TIMEOUT_S)
            outlet.start()  # real time, 10 ms chunks
            emg, stamps = _pull_until(inlet, outlet.emg_mV.shape[0])
    assert emg.shape == (1500, 2)
    np.testing.assert_array_equal(emg, outlet.emg_mV)  # every sample, bit for bit
    assert np.all(np.diff(stamps) > 0)
    assert abs((stamps[-1] - stamps[0]) - 1.499) < 0.05  # on the 1 kHz grid, s


@needs_lsl
def test_channels_by_label_or_index() -> None:
    from soie.device.lsl_outlets import SimulatedEmgOutlet

    name = _name("emg")
    with SimulatedEmgOutlet(name, duration_s=0.5, labels=("ECRL", "FCR")) as outlet:
        with pytest.raises(InputError, match="labels: ECRL, FCR"):
            EmgInlet(name, ("FDS", "ECRL"), timeout_s=TIMEOUT_S)
        with pytest.raises(InputError, match="out of range"):
            EmgInlet(name, (0, 2), timeout_s=TIMEOUT_S)
        with EmgInlet(name, ("fcr", 0), timeout_s=TIMEOUT_S) as inlet:
            assert inlet.channels == (1, 0)
            assert outlet.wait_for_consumers(TIMEOUT_S)
            outlet.push()
            emg, _ = _pull_until(inlet, 500)
    np.testing.assert_array_equal(emg, outlet.emg_mV[:, ::-1])


@needs_lsl
def test_no_such_stream_or_not_emg() -> None:
    from soie.device.lsl_outlets import MarkerOutlet

    with pytest.raises(InputError, match="no LSL stream named"):
        EmgInlet(_name("absent"), timeout_s=0.5)
    name = _name("markers")
    with MarkerOutlet(name):
        with pytest.raises(InputError, match="type 'Markers', not EMG"):
            EmgInlet(name, timeout_s=TIMEOUT_S)


@needs_lsl
def test_a_marker_inlet_receives_every_marker_in_order() -> None:
    import pylsl

    from soie.device.lsl_outlets import MarkerOutlet

    sent_events = [
        ("session_start", {"session": "S1", "participant": "P01"}),
        ("calibration_start", {"participant": "P01"}),
        *[
            (edge, {"direction": d, "level_Nm": float(level)})
            for d in ("flexion", "extension")
            for level in (1, 2, 3, 4)
            for edge in ("hold_start", "hold_end")
        ],
        ("calibration_end", {"participant": "P01"}),
        *[
            ev
            for trial in range(4)
            for ev in (
                ("trial_start", {"trial": trial, "condition": "NS", "controller": "soie"}),
                ("trial_end", {"trial": trial, "valid": trial != 2, "reason": ""}),
            )
        ],
        ("session_end", {"session": "S1"}),
    ]
    assert {e for e, _ in sent_events} == set(EVENTS)
    name = _name("markers")
    with MarkerOutlet(name) as outlet:
        found = pylsl.resolve_byprop("name", name, 1, TIMEOUT_S)
        inlet = pylsl.StreamInlet(found[0], recover=False)
        inlet.open_stream(TIMEOUT_S)
        assert outlet.wait_for_consumers(TIMEOUT_S)
        sent = [outlet.push(event, **fields) for event, fields in sent_events]
        got: list[str] = []
        stamps: list[float] = []
        deadline = time.monotonic() + TIMEOUT_S
        while len(got) < len(sent) and time.monotonic() < deadline:
            sample, ts = inlet.pull_sample(timeout=0.2)
            if sample is not None:
                got.append(sample[0])
                stamps.append(ts)
        del inlet
    assert got == sent
    assert [decode_marker(s).event for s in got] == [e for e, _ in sent_events]
    assert np.all(np.diff(stamps) >= 0)


@needs_lsl
def test_a_marker_pushed_just_before_close_still_reaches_the_inlet(monkeypatch) -> None:
    # liblsl drops what its sending thread has not sent when the outlet is destroyed: the
    # outlet lingers (linger_s after the last push) while an inlet is connected. The inlet
    # pulls from its own thread all along, as a recorder does.
    import threading

    import pylsl

    from soie.device import lsl_outlets
    from soie.device.lsl_outlets import MarkerOutlet

    name = _name("markers")
    outlet = MarkerOutlet(name)
    found = pylsl.resolve_byprop("name", name, 1, TIMEOUT_S)
    inlet = pylsl.StreamInlet(found[0])
    inlet.open_stream(TIMEOUT_S)
    assert outlet.wait_for_consumers(TIMEOUT_S)
    got: list[str] = []

    def record(inlet: pylsl.StreamInlet) -> None:
        deadline = time.monotonic() + TIMEOUT_S
        while len(got) < 3 and time.monotonic() < deadline:
            sample, _ = inlet.pull_sample(timeout=0.2)
            if sample is not None:
                got.append(sample[0])

    recorder = threading.Thread(target=record, args=(inlet,))
    recorder.start()
    sent = [outlet.push("trial_end", trial=k, valid=True, reason="") for k in range(3)]
    outlet.close()
    closed_after = time.monotonic() - outlet._last_push
    recorder.join()
    del inlet
    assert got == sent
    # It waited for the linger since the last push (exact), and not much longer.
    assert MarkerOutlet.linger_s <= closed_after < MarkerOutlet.linger_s + 2.0
    # Without an inlet it does not wait at all, pushed or not.
    sleeps: list[float] = []
    clock = types.SimpleNamespace(monotonic=time.monotonic, sleep=sleeps.append)
    monkeypatch.setattr(lsl_outlets, "time", clock)  # this module's time only
    for pushed in (False, True):
        quiet = MarkerOutlet(_name("markers"))
        if pushed:
            quiet.push("session_end", session="S1")
        quiet.close()
    assert sleeps == []


@needs_lsl
def test_state_outlet_publishes_the_control_cycles() -> None:
    import pylsl

    from soie.device.lsl_outlets import STATE_CHANNELS, StateOutlet

    name = _name("state")
    rows = np.column_stack(
        [np.linspace(-0.1, 0.1, 50), np.linspace(-2, 2, 50), np.full(50, 0.4), np.r_[0:50] > 40]
    ).astype(float)
    with StateOutlet(name, control_period_s=0.001) as outlet:
        found = pylsl.resolve_byprop("name", name, 1, TIMEOUT_S)
        inlet = pylsl.StreamInlet(found[0], recover=False)
        info = inlet.info(TIMEOUT_S)
        assert info.get_channel_labels() == list(STATE_CHANNELS) and info.nominal_srate() == 1000
        inlet.open_stream(TIMEOUT_S)
        assert outlet.wait_for_consumers(TIMEOUT_S)
        outlet.push_chunk(rows[:49])
        outlet.push(*rows[49, :3], tripped=True)
        got: list[np.ndarray] = []
        deadline = time.monotonic() + TIMEOUT_S
        while sum(len(g) for g in got) < 50 and time.monotonic() < deadline:
            data, _ = inlet.pull_chunk(timeout=0.2)
            got.append(np.asarray(data, dtype=float).reshape(-1, 4))
        del inlet
    np.testing.assert_array_equal(np.concatenate(got), rows)


@needs_lsl
def test_closing_the_outlet_raises_at_once_and_never_yields_zeros() -> None:
    from soie.device.lsl_outlets import SimulatedEmgOutlet

    name = _name("emg")
    outlet = SimulatedEmgOutlet(name, duration_s=1.0)
    inlet = EmgInlet(name, timeout_s=TIMEOUT_S)
    assert outlet.wait_for_consumers(TIMEOUT_S)
    outlet.push(300)
    emg, _ = _pull_until(inlet, 300)
    np.testing.assert_array_equal(emg, outlet.emg_mV[:300])
    outlet.close()  # the amplifier's app quits mid-stream
    t0 = time.monotonic()
    with pytest.raises(StreamLost, match=r"was lost .* after 300 samples"):
        while time.monotonic() - t0 < TIMEOUT_S:
            assert inlet.pull(timeout_s=0.2).n_samples == 0
    with pytest.raises(StreamLost):  # it stays lost: no silent reconnection
        inlet.pull()
    assert inlet.received == 300 and inlet.lost_reason is not None


_CHILD_OUTLET = """
import sys, time
import numpy as np, pylsl
pylsl.set_config_content("[log]\\nlevel = -3\\n[lab]\\nKnownPeers = {127.0.0.1}\\n"
                         "[multicast]\\nResolveScope = machine\\n")
info = pylsl.StreamInfo(sys.argv[1], "EMG", 2, 1000.0, pylsl.cf_double64, "")
out = pylsl.StreamOutlet(info)
print("ready", flush=True)
out.wait_for_consumers(60)
k, t0 = 0, time.monotonic()
while True:  # sample k is (k + 1, -(k + 1)): never zero
    due = int((time.monotonic() - t0) * 1000) + 1
    if due > k:
        x = np.arange(k + 1, due + 1, dtype=float)
        out.push_chunk(np.column_stack([x, -x]))
        k = due
    time.sleep(0.005)
"""


@needs_lsl
def test_a_killed_outlet_process_raises_and_never_yields_zeros() -> None:
    name = _name("emg")
    child = subprocess.Popen(
        [sys.executable, "-c", _CHILD_OUTLET, name], stdout=subprocess.PIPE, text=True
    )
    try:
        assert child.stdout is not None and child.stdout.readline().strip() == "ready"
        inlet = EmgInlet(name, timeout_s=TIMEOUT_S)
        first, _ = _pull_until(inlet, 200)
        os.kill(child.pid, signal.SIGKILL)  # a crash: no goodbye on the socket
        child.wait(TIMEOUT_S)
        got = [first]
        t0 = time.monotonic()
        with pytest.raises(StreamLost):
            while time.monotonic() - t0 < TIMEOUT_S:
                got.append(inlet.pull(timeout_s=0.2).emg_mV)
        assert time.monotonic() - t0 < TIMEOUT_S
    finally:
        if child.poll() is None:
            child.kill()
            child.wait(TIMEOUT_S)
    emg = np.concatenate(got)
    k = np.arange(1, emg.shape[0] + 1, dtype=float)
    np.testing.assert_array_equal(emg, np.column_stack([k, -k]))  # consecutive, no zeros


_CHILD_QUIET = """
import sys
from soie.device.lsl import EmgInlet, StreamLost, configure_lsl
from soie.device.lsl_outlets import SimulatedEmgOutlet
kw = dict(known_peers=["127.0.0.1"], resolve_scope="machine")
if len(sys.argv) > 2:
    kw["log_file"] = sys.argv[2]
configure_lsl(**kw)
out = SimulatedEmgOutlet(sys.argv[1], duration_s=0.5)
inlet = EmgInlet(sys.argv[1], timeout_s=20)
out.wait_for_consumers(20)
out.push(100)
# the samples in before the outlet goes, none in flight when liblsl destroys it (the
# teardown crash upstream reports, sccn/liblsl#218, is with samples still referenced)
got = 0
for _ in range(100):
    got += len(inlet.pull(timeout_s=0.2).emg_mV)
    if got >= 100:
        break
out.close()
try:
    for _ in range(300):  # up to 60 s: a loaded machine notices the loss late
        inlet.pull(timeout_s=0.2)
except StreamLost as exc:
    print(json.dumps({"lost": str(exc)}))
"""


@needs_lsl
@pytest.mark.parametrize("to_file", [False, True])
def test_liblsl_writes_nothing_to_stderr(tmp_path: Path, to_file: bool) -> None:
    log = tmp_path / "lsl.log"
    args = [sys.executable, "-c", "import json\n" + textwrap.dedent(_CHILD_QUIET), _name("emg")]
    if to_file:
        args.append(str(log))
    env = {k: v for k, v in os.environ.items() if k != "LSLAPICFG"}
    for _ in range(3):
        p = subprocess.run(args, capture_output=True, text=True, timeout=120, env=env, cwd=tmp_path)
        # liblsl itself crashed this child once (SIGSEGV, liblsl 1.18.0b6): it has an
        # outlet and an inlet in one process, whose teardown upstream reports crashing
        # (sccn/liblsl#218, #220). Run again, at most twice; any other failure, or three
        # crashes, fails the test.
        if p.returncode != -signal.SIGSEGV:
            break
    assert p.returncode == 0, p.stderr
    assert p.stderr == ""  # liblsl logs "Stream transmission broke off" at ERR otherwise
    assert "was lost" in json.loads(p.stdout)["lost"]
    if to_file:
        assert log.is_file() and log.stat().st_size > 0
