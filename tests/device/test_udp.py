"""The controller side of the UDP link on loopback: URL parsing, sequences, staleness.

Every socket here is bound to or sends to 127.0.0.1 only, and every loop is bounded.
"""

from __future__ import annotations

import socket
import time

import pytest

from soie._errors import InputError
from soie.device import open_device_url
from soie.device.packet import KIND_COMMAND, KIND_STATE, Packet, decode, encode
from soie.device.udp import NAN_SENSORS, UdpDevice, parse_udp_url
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
