"""``soie console`` and ``soie session run --console``: the line, the address rules, and a
console killed mid-session that changes nothing in it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

import pandas as pd
import pytest

from soie.cli import main
from soie.data.store import SessionStore
from soie.session import run_session

SID = "human-robot-P01"


def _cli(capsys: Any, *argv: str) -> tuple[int, str, str]:
    try:
        rc = main(list(argv))
    except SystemExit as exc:
        rc = int(exc.code or 0)
    out, err = capsys.readouterr()
    return rc, out, err


def _wait(cond: Any, timeout_s: float = 60.0) -> None:
    end = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < end, "timed out"
        time.sleep(0.05)


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["console", "--store", "{tmp}/none"], "no session store"),
        (["console", "--store", "{tmp}", "--host", "0.0.0.0"], "--allow-remote"),
        (["console", "--store", "{tmp}", "--host", "192.168.1.9"], "--allow-remote"),
        (["console", "--store", "{tmp}", "--port", "-1"], "--port"),
        (["console", "--store", "{tmp}", "--port", "99999"], "0..65535"),
        (
            "session run --participant P01 --store {tmp} --console --console-port 70000".split(),
            "0..65535",
        ),
        (
            ["session", "run", "--protocol", "robot-robot", "--store", "{tmp}", "--console"],
            "--console goes with",
        ),
        (
            ["session", "run", "--participant", "P01", "--store", "{tmp}", "--console-port", "5"],
            "--console",
        ),
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    tmp_path: Path, capsys: Any, argv: list[str], words: str
) -> None:
    SessionStore(tmp_path)
    rc, _, err = _cli(capsys, *[a.replace("{tmp}", str(tmp_path)) for a in argv])
    assert rc == 2 and len(err.strip().splitlines()) == 1 and words in err, err
    assert "Traceback" not in err


def _console(store: Path, *extra: str) -> tuple[subprocess.Popen[str], str]:
    cmd = [sys.executable, "-m", "soie", "console", "--store", str(store), "--port", "0"]
    proc = subprocess.Popen(
        [*cmd, *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    assert proc.stdout is not None
    return proc, proc.stdout.readline().strip()


def test_the_console_prints_one_line_and_guards_its_token(tmp_path: Path) -> None:
    SessionStore(tmp_path)
    proc, line = _console(tmp_path)
    try:
        assert line.startswith("console: http://127.0.0.1:") and "/?token=" in line
        url = line.removeprefix("console: ")
        base, token = url.split("/?token=")
        with urllib.request.urlopen(f"{base}/api/state?token={token}") as r:
            state = json.load(r)
        assert state["session_id"] is None and state["valid_actions"] == []
        with pytest.raises(urllib.error.HTTPError) as exc:
            urllib.request.urlopen(f"{base}/api/state")
        assert exc.value.code == 403
        with pytest.raises(urllib.error.HTTPError) as exc:
            urllib.request.urlopen(f"{base}/etc/passwd?token={token}")
        assert exc.value.code == 404
    finally:
        proc.terminate()
        proc.communicate(timeout=10)


def test_allow_remote_warns_on_stderr(tmp_path: Path) -> None:
    SessionStore(tmp_path)
    proc, line = _console(tmp_path, "--host", "0.0.0.0", "--allow-remote")
    proc.terminate()
    _, err = proc.communicate(timeout=10)
    assert line.startswith("console: http://0.0.0.0:")
    assert "anyone on this network can reach the console" in err


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(d.name))
    return out


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="finds the console's process in /proc")
def test_killing_the_console_changes_nothing_in_the_session(tmp_path: Path) -> None:
    trials = 6
    cmd = [sys.executable, "-m", "soie", "session", "run", "--participant", "P01", "--seed", "4"]
    cmd += ["--store", str(tmp_path / "with"), "--device", "sim", "--speed", "20", "--quick"]
    cmd += ["--trials", str(trials), "--console", "--console-port", "0"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    line = proc.stdout.readline()
    assert line.startswith("console: http://127.0.0.1:")
    consoles = [
        p for p in _children(proc.pid) if b"console" in Path(f"/proc/{p}/cmdline").read_bytes()
    ]
    assert len(consoles) == 1
    st = SessionStore(tmp_path / "with")
    _wait(lambda: (live := st.liveness(SID)) is not None and live["alive"])
    os.kill(consoles[0], signal.SIGKILL)  # mid-session: the trials are still to come
    assert len(st.completed(SID)) < trials
    assert proc.wait(120) == 0, proc.stdout.read()
    assert st.status(SID).completed_trials == trials
    ref = run_session(tmp_path / "without", "P01", speed=0, quick=True, seed=4, trials=trials)
    assert ref.status.completed_trials == trials
    a = SessionStore(tmp_path / "without")
    for i in range(trials):
        pd.testing.assert_frame_equal(a.read_trial(SID, i), st.read_trial(SID, i), check_exact=True)
    cols = ["human_error_deg", "robot_error_deg", "interaction_torque_rms_Nm"]
    pd.testing.assert_frame_equal(a.trial_table(SID)[cols], st.trial_table(SID)[cols])


def test_a_console_started_by_a_session_ends_when_the_session_is_killed(tmp_path: Path) -> None:
    SessionStore(tmp_path)
    # a stand-in for `soie session run --console`: it starts the console, prints its pid
    parent = (
        "import sys\n"
        "from soie.console.serve import spawn_console\n"
        f"proc, line = spawn_console({str(tmp_path)!r}, port=0)\n"
        "print(proc.pid, flush=True)\n"
        "import time; time.sleep(120)\n"
    )
    p = subprocess.Popen([sys.executable, "-c", parent], stdout=subprocess.PIPE, text=True)
    assert p.stdout is not None
    console = int(p.stdout.readline())
    assert Path(f"/proc/{console}").exists()
    os.kill(p.pid, signal.SIGKILL)
    p.wait(10)
    _wait(lambda: not Path(f"/proc/{console}").exists() or _zombie(console), 15.0)


def _zombie(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"
    except OSError:
        return True
