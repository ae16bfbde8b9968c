"""The wall-clock loop: logic with a fake clock; the real clock only for keys."""

from __future__ import annotations

import argparse
import gc
import json

import pytest

from soie._errors import InputError
from soie.cli import sim_commands
from soie.control import Gains, ImpedanceController, Sensors
from soie.device.loop import Device, open_device, run_loop

KEYS = {"cycles", "late_cycles", "period_p99_us", "compute_p99_us"}


class FakeClock:
    """Integer-ns clock: each read costs 1 us; sleep overshoots by 60 us."""

    def __init__(self) -> None:
        self.now = 1_000_000_000

    def clock(self) -> int:
        self.now += 1_000
        return self.now

    def sleep(self, s: float) -> None:
        self.now += int(s * 1e9) + 60_000


class StallingDevice:
    """A device whose write takes 5 ms once, at cycle ``stall_at``."""

    def __init__(self, clock: FakeClock, stall_at: int) -> None:
        self.clock = clock
        self.stall_at = stall_at
        self.writes = 0

    def read(self) -> Sensors:
        return Sensors(0.0, 0.0, 0.0, 0.01, 0.0, 0.0)

    def write(self, torque_Nm: float) -> None:
        if self.writes == self.stall_at:
            self.clock.now += 5_000_000
        self.writes += 1


def test_absolute_deadlines_do_not_drift() -> None:
    fc = FakeClock()
    dev = StallingDevice(fc, stall_at=-1)
    r = run_loop(ImpedanceController(Gains(0.2)), dev, seconds=1.0, clock=fc.clock, sleep=fc.sleep)
    assert r.cycles == 1000 and r.missed_deadlines == 0 and r.late_cycles == 0
    # Each start lands a few fake-clock reads (1 us each) after its deadline, never more:
    # the mean period over 999 intervals is 1 ms to within that jitter / 999.
    assert r.period_mean_us == pytest.approx(1000.0, abs=0.01)
    assert r.lateness_p99_us < 5.0


def test_overrun_skips_missed_deadlines_and_trips_watchdog() -> None:
    fc = FakeClock()
    dev = StallingDevice(fc, stall_at=100)
    ctrl = ImpedanceController(Gains(0.2))
    r = run_loop(ctrl, dev, seconds=1.0, clock=fc.clock, sleep=fc.sleep)
    # The 5 ms stall passes 4 whole deadlines, which are skipped; the loop resumes on the
    # most recent grid deadline, a few us (fake-clock reads) behind it, so no late cycle
    # and no burst, and the grid is kept: cycles + skipped = all deadlines.
    assert r.missed_deadlines == 4
    assert r.cycles + r.missed_deadlines == 1000
    assert r.late_cycles == 0
    assert r.period_max_us == pytest.approx(5000.0, abs=10.0)
    assert ctrl.watchdog.trips == 1  # the measured 5 ms period is over 2 ms
    assert ctrl.fault == "period overrun"


def test_gc_enabled_after_loop_even_on_error() -> None:
    class Broken:
        def read(self) -> Sensors:
            raise RuntimeError("device gone")

        def write(self, torque_Nm: float) -> None:
            pass

    assert gc.isenabled()
    with pytest.raises(RuntimeError):
        run_loop(ImpedanceController(Gains(0.2)), Broken(), seconds=0.01)
    assert gc.isenabled()


def test_device_protocol_and_unknown_device() -> None:
    assert isinstance(open_device("sim"), Device)
    with pytest.raises(InputError, match="--device sim"):
        open_device("udp://127.0.0.1:5000")


def cli(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command")
    sim_commands.register(sub)
    return parser.parse_args(argv)


def test_rt_command_json_keys(capsys: pytest.CaptureFixture[str]) -> None:
    args = cli(["rt", "--device", "sim", "--seconds", "0.3", "--json"])
    assert args.handler(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert KEYS <= set(out)
    # Cycles executed plus deadlines skipped make the 300 deadlines; timing is not checked.
    assert out["cycles"] + out["missed_deadlines"] == 300


def test_rt_command_table(capsys: pytest.CaptureFixture[str]) -> None:
    args = cli(["rt", "--seconds", "0.05"])
    assert args.handler(args) == 0
    text = capsys.readouterr().out
    for k in KEYS:
        assert k in text


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["rt", "--device", "serial:///dev/ttyS0"], "unknown device"),
        (["rt", "--seconds", "0"], "--seconds"),
        (["rt", "--seconds", "0.01", "--controller", "stiff"], "controller kind"),
    ],
)
def test_rt_command_bad_input(argv: list[str], match: str) -> None:
    args = cli(argv)
    with pytest.raises(InputError, match=match):
        args.handler(args)


def test_realtime_request_is_restored() -> None:
    import os

    if not hasattr(os, "sched_getscheduler"):
        pytest.skip("no POSIX scheduling API")
    before = os.sched_getscheduler(0)
    fc = FakeClock()
    r = run_loop(
        ImpedanceController(Gains(0.2)),
        StallingDevice(fc, stall_at=-1),
        seconds=0.01,
        realtime=True,
        clock=fc.clock,
        sleep=fc.sleep,
    )
    assert isinstance(r.realtime, bool)  # granted or not, depending on privileges
    assert os.sched_getscheduler(0) == before


def test_rt_command_over_udp_to_the_simulated_hi5(capsys) -> None:
    # The same command line against the UDP link on loopback (a simulated Hi5 server).
    import json as _json

    from soie.cli import main as cli_main
    from soie.device.sim_server import SimHi5Server

    with SimHi5Server(host="127.0.0.1", seed=1) as srv:
        host, port = srv.address
        rc = cli_main(["rt", "--device", f"udp://{host}:{port}", "--seconds", "0.3", "--json"])
    out = capsys.readouterr().out
    assert rc == 0
    d = _json.loads(out)
    # 0.3 s at 1 kHz; a loaded machine may skip missed deadlines, never add cycles.
    assert 0 < d["cycles"] <= 300
    for key in ("late_cycles", "period_p99_us", "compute_p99_us"):
        assert key in d


def test_on_cycle_is_called_once_per_cycle_after_the_write() -> None:
    from soie.control.controller import ImpedanceController
    from soie.control.schedule import Gains
    from soie.device.loop import open_device, run_loop

    seen: list[tuple[float, float, float]] = []
    ctrl = ImpedanceController(Gains(lambda_=0.5, rho_s=0.01))
    r = run_loop(
        ctrl,
        open_device("sim"),
        seconds=0.05,
        on_cycle=lambda t, s, u: seen.append((t, s.interaction_torque_Nm, u)),
    )
    assert len(seen) == r.cycles
    t = [x[0] for x in seen]
    assert t[0] >= 0 and sorted(set(t)) == t
