"""The console's stream health: a lost EMG stream shows within a second."""

from __future__ import annotations

import threading
import time
import uuid
from pathlib import Path
from typing import Any

import pytest
from starlette.testclient import TestClient

from soie.console.app import make_app
from soie.console.streams import LOST_S
from soie.console.watch import SessionWatch
from soie.data.store import SessionStore
from soie.device.lsl import configure_lsl, liblsl_problem

PROBLEM = liblsl_problem()
pytestmark = pytest.mark.skipif(PROBLEM is not None, reason=f"liblsl cannot load: {PROBLEM}")
FS = 500.0
TOKEN = "tok"


def _emg_row(client: TestClient) -> dict[str, Any]:
    rows = client.get("/api/state", params={"token": TOKEN}).json()["streams"]
    return next(r for r in rows if r["stream"] == "emg")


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
            end = time.monotonic() + 30
            while _emg_row(client)["status"] != "present" or _emg_row(client)["rate_hz"] < 1:
                assert time.monotonic() < end, _emg_row(client)
                time.sleep(0.05)
            time.sleep(2.5)  # a full rate window
            row = _emg_row(client)
            assert row["name"] == name and row["nominal_hz"] == FS
            # the rate over the last 2 s against the nominal 500 Hz: chunks of 10 ms come
            # in, so within a chunk or two of it (10 %)
            assert row["rate_hz"] == pytest.approx(FS, rel=0.1)
            assert row["age_s"] < LOST_S and row["missing"] <= 0.1 * row["received"]
            outlet.close()
            lost_at = time.monotonic()
            while _emg_row(client)["status"] != "lost":
                assert time.monotonic() - lost_at < 1.0, "a lost EMG stream shows within 1 s"
                time.sleep(0.02)
            assert time.monotonic() - lost_at < 1.0
            time.sleep(0.4)
            log = client.get("/api/state", params={"token": TOKEN}).json()["log"]
            assert any("EMG" in entry["text"] and "lost" in entry["text"] for entry in log)
            # envelopes came with the samples while it streamed
            msg = watch.samples_since(float("-inf"))
            assert len(msg["emg"]["t"]) > 10 and max(msg["emg"]["flexor"]) > 0
    finally:
        done.set()
        watch.close()
        outlet.close()
