"""SIGKILL ``soie session run`` at random moments, resume it, and find every trial once.

A reference session runs uninterrupted (in this process, through ``soie.cli.main``). The
same command then runs as a subprocess that is killed with SIGKILL after a seeded random
delay, several times, each time resuming the same store, and finally runs to the end.
After every kill the store must hold a prefix of the trials (completed == next trial), no
duplicate and no corrupt trial. At the end: every trial exactly once, each file matching
its checksum, the plan (the randomised order) and every trial's data, measures and flags
equal to the reference's, bit for bit (the simulation draws each trial's noise from the
trial's own seed stream, so nothing depends on where the kills fell).
"""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from soie.cli import main
from soie.data.store import SessionStore

SEED = 11
PARTICIPANT = "P04"
SID = f"human-robot-{PARTICIPANT}"


def _args(store: Path, trials: int) -> list[str]:
    return [
        "session",
        "run",
        "--participant",
        PARTICIPANT,
        "--store",
        str(store),
        "--device",
        "sim",
        "--speed",
        "0",
        "--quick",
        "--trials",
        str(trials),
        "--seed",
        str(SEED),
        "--json",
    ]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    src = str(Path(__file__).resolve().parents[2] / "src")
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _status(store: Path) -> dict[str, Any] | None:
    if not (store / "store.sqlite").exists():
        return None
    st = SessionStore(store)
    if SID not in st.sessions():
        return None
    return st.status(SID).to_dict()


def _wait_lines(proc: subprocess.Popen[str], n: int, timeout_s: float) -> int:
    """Read stdout until ``n`` "recorded" lines came, the process ended or time ran out."""
    assert proc.stdout is not None
    got = 0
    deadline = time.monotonic() + timeout_s
    while got < n and time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stdout], [], [], 0.05)
        if not ready:
            if proc.poll() is not None:
                break
            continue
        line = proc.stdout.readline()
        if not line:
            break
        got += "recorded" in line
    return got


def _kill_and_resume(
    store: Path, trials: int, kills: int, rng: np.random.Generator
) -> list[dict[str, Any]]:
    """Start, SIGKILL at a random moment, check the store; ``kills`` times, then finish.

    The first kill falls after uniform(0.2, 2.5) s from the start (mostly during the
    interpreter's start-up and the session's set-up); each later one after the run has
    recorded 1 to 3 trials, plus uniform(0, 0.25) s: inside a trial's simulation or its
    write (a quick trial takes about 0.05-0.2 s here).
    """
    points = []
    cmd = [sys.executable, "-m", "soie", *_args(store, trials)[:-1]]  # progress lines
    for i in range(kills):
        proc = subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=_env(), text=True
        )
        if i == 0:
            after = 0
            delay = float(rng.uniform(0.2, 2.5))
        else:
            after = int(rng.integers(1, 4))
            delay = float(rng.uniform(0.0, 0.25))
            _wait_lines(proc, after, 120.0)
        finished = False
        try:
            proc.wait(delay)
            finished = True
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGKILL)
            proc.wait(30)
        err = proc.communicate(timeout=30)[1]
        assert not finished or proc.returncode == 0, err
        st = _status(store)
        folder = store / "trials" / SID
        tmp = len(list(folder.glob(".*.tmp"))) if folder.exists() else 0
        point: dict[str, Any] = {
            "after_lines": after,
            "delay_s": round(delay, 3),
            "finished": finished,
            "tmp_files": tmp,
        }
        if st is not None:
            # A prefix of the plan, each trial once, each file intact.
            assert st["duplicates"] == 0 and st["corrupt"] == 0, st
            assert st["next_trial"] in (st["completed_trials"], None), st
            point.update(completed=st["completed_trials"], orphans=st["orphans"])
        else:
            point.update(completed=0, orphans=0)
        points.append(point)
        if finished:
            break
    final = subprocess.run(cmd, capture_output=True, text=True, env=_env(), timeout=300)
    assert final.returncode == 0, final.stderr
    return points


def _check_against_reference(ref: Path, store: Path) -> None:
    a, b = SessionStore(ref), SessionStore(store)
    st = b.status(SID)
    assert st.completed_trials == st.expected_trials
    assert st.duplicates == 0 and st.corrupt == 0 and st.orphans == 0
    assert st.next_trial is None
    # The randomised order is the uninterrupted run's.
    assert b.planned(SID) == a.planned(SID)
    ta, tb = a.trial_table(SID), b.trial_table(SID)
    assert tb["trial_index"].tolist() == list(range(st.expected_trials))
    pd.testing.assert_frame_equal(ta, tb, check_exact=True)
    for i in range(st.expected_trials):
        # read_trial checks the file against its SHA-256 before returning it.
        pd.testing.assert_frame_equal(a.read_trial(SID, i), b.read_trial(SID, i), check_exact=True)


def _reference(tmp_path: Path, trials: int) -> Path:
    ref = tmp_path / "reference"
    assert main(_args(ref, trials)) == 0
    return ref


def test_sigkill_at_random_moments_loses_nothing(tmp_path: Path, capsys: Any) -> None:
    tic = time.perf_counter()
    trials = 30
    ref = _reference(tmp_path, trials)
    capsys.readouterr()
    store = tmp_path / "killed"
    points = _kill_and_resume(store, trials, 6, np.random.default_rng(20240))
    _check_against_reference(ref, store)
    with capsys.disabled():
        print(f"\nkill points ({time.perf_counter() - tic:.1f} s): {points}")


@pytest.mark.slow
def test_sigkill_many_times_over_a_whole_quick_session(tmp_path: Path, capsys: Any) -> None:
    trials = 90
    ref = _reference(tmp_path, trials)
    capsys.readouterr()
    store = tmp_path / "killed"
    points = _kill_and_resume(store, trials, 25, np.random.default_rng(7))
    _check_against_reference(ref, store)
    with capsys.disabled():
        print(f"\nkill points: {points}")
