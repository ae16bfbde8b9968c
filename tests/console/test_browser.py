"""The console in a real browser: headless Chromium over the DevTools protocol.

During ``soie session run --device sim --console`` the browser loads the console, sees the
trial counter advance and the traces change, clicks pause (the store then says paused,
after the current trial), clicks resume, and the session goes on to its end. With
``SOIE_DOCS_SCREENSHOTS=docs/img`` the screenshot is written there (docs/howto/lab.md).
Chromium is found, or the test skipped (failed with ``SOIE_REQUIRE_BROWSER=1``), by the
report test's helper (tests/report/test_report.py).
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path
from typing import Any

import pytest

from soie.data.store import SessionStore

SID = "human-robot-P01"
SHOT = (1500, 860)


def _report_helpers() -> Any:
    """tests/report/test_report.py, for its ``_browser`` and ``BROWSER_FLAGS``."""
    path = Path(__file__).parents[1] / "report" / "test_report.py"
    spec = importlib.util.spec_from_file_location("soie_report_browser", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


class DevTools:
    """A headless Chromium with one page, driven over the DevTools protocol."""

    def __init__(self, url: str, size: tuple[int, int]) -> None:
        helpers = _report_helpers()
        browser = helpers._browser()  # skips (or fails under SOIE_REQUIRE_BROWSER) if absent
        self.profile = tempfile.TemporaryDirectory()
        self.proc = subprocess.Popen(
            [
                browser,
                *helpers.BROWSER_FLAGS,
                f"--user-data-dir={self.profile.name}",
                f"--window-size={size[0]},{size[1]}",
                "--remote-debugging-port=0",
                "--remote-allow-origins=*",
                url,
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        active = Path(self.profile.name) / "DevToolsActivePort"
        end = time.monotonic() + 30
        while not (active.is_file() and len(active.read_text().split()) >= 2):
            assert time.monotonic() < end and self.proc.poll() is None, "chromium did not start"
            time.sleep(0.05)
        port = int(active.read_text().split()[0])
        pages: list[dict[str, Any]] = []
        while not pages:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json") as r:
                pages = [p for p in json.load(r) if p.get("type") == "page"]
            time.sleep(0.05)
        from websockets.sync.client import connect

        self._conn = connect(pages[0]["webSocketDebuggerUrl"], max_size=64 * 2**20)
        self.ws = self._conn.__enter__()
        self._id = 0
        self.call(
            "Emulation.setDeviceMetricsOverride",
            width=size[0],
            height=size[1],
            deviceScaleFactor=1,
            mobile=False,
        )

    def call(self, method: str, **params: Any) -> dict[str, Any]:
        self._id += 1
        self.ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv(timeout=30))
            if msg.get("id") == self._id:
                assert "error" not in msg, msg
                return dict(msg["result"])

    def eval(self, expr: str) -> Any:
        res = self.call("Runtime.evaluate", expression=expr, returnByValue=True)
        assert "exceptionDetails" not in res, res
        return res["result"].get("value")

    def screenshot(self, path: Path) -> None:
        import base64

        path.write_bytes(base64.b64decode(self.call("Page.captureScreenshot")["data"]))

    def close(self) -> None:
        self._conn.__exit__(None, None, None)
        self.proc.terminate()
        self.proc.wait(10)
        self.profile.cleanup()


def _wait(cond: Any, timeout_s: float, what: str) -> None:
    end = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < end, f"timed out waiting for {what}"
        time.sleep(0.05)


def _session(store: Path, speed: int, trials: int) -> tuple[subprocess.Popen[str], str]:
    cmd = [sys.executable, "-m", "soie", "session", "run", "--participant", "P01"]
    cmd += ["--store", str(store), "--device", "sim", "--speed", str(speed), "--quick"]
    cmd += ["--trials", str(trials), "--seed", "4", "--console", "--console-port", "0"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, bufsize=1)
    assert proc.stdout is not None
    line = proc.stdout.readline().strip()
    assert line.startswith("console: http://127.0.0.1:") and "?token=" in line, line
    return proc, line.removeprefix("console: ")


def _follow_pause_and_resume(tmp_path: Path, speed: int, trials: int) -> None:
    _report_helpers()._browser()  # no Chromium: skip before the session starts
    # The browser starts first (it takes seconds), so that the session, which runs at
    # `speed` from its start, is still early in its trials when the page is up.
    page = DevTools("about:blank", SHOT)
    proc: subprocess.Popen[str] | None = None
    try:
        proc, url = _session(tmp_path, speed, trials)
        page.call("Page.navigate", url=url)
        st = SessionStore(tmp_path)
        state = "window.soieConsole && window.soieConsole.state"
        _wait(lambda: page.eval(f"{state} && {state}.alive"), 60, "the console's state")
        _wait(lambda: page.eval("document.body.dataset.trial") not in (None, ""), 60, "a trial")
        first = int(page.eval("document.body.dataset.trial"))
        _wait(lambda: int(page.eval("document.body.dataset.trial")) > first, 30, "the next")
        assert page.eval("document.getElementById('trial').textContent").endswith(f"/ {trials}")
        # the traces change (distinct robot angles arrived), and samples come >= 20 a second
        # of the session's own time: the rate over the stamps of the next 50 samples to
        # arrive (a page or a server slow to pass them on delays them but keeps their
        # stamps); the console samples the session at up to 100 Hz (60 Hz seen, 36 Hz
        # beside a CPU hog), and 50 must come within 10 s
        n0 = page.eval("window.soieConsole.stats.samples")
        new = "window.soieConsole.stats.samples - " + str(n0)
        _wait(lambda: page.eval(new) >= 50, 10, "50 samples")
        stamps = page.eval(f"window.soieConsole.traces.t.slice(-({new}))")
        rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
        robot = page.eval("window.soieConsole.traces.robot_deg.filter(v => v !== null)")
        assert len(set(robot)) > 5 and rate >= 20, (len(set(robot)), rate, len(stamps))
        assert page.eval("document.getElementById('pause').disabled") is False
        assert page.eval("document.getElementById('resume').disabled") is True
        page.eval("document.getElementById('pause').click()")
        try:
            _wait(lambda: st.control_view(SID)["paused"], 30, "the store to say paused")
        except AssertionError as exc:
            log = page.eval("JSON.stringify(window.soieConsole.log || [])")
            raise AssertionError(
                f"{exc}; controls {st.controls(SID)}; liveness {st.liveness(SID)}; "
                f"completed {len(st.completed(SID))}; page log {log}"
            ) from None
        n = len(st.completed(SID))
        assert n < trials
        _wait(lambda: page.eval("document.body.dataset.state") == "paused", 10, "paused shown")
        _wait(
            lambda: page.eval("document.getElementById('resume').disabled") is False, 10, "resume"
        )
        shown = "document.getElementById('completed').textContent"
        _wait(lambda: page.eval(shown) == str(n), 10, "the store's count shown")
        shots = os.environ.get("SOIE_DOCS_SCREENSHOTS")
        shot = Path(shots) if shots else tmp_path
        page.screenshot(shot / "console.png")
        assert (shot / "console.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        time.sleep(0.5)
        assert len(st.completed(SID)) == n  # paused: nothing runs
        page.eval("document.getElementById('resume').click()")
        assert proc.wait(120) == 0
    finally:
        page.close()
        if proc is not None and proc.poll() is None:
            proc.kill()
    status = st.status(SID)
    assert status.completed_trials == trials and status.next_trial is None
    acts = [(c["action"], c["accepted"]) for c in st.controls(SID)]
    assert acts == [("pause", True), ("resume", True)]


def test_a_browser_follows_pauses_and_resumes_a_session(tmp_path: Path) -> None:
    # 24 trials of about 0.5 s each at this pace: the pause comes well before the end.
    _follow_pause_and_resume(tmp_path, speed=20, trials=24)


@pytest.mark.slow
def test_a_browser_follows_a_session_at_speed_5(tmp_path: Path) -> None:
    # The pace: the quick calibration alone takes 61 s / 5.
    _follow_pause_and_resume(tmp_path, speed=5, trials=6)


def test_the_committed_screenshot_is_the_consoles() -> None:
    # Written by the tests above with SOIE_DOCS_SCREENSHOTS=docs/img (docs/howto/lab.md).
    png = Path(__file__).parents[2] / "docs" / "img" / "console.png"
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert (width, height) == SHOT
