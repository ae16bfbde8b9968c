"""The console's stream health: a lost EMG stream shows within a second."""

from __future__ import annotations

import itertools
import sys
import threading
import time
import types
import uuid
from pathlib import Path
from typing import Any

import pytest
from starlette.testclient import TestClient

from soie.console.app import make_app
from soie.console.streams import CONNECT_S, LOST_S, RATE_WINDOW_S, LslWatch
from soie.console.watch import SessionWatch
from soie.data.store import SessionStore
from soie.device.lsl import configure_lsl, liblsl_problem

PROBLEM = liblsl_problem()
needs_liblsl = pytest.mark.skipif(PROBLEM is not None, reason=f"liblsl cannot load: {PROBLEM}")
FS = 500.0
TOKEN = "tok"


def _emg_row(client: TestClient) -> dict[str, Any]:
    rows = client.get("/api/state", params={"token": TOKEN}).json()["streams"]
    return next(r for r in rows if r["stream"] == "emg")


def _check_rule(row: dict[str, Any]) -> None:
    # lost is the age of the newest sample, nothing else: LOST_S or more is lost, less present
    assert row["status"] == ("lost" if row["age_s"] >= LOST_S else "present"), row


def test_the_rate_and_the_missing_count_go_by_the_samples_own_stamps() -> None:
    # Without a stream: the watch is fed chunks as its inlet would give them, on a clock set
    # by hand. Sample k is stamped t0 + k / FS; the window holds RATE_WINDOW_S * FS of them.
    watch = LslWatch(f"soie-test-no-such-stream-{uuid.uuid4().hex[:10]}")
    watch.close()  # its thread gone, nothing else feeds it
    watch.available, watch.found, watch.nominal_hz = True, True, FS
    now = [0.0]
    watch._clock = lambda: now[0]
    t0 = 100.0
    per_window = round(RATE_WINDOW_S * FS)

    def feed(k0: int, k1: int) -> None:  # samples k0 .. k1 - 1 in one chunk
        watch._take([[1.0, 1.0]] * (k1 - k0), [t0 + k / FS for k in range(k0, k1)])

    # Chunks of 10 ms for 3 s, then one of 310 ms (a reader that stalled), then 10 ms ones
    # for 2.7 s more: the rate stays the samples stamped within the window (the stalled
    # chunk's early samples leave it one by one), however the chunks came.
    edges = list(range(0, 1500, 5)) + list(range(1650, 3001, 5))
    for k0, k1 in itertools.pairwise(edges):
        feed(k0, k1)
        now[0] = t0 + (k1 - 1) / FS + 0.3  # read 0.3 s late: present, nothing missing
        h = watch.health()
        assert h["status"] == "present" and h["age_s"] == pytest.approx(0.3)
        assert h["missing"] == 0 and h["received"] == k1
        assert abs(h["rate_hz"] * RATE_WINDOW_S - min(k1, per_window)) <= 1, (k1, h)
    # samples that never come are missing: a gap of 50 ...
    feed(3050, 3100)
    now[0] = t0 + 3099 / FS
    h = watch.health()
    assert h["status"] == "present" and h["missing"] == 50 and h["received"] == 3050
    assert abs(h["rate_hz"] * RATE_WINDOW_S - (per_window - 50)) <= 1
    # ... and, once the stream is lost, those due since the newest one, by its age
    now[0] = t0 + 3099 / FS + 0.8
    h = watch.health()
    assert h["status"] == "lost" and h["age_s"] == pytest.approx(0.8) and h["rate_hz"] == 0
    assert h["missing"] == 50 + round(0.8 * FS)


