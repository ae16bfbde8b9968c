"""The soak harness: the loopback rig (server and proxy in a child process), the fault
report and its table. Loopback only; every loop bounded."""

from __future__ import annotations

import math
import time

import pytest

from soie._errors import InputError
from soie.control import Gains, ImpedanceController
from soie.device.faults import FaultRates
from soie.device.loop import run_loop
from soie.device.udp import UdpDevice
from soie.session import soak
from soie.session.soak import LoopbackRig, fault_report, fault_table


def test_watchdog_trips_on_loss_and_recovers() -> None:
    # The controller gets the nominal period, so only the link can trip it here; the
    # server and the proxy run in their own process (LoopbackRig), off this one's lock.
    # The loop runs until the controller commands torque again 0.15 s after the blackout,
    # or for 10 s: on a loaded machine late samples (older than 2 ms) restart the recovery
    # count, so a fixed number of cycles may end before 100 good ones in a row.
    blackout_s, longest_s = 0.3, 10.0
    with LoopbackRig(rates=FaultRates(), seed=1) as rig, UdpDevice(*rig.address) as dev:
        dev.start_trial()
        c = ImpedanceController(Gains(0.2))
        t_black = math.nan
        rows = []  # (time since the blackout order, tripped, torque)
        k = 0
        while k <= 200 or rows[-1][0] < longest_s:
            if k == 200:
                rig.blackout(blackout_s)
                t_black = time.perf_counter()
            u = c.update(k * 0.001, 0.0 if k == 0 else 0.001, dev.read())
            dev.write(u)
            rows.append((time.perf_counter() - t_black, c.tripped, u))
            if rows[-1][0] >= blackout_s + 0.15 and not c.tripped:
                break
            time.sleep(0.001)
            k += 1
        stale = dev.stats().stale_reads
    assert c.watchdog.trips >= 1 and stale >= 1
    # Inside the blackout, once the last sample is older than 2 ms (plus the order's
    # trip to the child, allowed 50 ms on a loaded machine): tripped, 0 Nm, every cycle.
    inside = [(tr, u) for t, tr, u in rows if 0.05 <= t <= blackout_s - 0.005]
    assert inside and all(tr and u == 0.0 for tr, u in inside)
    # After it: 100 good cycles (>= 0.1 s) and the controller commands torque again.
    t_end, tripped, u_end = rows[-1]
    assert blackout_s + 0.15 <= t_end < longest_s and not tripped, (k, stale, t_end)
    assert u_end != 0.0


def test_server_controller_loop_on_loopback_for_one_second() -> None:
    with LoopbackRig(seed=2) as rig, UdpDevice(*rig.address) as dev:
        dev.start_trial()
        c = ImpedanceController(Gains(0.2))
        r = run_loop(c, dev, seconds=1.0)
        dev.write(0.0)
        link = dev.stats()
        out = rig.finish()
    d = r.to_dict()
    for key in ("cycles", "late_cycles", "period_p99_us", "compute_p99_us", "watchdog_trips"):
        assert key in d
    # Every one of the 1000 deadlines is either run or counted as missed (a busy shared
    # machine skips whole periods); the floor of 300 only says the loop really ran.
    assert r.cycles + r.missed_deadlines == 1000
    assert r.cycles >= 300
    assert link.malformed == link.duplicates == link.late == 0
    # The server sends one sample per millisecond; most reach the controller, and most
    # commands (one per cycle) reach the server. Relative to the cycles run, so that load
    # on the machine cannot fail it.
    assert link.accepted >= 0.5 * r.cycles
    assert out["server"]["resets"] == 1
    assert out["server"]["commands"]["accepted"] >= 0.5 * r.cycles


def test_the_rig_refuses_a_blackout_without_its_proxy() -> None:
    with LoopbackRig(seed=0) as rig:
        with pytest.raises(InputError, match="needs the proxy"):
            rig.blackout(0.01)
        out = rig.finish()
        assert out is rig.finish()  # the counters once, then the same answer
    assert out["proxy"] is None and out["log"] == {}
    with pytest.raises(InputError, match="max_seconds"):
        LoopbackRig(max_seconds=0.0)


def test_controller_loop_through_faults_records_nothing_wrong() -> None:
    rates = FaultRates(drop=0.03, corrupt=0.03, duplicate=0.03, delay=0.03)
    r = fault_report(seconds=2.0, rates=rates, seed=5, trial_s=1.0)
    # The figures the proxy reports and the ones the controller side measured agree in
    # kind: each injected fault shows up in its counter.
    px = r["proxy"]["to_controller"]
    link = r["controller_link"]
    assert px["dropped"] > 0 and px["corrupted"] > 0 and px["duplicated"] > 0
    assert link["malformed"] > 0 and link["duplicates"] > 0 and link["late"] > 0
    # lost counts every seq that never arrived intact: the dropped and the corrupted.
    assert link["lost"] > 0
    assert r["server"]["commands"]["malformed"] > 0
    # Nothing recorded wrong: every valid sample is, bit for bit, what the server sent;
    # every invalid one is NaN; the store holds each trial once and intact.
    assert r["recorded_mismatches"] == 0
    assert r["invalid_with_values"] == 0
    # 2 s at 100 Hz is 200, less the periods a loaded machine skips: a loose floor.
    assert r["samples_recorded"] >= 50
    st = r["store"]
    assert st["completed_trials"] == st["expected_trials"] == r["trials"] == 2
    assert st["duplicates"] == st["corrupt"] == st["orphans"] == 0
    # Every trip of the watchdog has a reason, and a trial with any trip is marked.
    assert r["watchdog_trips"] == r["trips_link"] + r["trips_overrun"] + r["trips_sensor"]
    assert r["trials_marked"] >= min(1, r["watchdog_trips"])


def test_fault_table_has_a_row_per_preset(monkeypatch: pytest.MonkeyPatch) -> None:
    rows = (("none", FaultRates()), ("drop 5 %", FaultRates(drop=0.05)))
    monkeypatch.setattr(soak, "FAULT_TABLE_ROWS", rows)
    table = fault_table(seconds=0.3, trial_s=0.3, seed=1)
    lines = table.strip().splitlines()
    assert len(lines) == 2 + len(rows)
    assert lines[0].startswith("| rates set (each way) |") and lines[1].startswith("|---|")
    for line, (label, _) in zip(lines[2:], rows, strict=True):
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert cells[0] == label and len(cells) == 8
        assert cells[-1] == "0"  # recorded wrong
        assert cells[-3].endswith("/ 1")  # trials marked / trials
    assert soak.FAULT_TABLE_ROWS[0][0] == "none"
