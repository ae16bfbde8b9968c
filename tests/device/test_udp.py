"""The UDP device link on loopback: URL parsing, round trip, sequence handling, the watchdog.

Every socket here is bound to or sends to 127.0.0.1 only, and every loop is bounded.
"""

from __future__ import annotations

import argparse
import math
import socket
import threading
import time

import pytest

from soie._errors import InputError
from soie.control import Gains, ImpedanceController
from soie.device import open_device_url
from soie.device.faults import FaultRates, LoopbackRig
from soie.device.packet import FLAG_RESET, KIND_COMMAND, KIND_STATE, Packet, decode, encode
from soie.device.udp import NAN_SENSORS, SimHi5Server, UdpDevice, parse_udp_url
from soie.rt import Device, run_loop
from soie.sim.hi5 import SimDevice

LOOPBACK = "127.0.0.1"


def test_parse_udp_url() -> None:
    assert parse_udp_url("udp://127.0.0.1:9870") == ("127.0.0.1", 9870)
    assert parse_udp_url("udp://rig.local:5000") == ("rig.local", 5000)
    for bad in ("tcp://127.0.0.1:1", "udp://127.0.0.1", "udp://:5", "udp://h:0", "udp://h:70000"):
        with pytest.raises(InputError, match="udp://HOST:PORT"):
            parse_udp_url(bad)
    with pytest.raises(InputError, match="extra parts"):
        parse_udp_url("udp://127.0.0.1:5/x")


def test_open_device_url_selects_the_device() -> None:
    assert isinstance(open_device_url("sim", seed=1), SimDevice)
    with pytest.raises(InputError, match="unknown device"):
        open_device_url("serial:/dev/ttyUSB0")
    # A port where nothing answers: a bound, silent socket on loopback.
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as silent:
        silent.bind((LOOPBACK, 0))
        port = silent.getsockname()[1]
        with pytest.raises(InputError, match="no answer"):
            open_device_url(f"udp://{LOOPBACK}:{port}", timeout_s=0.1)


def _poll(dev: UdpDevice, cycles: int) -> None:
    """Read and write ``cycles`` times at about 1 kHz (bounded)."""
    for _ in range(cycles):
        dev.read()
        dev.write(0.0)
        time.sleep(0.001)


def test_round_trip_with_the_simulated_server() -> None:
    with SimHi5Server(host=LOOPBACK, seed=3) as srv, UdpDevice(*srv.address) as dev:
        assert isinstance(dev, Device)
        dev.start_trial()
        s = dev.read()
        p = dev.last_packet
        assert p is not None and dev.last_valid
        # The first sample after a reset: the handle on the target, motor torque 0.
        assert p.flags & FLAG_RESET
        assert s.angle_rad == p.angle_rad and s.target_rad == p.target_rad
        assert s.target_velocity_rad_s == p.target_velocity_rad_s
        assert math.isfinite(s.angle_rad) and p.motor_torque_Nm == 0.0
        applied = set()
        for _ in range(200):  # 2 Nm for about 0.2 s: the server applies what it is sent
            dev.read()
            if dev.last_packet is not None:
                applied.add(dev.last_packet.motor_torque_Nm)
            dev.write(2.0)
            time.sleep(0.001)
        # 0 Nm before the first command and whenever the server saw none for 3 ms (its
        # thread shares this interpreter's lock), else exactly what was sent.
        assert 2.0 in applied and applied <= {0.0, 2.0}
        st = dev.stats()
        assert st.malformed == st.duplicates == st.late == 0
        assert st.accepted > 0 and st.sent > 0
    s2 = srv.stats()
    assert s2.resets == 1 and s2.commands.accepted > 0 and s2.states_sent > 0