def test_a_stream_gone_between_its_resolve_and_its_connection_is_looked_for_again(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # liblsl's own behaviour, staged without a stream: the resolver still lists an outlet
    # that has just closed, and the new inlet's info() raises pylsl's LostError, or its
    # TimeoutError (a stream with a source id, recover=True). The watch must look again
    # (its thread had died there, and the console never saw the stream come back).
    if PROBLEM is None:  # what the watch catches: pylsl's errors are RuntimeErrors
        import pylsl.util

        assert issubclass(pylsl.util.LostError, RuntimeError)
        assert issubclass(pylsl.util.TimeoutError, RuntimeError)

    class LostError(RuntimeError):
        pass

    class LslTimeoutError(RuntimeError):  # pylsl.util.TimeoutError
        pass

    errors = [LostError("the stream has been lost."), LslTimeoutError("the operation failed")]
    tries: list[float] = []

    class Info:
        def nominal_srate(self) -> float:
            return FS

    class Inlet:  # pylsl.StreamInlet's signatures and defaults
        def __init__(
            self,
            info: object,
            max_buflen: int = 360,
            max_chunklen: int = 0,
            recover: bool = True,
            processing_flags: int = 0,
            as_numpy: bool = False,
        ) -> None:
            self.sent = False

        def info(self, timeout: float = 32000000.0) -> Info:
            tries.append(timeout)
            if len(tries) <= len(errors):
                raise errors[len(tries) - 1]
            return Info()

        def time_correction(self, timeout: float = 32000000.0) -> float:
            return 0.0

        def pull_chunk(
            self,
            timeout: float = 0.0,
            max_samples: int = 1024,
            dest_obj: object = None,
            min_samples: int | None = None,
            as_numpy: bool | None = None,
        ) -> tuple[list[list[float]], list[float]]:
            if self.sent:
                time.sleep(timeout)
                return [], []
            self.sent = True
            return [[1.0, 2.0]], [time.monotonic()]

    fake = types.SimpleNamespace(
        local_clock=time.monotonic,
        resolve_byprop=lambda prop, value, minimum=1, timeout=32000000.0: [object()],
        StreamInlet=Inlet,
    )
    monkeypatch.setitem(sys.modules, "pylsl", fake)
    watch = LslWatch("soie-test-staged")
    try:
        end = time.monotonic() + 10.0
        while watch.health()["received"] < 1:
            assert watch._thread.is_alive(), "the watch's thread ended at the lost stream"
            assert time.monotonic() < end
            time.sleep(0.01)
        assert len(tries) == 3 and watch.found and watch.nominal_hz == FS
        assert set(tries) == {CONNECT_S}  # never the default: forever
    finally:
        watch.close()


@needs_liblsl
def test_a_lost_emg_stream_shows_within_a_second(tmp_path: Path) -> None:
    from soie.device.lsl_outlets import SimulatedEmgOutlet

    configure_lsl(known_peers=["127.0.0.1"], resolve_scope="machine")
    name = f"soie-test-console-emg-{uuid.uuid4().hex[:10]}"
    st = SessionStore(tmp_path)
    sid = "s1"
    st.open_session(sid, protocol="t", participant="P01", seed=0, planned=[{"index": 0}])
    done = threading.Event()

    def beat() -> None:  # a running session's liveness record, with its EMG stream
        while not done.wait(0.2):
            st.beat(sid, state="running", streams={"emg": f"lsl:{name}"})

    st.beat(sid, state="running", streams={"emg": f"lsl:{name}"})
    beater = threading.Thread(target=beat, daemon=True)
    beater.start()
    outlet = SimulatedEmgOutlet(name, duration_s=60.0, fs_hz=FS)
    outlet.start()
    watch = SessionWatch(st)
    try:
        with TestClient(make_app(watch, TOKEN)) as client:
            # A full rate window and more received (the outlet sends every sample, so the
            # count is the time the stream has run), and a row read while it is present.
            end = time.monotonic() + 30
            while True:
                row = _emg_row(client)
                if row["status"] == "present" and row["received"] > (RATE_WINDOW_S + 0.5) * FS:
                    break
                assert time.monotonic() < end, row
                time.sleep(0.05)
            _check_rule(row)
            assert row["name"] == name and row["nominal_hz"] == FS
            # the rate counts the samples stamped within the last 2 s, whenever the reader
            # got them: all of them come, so it is the nominal 500 Hz (a sample either way at
            # the window's edges), and nothing is missing
            assert abs(row["rate_hz"] * RATE_WINDOW_S - RATE_WINDOW_S * FS) <= 2, row
            assert row["missing"] == 0, row
            outlet.close()
            # The stream shows lost by the age of its newest sample: LOST_S (under a second)
            # without one. Every row read meanwhile keeps to that rule; the wall time of the
            # test's own reads is no measure of it, so 5 s is only the cap.
            assert LOST_S < 1.0
            end = time.monotonic() + 5.0
            while (row := _emg_row(client))["status"] != "lost":
                _check_rule(row)
                assert time.monotonic() < end, row
                time.sleep(0.02)
            _check_rule(row)
            # a lost stream's missing samples are those due since its newest one
            assert abs(row["missing"] - row["age_s"] * FS) <= 2, row
            assert row["rate_hz"] == 0
            end = time.monotonic() + 5.0
            while True:
                log = client.get("/api/state", params={"token": TOKEN}).json()["log"]
                if any("EMG" in e["text"] and "lost" in e["text"] for e in log):
                    break
                assert time.monotonic() < end, log
                time.sleep(0.05)
            # envelopes came with the samples while it streamed
            msg = watch.samples_since(float("-inf"))
            assert len(msg["emg"]["t"]) > 10 and max(msg["emg"]["flexor"]) > 0
    finally:
        done.set()
        watch.close()
        outlet.close()
