"""The experimenter's controls through the store's control channel, and the liveness record."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path
from typing import Any

import pandas as pd
import pytest

from soie._errors import InputError
from soie.cli import main
from soie.data.control import (
    ControlChannel,
    console_id,
    parse_control,
    valid_actions,
)
from soie.data.store import SessionStore
from soie.session import run_session
from soie.session.controls import ABORTED, SessionControls

SID = "human-robot-P02"
TOKEN = "secret-token"


def _run(store: Path, result: dict[str, Any], **kw: Any) -> threading.Thread:
    kw.setdefault("trials", 6)

    def go() -> None:
        result["run"] = run_session(store, "P02", speed=20, quick=True, seed=5, **kw)

    t = threading.Thread(target=go, daemon=True)
    t.start()
    return t


def _send(store: Path, action: str, note: str = "") -> dict[str, Any]:
    ch = ControlChannel(store, SID)
    msg = parse_control({"action": action, "note": note}, console=console_id(TOKEN))
    reply = ch.wait_reply(ch.send(msg), timeout_s=5.0)
    assert reply is not None, "the runner did not answer"
    return reply


def _wait(cond: Any, timeout_s: float = 20.0) -> None:
    end = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < end, "timed out"
        time.sleep(0.02)


def _hold_at(index: int, given: threading.Event) -> Any:
    """An ``on_trial`` hook: after trial ``index`` is recorded, the runner waits for `given`.

    The test sets `given` once its control has been answered, so a loaded machine cannot let
    the session run to its end first; the control thread answers meanwhile. A session the
    control reached in time never waits here.
    """

    def hook(spec: Any, outcome: Any) -> None:
        if spec.index == index:
            given.wait(60.0)

    return hook


def test_the_message_format_is_checked() -> None:
    assert parse_control({"action": "pause"}).note == ""
    for bad in ([], {"action": "stop"}, {"action": "pause", "note": 3}, {"action": "x", "y": 1}):
        with pytest.raises(InputError):
            parse_control(bad)
    assert valid_actions("running") == ["pause", "abort", "invalidate"]
    assert valid_actions("paused") == ["resume", "abort", "invalidate"]
    assert valid_actions("aborting") == [] and valid_actions("done") == []
    # The console's id is a hash of its token, never the token.
    assert console_id(TOKEN) != TOKEN and len(console_id(TOKEN)) == 16


def test_pause_waits_between_trials_and_resume_completes(tmp_path: Path) -> None:
    res: dict[str, Any] = {}
    paused = threading.Event()
    t = _run(tmp_path, res, on_trial=_hold_at(4, paused))  # the last trial waits for the pause
    st = SessionStore(tmp_path)
    _wait(lambda: (live := st.liveness(SID)) is not None and live["alive"])
    assert st.liveness(SID)["pid"] > 0 and st.liveness(SID)["channel"].startswith("soie-live")
    # resume while running is refused, and recorded as refused
    r = _send(tmp_path, "resume")
    assert r["ok"] is False and "running" in r["message"]
    _wait(lambda: len(st.completed(SID)) >= 1)
    r = _send(tmp_path, "pause", "check the electrodes")
    paused.set()
    assert r["ok"] is True and r["state"] in ("pausing", "paused")
    _wait(lambda: st.control_view(SID)["paused"])
    n = len(st.completed(SID))
    time.sleep(0.6)  # paused: no trial is recorded meanwhile
    assert len(st.completed(SID)) == n < 6
    assert _send(tmp_path, "pause")["ok"] is False  # not valid while paused
    assert _send(tmp_path, "resume")["ok"] is True
    t.join(60)
    assert res["run"].stopped is None and res["run"].status.completed_trials == 6
    view = st.control_view(SID)
    assert not view["paused"] and not view["aborted"]
    acts = [(c["action"], c["accepted"]) for c in view["controls"]]
    assert acts == [("resume", False), ("pause", True), ("pause", False), ("resume", True)]
    assert view["controls"][1]["note"] == "check the electrodes"
    assert all(c["console_id"] == console_id(TOKEN) for c in view["controls"])
    assert TOKEN not in (tmp_path / "store.sqlite").read_bytes().decode(errors="replace")
    assert st.liveness(SID)["state"] == "done" and not st.liveness(SID)["alive"]
    # The trials are those of a run nobody paused (per-trial seed streams).
    ref = run_session(tmp_path / "ref", "P02", speed=0, quick=True, seed=5, trials=6)
    assert ref.status.completed_trials == 6
    a, b = SessionStore(tmp_path / "ref"), st
    for i in range(6):
        pd.testing.assert_frame_equal(a.read_trial(SID, i), b.read_trial(SID, i), check_exact=True)


def test_abort_cuts_the_trial_and_invalidate_is_an_annotation(tmp_path: Path, capsys: Any) -> None:
    res: dict[str, Any] = {}
    aborted = threading.Event()
    t = _run(tmp_path, res, trials=12, on_trial=_hold_at(10, aborted))  # the last waits
    st = SessionStore(tmp_path)
    _wait(lambda: len(st.completed(SID)) >= 2)
    r = _send(tmp_path, "invalidate", "participant sneezed")
    assert r["ok"] is True and "invalid" in r["message"]
    marked = st.controls(SID)[-1]["trial"]
    _wait(lambda: marked in st.completed(SID))
    _wait(lambda: any(a["trial_index"] == marked for a in st.annotations(SID)))
    r = _send(tmp_path, "abort", "fire alarm")
    aborted.set()
    assert r["ok"] is True
    t.join(30)
    run = res["run"]
    assert run.stopped == "aborted" and run.status.completed_trials < 12
    # The annotation is appended: the trial's own row still says what it said (valid).
    flags = st.trial_table(SID).set_index("trial_index")
    invalid = st.invalid_trials(SID)
    assert marked in invalid
    assert "flag_valid" not in flags or flags.loc[marked, "flag_valid"] is not False
    # Only a trial the abort cut short, the last one, can carry the abort's reason.
    reasons = flags.get("flag_invalid_reason", pd.Series(dtype=object))
    cut = sorted(reasons[reasons == ABORTED].index)
    assert cut in ([], [max(st.completed(SID))])
    argv = ["session", "status", "--store", str(tmp_path), "--participant", "P02", "--json"]
    assert main(argv) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["aborted"] is True and d["paused"] is False
    assert [c["action"] for c in d["controls"]] == ["invalidate", "abort"]
    assert d["invalid"] == len(invalid) >= 1
    assert main(argv[:-1]) == 0
    assert f", {len(invalid)} invalid, aborted" in capsys.readouterr().out
    # after the end nothing answers: a control stays unanswered (the console says so)
    ch = ControlChannel(tmp_path, SID)
    name = ch.send(parse_control({"action": "resume"}))
    assert ch.wait_reply(name, timeout_s=0.3) is None and ch.withdraw(name)


def test_the_stop_flag_ends_the_1khz_loop_and_marks_the_trial() -> None:
    from soie.control import Gains, ImpedanceController
    from soie.device.loop import open_device, run_loop

    stop = threading.Event()
    calls = [0]
    start_ns: list[int] = []
    at: list[tuple[int, int]] = []  # (calls so far, the loop's clock) when the flag was set

    def cycle(t_s: float, sensors: Any, torque: float) -> None:
        calls[0] += 1
        if t_s >= 0.05 and not at:  # 50 ms into a 2 s run, an abort comes
            stop.set()
            at.append((calls[0], time.perf_counter_ns()))

    r = run_loop(
        ImpedanceController(Gains(0.2)),
        open_device("sim"),
        seconds=2.0,
        on_cycle=cycle,
        on_start=start_ns.append,
        stop=stop,
    )
    # The loop ends after the cycle in which the flag was set: no cycle runs after it.
    assert len(at) == 1, "the run ended before its 50 ms"
    n_set, set_ns = at[0]
    assert r.cycles == n_set == calls[0] >= 1
    # Each deadline is run or skipped (a late cycle skips those already past): the loop
    # got no further than the deadlines due by the moment the flag was set, one more for the
    # cycle it was set in; without the flag it would go through all 2000.
    due = (set_ns - start_ns[0]) // 1_000_000 + 1
    assert r.cycles + r.missed_deadlines <= due < 2000, (r, due)
    c = SessionControls.__new__(SessionControls)
    c.stop = stop
    assert c.trial_flags({"valid": True}) == {"valid": False, "invalid_reason": ABORTED}
    stop.clear()
    assert c.trial_flags({"a": 1}) == {"a": 1}


def test_a_control_left_from_an_earlier_run_is_refused_not_applied(tmp_path: Path) -> None:
    # An abort that reached the inbox but was never answered (its runner was killed, or its
    # console died before withdrawing it) must not end the next run of the session.
    ch = ControlChannel(tmp_path, SID)
    name = ch.send(parse_control({"action": "abort", "note": "old"}, console=console_id(TOKEN)))
    res: dict[str, Any] = {}
    _run(tmp_path, res, trials=2).join(120)
    run = res["run"]
    assert len(run.recorded) == 2 and run.stopped is None, run
    reply = ch.wait_reply(name, timeout_s=1.0)
    assert reply is not None and reply["ok"] is False and "earlier run" in reply["message"]
    assert SessionStore(tmp_path).control_view(SID)["aborted"] is False
