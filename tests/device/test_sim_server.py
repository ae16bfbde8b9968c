"""The simulated Hi5 server on loopback: round trip, its counters, its thread, the command.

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
from soie.device.loop import Device
from soie.device.packet import FLAG_RESET
from soie.device.sim_server import SimHi5Server
from soie.device.udp import UdpDevice

LOOPBACK = "127.0.0.1"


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


def test_the_thread_starts_once_and_not_after_close() -> None:
    srv = SimHi5Server(host=LOOPBACK, seed=0)
    srv.start()
    try:
        with pytest.raises(InputError, match="already running"):
            srv.start()
    finally:
        srv.stop()
    with pytest.raises(InputError, match="closed"):
        srv.start()
    srv.stop()  # idempotent


def test_serve_in_the_calling_thread_for_a_while() -> None:
    with SimHi5Server(host=LOOPBACK, seed=0, period_s=0.001) as srv:
        pass  # started and stopped at once: nothing served, nothing raised
    srv2 = SimHi5Server(host=LOOPBACK, seed=0)
    try:
        tic = time.perf_counter()
        srv2.serve(0.05)  # no client: idle ticks only
        assert 0.05 <= time.perf_counter() - tic < 5.0
        s = srv2.stats()
        assert s.ticks + s.missed_ticks >= 10 and s.states_sent == 0
        assert srv.stats().resets == 0
    finally:
        srv2.stop()


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"period_s": 0.0}, "period_s"),
        ({"max_seconds": float("nan")}, "max_seconds"),
        ({"seed": -1}, "seed"),
        ({"seed": True}, "seed"),
    ],
)
def test_bad_settings_are_refused(kw: dict[str, float], match: str) -> None:
    with pytest.raises(InputError, match=match):
        SimHi5Server(host=LOOPBACK, **kw)  # type: ignore[arg-type]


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
