"""The console's web application without a browser (Starlette's TestClient)."""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import pytest
from starlette.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from soie.console.app import make_app
from soie.console.serve import check_host, console_url
from soie.console.watch import SessionWatch
from soie.data.control import console_id
from soie.data.live import LiveReader
from soie.data.store import SessionStore
from soie.session import run_session

TOKEN = "t0k3n-for-the-tests"
SID = "human-robot-P03"
STATE_KEYS = {
    "session_id",
    "participant",
    "phase",
    "trial_index",
    "trials_total",
    "block",
    "controller",
    "condition",
    "countdown_s",
    "store",
    "streams",
}


def _wait(cond: Any, timeout_s: float = 30.0) -> None:
    end = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < end, "timed out"
        time.sleep(0.02)


@pytest.fixture()
def idle(tmp_path: Path) -> Any:
    """A console on a store with no session running."""
    watch = SessionWatch(SessionStore(tmp_path), lsl=False)
    with TestClient(make_app(watch, TOKEN)) as client:
        yield client
    watch.close()


def test_the_token_is_required_everywhere(idle: TestClient) -> None:
    for path in ("/", "/api/state", "/nope", "/static/../../etc/passwd", "/api/control"):
        assert idle.get(path).status_code == 403, path
        assert idle.get(path, params={"token": "wrong"}).status_code == 403, path
    r = idle.post("/api/control", json={"action": "pause", "note": ""})
    assert r.status_code == 403
    with pytest.raises(WebSocketDisconnect):
        with idle.websocket_connect("/ws") as ws:
            ws.receive_json()
    with pytest.raises(WebSocketDisconnect):
        with idle.websocket_connect("/ws?token=wrong") as ws:
            ws.receive_json()
    page = idle.get("/", params={"token": TOKEN})
    assert page.status_code == 200 and "<canvas" in page.text
    # one page: its script and style are inlined, nothing comes from elsewhere
    assert "/*SCRIPT*/" not in page.text and "http://" not in page.text
    assert "https://" not in page.text and "<script src" not in page.text
    hdr = idle.get("/api/state", headers={"X-Soie-Token": TOKEN})
    assert hdr.status_code == 200 and STATE_KEYS <= set(hdr.json())


@pytest.mark.parametrize(
    "path", ["/nope", "/static/console.js", "/../store.sqlite", "/%2e%2e/store.sqlite", "/api"]
)
def test_a_path_outside_the_console_is_refused(idle: TestClient, path: str) -> None:
    assert idle.get(path, params={"token": TOKEN}).status_code == 404


def test_malformed_messages_get_an_error(idle: TestClient, caplog: Any) -> None:
    tok = {"token": TOKEN}
    deep = b"[" * 100_000 + b"]" * 100_000  # deeper than the JSON parser's recursion
    for body in (
        b"not json",
        b"[1, 2]",
        b'{"action": "explode"}',
        b'{"action": "pause", "x": 1}',
        deep,
    ):
        r = idle.post("/api/control", params=tok, content=body)
        assert r.status_code == 400 and r.json()["ok"] is False, body[:20]
    with idle.websocket_connect(f"/ws?token={TOKEN}") as ws:
        for text in (
            "{oops",
            '"a string"',
            '{"type": "dance"}',
            '{"type": "control"}',
            deep.decode(),
            b"\x00binary",
        ):
            if isinstance(text, bytes):
                ws.send_bytes(text)  # a binary frame is malformed too
            else:
                ws.send_text(text)
            while (m := ws.receive_json())["type"] in ("samples", "state"):
                pass
            assert m["type"] == "error" and m["message"], text[:20]
        ws.send_text('{"type": "control", "action": "pause", "note": ""}')
        while (m := ws.receive_json())["type"] in ("samples", "state"):
            pass
        assert m["type"] == "control" and m["status"] == 409 and m["ok"] is False
        ws.send_text('{"type": "ping"}')
        while (m := ws.receive_json())["type"] in ("samples", "state"):
            pass
        assert m["type"] == "pong"  # the console is still there
    assert any("malformed" in r.message for r in caplog.records)
    # nothing runs: a well-formed control is refused
    r = idle.post("/api/control", params=tok, json={"action": "pause", "note": ""})
    assert r.status_code == 409 and "no session" in r.json()["message"]