class FakeRig:
    """A hand-driven device: a loopback socket that sends chosen STATE packets."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((LOOPBACK, 0))
        self.sock.settimeout(1.0)
        self.address = self.sock.getsockname()
        self.client: tuple[str, int] | None = None

    def learn_client(self) -> Packet:
        data, self.client = self.sock.recvfrom(2048)
        return decode(data)

    def send(self, seq: int, *, ack: int = 0, angle: float = 0.0, raw: bytes | None = None) -> None:
        assert self.client is not None
        pkt = Packet(KIND_STATE, seq, ack=ack, angle_rad=angle, target_rad=0.01)
        self.sock.sendto(encode(pkt) if raw is None else raw, self.client)

    def close(self) -> None:
        self.sock.close()


def _settle() -> None:
    time.sleep(0.02)  # loopback delivery is well under a millisecond; 20 ms is ample


def test_duplicates_out_of_order_and_malformed_are_counted_and_dropped() -> None:
    rig = FakeRig()
    try:
        with UdpDevice(*rig.address) as dev:
            dev.write(0.0)
            cmd = rig.learn_client()
            assert cmd.kind == KIND_COMMAND and cmd.seq == 1
            for seq in (1, 2, 2, 5, 3):
                rig.send(seq, ack=1, angle=0.1 * seq)
            rig.send(6, raw=b"\x00" * 100)  # wrong magic and CRC
            rig.send(6, raw=encode(Packet(KIND_STATE, 6))[:60])  # truncated
            _settle()
            s = dev.read()
            st = dev.stats()
            assert (st.received, st.accepted, st.duplicates, st.late, st.malformed) == (
                7,
                3,
                1,
                1,
                2,
            )
            assert st.lost == 1  # seq 4 never came; 3 came late and is not lost
            # The newest sample is used, never the late one.
            assert s.angle_rad == pytest.approx(0.5) and dev.last_packet is not None
            assert dev.last_packet.seq == 5
    finally:
        rig.close()


def test_stale_data_reads_as_nan() -> None:
    rig = FakeRig()
    try:
        with UdpDevice(*rig.address, max_age_s=0.002, max_ack_lag=3) as dev:
            dev.write(0.0)
            rig.learn_client()
            rig.send(1, ack=1, angle=0.2)
            _settle()
            # A read drains the socket first, so the sample counts as received now; it
            # acknowledges the last command sent: fresh.
            assert dev.read().angle_rad == 0.2
            time.sleep(0.005)  # nothing new for 5 ms > max_age_s
            assert dev.read() is NAN_SENSORS and not dev.last_valid
            rig.send(2, ack=1, angle=0.3)
            _settle()
            for _ in range(4):  # four more commands: seq 2 acknowledges one 4 back
                dev.write(0.0)
            assert dev.read() is NAN_SENSORS
            assert dev.stats().stale_reads == 2
    finally:
        rig.close()


def test_watchdog_trips_on_loss_and_recovers() -> None:
    # The controller gets the nominal period, so only the link can trip it here; the
    # server and the proxy run in their own process (LoopbackRig), off this one's lock.
    blackout_s = 0.06
    with LoopbackRig(rates=FaultRates(), seed=1) as rig, UdpDevice(*rig.address) as dev:
        dev.start_trial()
        c = ImpedanceController(Gains(0.2))
        t_black = math.nan
        rows = []  # (time since the blackout order, tripped, torque)
        for k in range(700):
            if k == 200:
                rig.blackout(blackout_s)
                t_black = time.perf_counter()
            u = c.update(k * 0.001, 0.0 if k == 0 else 0.001, dev.read())
            dev.write(u)
            rows.append((time.perf_counter() - t_black, c.tripped, u))
            time.sleep(0.001)
        stale = dev.stats().stale_reads
    assert c.watchdog.trips >= 1 and stale >= 1
    # Inside the blackout, once the last sample is older than 2 ms (plus the order's
    # trip to the child, allowed 10 ms): tripped, 0 Nm, every cycle.
    inside = [(tr, u) for t, tr, u in rows if 0.012 <= t <= blackout_s - 0.005]
    assert inside and all(tr and u == 0.0 for tr, u in inside)
    # After it: 100 good cycles (>= 0.1 s) and the controller commands torque again.
    after = [tr for t, tr, _ in rows if t >= blackout_s + 0.15]
    assert after and not all(after)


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


def test_udp_sim_server_command_serves() -> None:
    from soie.cli import ArgumentParser, device_commands

    parser = ArgumentParser(prog="soie")
    sub = parser.add_subparsers(parser_class=ArgumentParser)
    device_commands.register(sub)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind((LOOPBACK, 0))
        port = probe.getsockname()[1]  # free a moment ago; the server binds it next
    args = parser.parse_args(["udp-sim-server", "--port", str(port), "--seconds", "1.5"])
    assert isinstance(args, argparse.Namespace)
    result: list[int] = []
    t = threading.Thread(target=lambda: result.append(args.handler(args)), daemon=True)
    t.start()
    try:
        time.sleep(0.2)
        with UdpDevice(LOOPBACK, port) as dev:
            dev.start_trial()
            _poll(dev, 50)
            assert dev.stats().accepted > 0
    finally:
        t.join(5.0)
    assert result == [0]
    with pytest.raises(SystemExit):
        parser.parse_args(["udp-sim-server", "--port", "70000"])