def test_pause_resume_and_abort_through_the_console(tmp_path: Path) -> None:
    res: dict[str, Any] = {}

    def go() -> None:
        res["run"] = run_session(tmp_path, "P03", speed=20, quick=True, seed=3, trials=10)

    t = threading.Thread(target=go, daemon=True)
    t.start()
    st = SessionStore(tmp_path)
    watch = SessionWatch(st, lsl=False)
    tok = {"token": TOKEN}
    try:
        with TestClient(make_app(watch, TOKEN)) as client:
            _wait(lambda: client.get("/api/state", params=tok).json()["alive"])
            s = client.get("/api/state", params=tok).json()
            assert STATE_KEYS <= set(s) and s["session_id"] == SID and s["trials_total"] == 10
            assert s["valid_actions"] == ["pause", "abort", "invalidate"]
            # a control given in the wrong state is refused, and nothing is sent
            r = client.post("/api/control", params=tok, json={"action": "resume", "note": ""})
            assert r.status_code == 409 and "running" in r.json()["message"]
            _wait(lambda: len(st.completed(SID)) >= 1)
            r = client.post("/api/control", params=tok, json={"action": "pause", "note": "n"})
            assert r.status_code == 200 and r.json()["ok"], r.json()
            _wait(lambda: client.get("/api/state", params=tok).json()["state"] == "paused")
            _wait(lambda: st.control_view(SID)["paused"])  # the store says so too
            n = len(st.completed(SID))
            s = client.get("/api/state", params=tok).json()
            assert s["valid_actions"] == ["resume", "abort", "invalidate"]
            assert s["recording"] is False
            _wait(lambda: client.get("/api/state", params=tok).json()["store"]["completed"] == n)
            # the websocket pushes both kinds of message, the samples at >= 20 Hz
            with client.websocket_connect(f"/ws?token={TOKEN}") as ws:
                kinds = [ws.receive_json()["type"] for _ in range(12)]
            assert {"samples", "state"} <= set(kinds)
            # the participant's screen's row, from the live channel's back channel (what a
            # display process reports: its frames and dropped frames)
            reader = LiveReader(st.liveness(SID)["channel"])
            reader.report(pid=4242, frames=600, dropped=3, refresh_hz=60.0)
            reader.close()

            def display() -> dict[str, Any]:
                rows = client.get("/api/state", params=tok).json()["streams"]
                return next(r for r in rows if r["stream"] == "display")

            _wait(lambda: display()["status"] == "present")
            assert (display()["frames"], display()["dropped"]) == (600, 3)
            time.sleep(0.3)
            assert len(st.completed(SID)) == n  # paused: nothing runs
            r = client.post("/api/control", params=tok, json={"action": "resume", "note": ""})
            assert r.status_code == 200
            _wait(lambda: len(st.completed(SID)) >= n + 1)
            r = client.post("/api/control", params=tok, json={"action": "abort", "note": "x"})
            assert r.status_code == 200 and "abort" in r.json()["message"]
            t.join(30)
            assert res["run"].stopped == "aborted" and res["run"].status.completed_trials < 10
            _wait(lambda: not client.get("/api/state", params=tok).json()["alive"])
            s = client.get("/api/state", params=tok).json()
            assert s["valid_actions"] == [] and s["session_id"] == SID  # the last state

            def texts() -> list[str]:
                log = client.get("/api/state", params=tok).json()["log"]
                return [str(entry["text"]) for entry in log]

            # the log: the trials as they are recorded, the controls, the state's changes
            _wait(lambda: any(t.startswith("trial ") and t.endswith(" recorded") for t in texts()))
            _wait(lambda: any(t.startswith("pause (n): done") for t in texts()))
            _wait(lambda: {"session paused", "session done"} <= set(texts()))
    finally:
        watch.close()
    ctl = st.controls(SID)
    assert [(c["action"], c["accepted"]) for c in ctl] == [
        ("pause", True),
        ("resume", True),
        ("abort", True),
    ]  # the refused resume never reached the session
    assert {c["console_id"] for c in ctl} == {console_id(TOKEN)}
    assert st.control_view(SID)["aborted"] is True


def test_the_address_rules() -> None:
    assert check_host("127.0.0.1", False) and check_host("::1", False)
    assert check_host("localhost", False)
    from soie._errors import InputError

    with pytest.raises(InputError, match="allow-remote"):
        check_host("0.0.0.0", False)
    assert check_host("0.0.0.0", True) is False
    assert console_url("::1", 80, "x") == "http://[::1]:80/?token=x"
