"""The fault-injecting proxy: its rates, seeded faults and blackouts. Loopback only; every
loop bounded."""

from __future__ import annotations

import math
import socket
import time

import pytest

from soie._errors import InputError
from soie.device.faults import FaultProxy, FaultRates
from soie.device.packet import KIND_STATE, Packet, PacketError, SequenceTracker, decode, encode

LOOPBACK = "127.0.0.1"
N = 2000


def test_rates_are_validated() -> None:
    for bad in ({"drop": -0.1}, {"corrupt": 1.5}, {"delay": math.nan}, {"duplicate": "x"}):
        with pytest.raises(InputError, match="must be in"):
            FaultRates(**bad)
    with pytest.raises(InputError, match="delay_s"):
        FaultRates(delay_s=-1.0)


def _drain(sock: socket.socket, into: list[bytes], *, wait_s: float) -> None:
    """Receive until nothing comes for ``wait_s`` (0: only what is there); bounded."""
    sock.settimeout(wait_s)  # 0.0: non-blocking
    for _ in range(10 * N):
        try:
            into.append(sock.recv(2048))
        except (BlockingIOError, TimeoutError):
            return


def _through_proxy(rates: FaultRates, seed: int) -> tuple[list[bytes], dict[str, int]]:
    """Send N STATE-like datagrams from a 'device' through the proxy to a 'controller'."""
    with (
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as device,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as controller,
    ):
        device.bind((LOOPBACK, 0))
        controller.bind((LOOPBACK, 0))
        device.settimeout(1.0)
        with FaultProxy(device.getsockname(), rates=rates, seed=seed) as proxy:
            # The controller speaks first (the proxy learns its address), with no faults
            # on the way there: only the first 'to_device' draw is spent.
            controller.sendto(b"hello", proxy.address)
            _, back = device.recvfrom(64)
            got: list[bytes] = []
            for i in range(N):
                device.sendto(encode(Packet(KIND_STATE, i + 1)), back)
                if i % 20 == 19:
                    # Let the proxy take in what was sent before sending more, and empty the
                    # receiving socket as we go: a socket buffer holds only a few hundred
                    # datagrams, which a proxy thread descheduled on a loaded machine for
                    # tens of ms would otherwise see overflow (fewer draws, other counts).
                    deadline = time.monotonic() + 10.0
                    while proxy.counts()["to_controller"]["received"] < i + 1:
                        assert time.monotonic() < deadline, proxy.counts()
                        time.sleep(0.0005)
                    _drain(controller, got, wait_s=0.0)
            # Then until the proxy holds no delayed datagram and has sent all it counts as
            # forwarded, its counts the same on two reads (a descheduled proxy cannot make
            # the counts read here differ from its final ones).
            deadline = time.monotonic() + 10.0
            counts = proxy.counts()["to_controller"]
            while True:
                _drain(controller, got, wait_s=0.05)
                again = proxy.counts()["to_controller"]
                if not proxy._held and again == counts and len(got) == again["forwarded"]:
                    break
                assert time.monotonic() < deadline, (again, len(got))
                counts = again
            assert counts["received"] == N  # every datagram sent reached the proxy
    return got, counts


def test_proxy_faults_are_seeded_and_near_their_rates() -> None:
    rates = FaultRates(drop=0.1, corrupt=0.05, duplicate=0.05, delay=0.05, delay_s=0.005)
    got, c = _through_proxy(rates, seed=7)
    _, c2 = _through_proxy(rates, seed=7)
    # Same seed, same datagrams in the same order: the same fault decisions.
    assert c == c2
    # Each count is binomial(N, p) (corrupt/duplicate/delay after the drops: N(1 - 0.1)):
    # within 5 standard deviations.
    for key, n, p in (
        ("dropped", N, 0.1),
        ("corrupted", 0.9 * N, 0.05),
        ("duplicated", 0.9 * N, 0.05),
        ("delayed", 0.9 * N, 0.05),
    ):
        assert abs(c[key] - n * p) <= 5 * math.sqrt(n * p * (1 - p)), key
    assert len(got) == c["forwarded"]
    # Every corrupted datagram fails the CRC (a duplicated corrupted one fails twice).
    bad = 0
    tracker = SequenceTracker()
    for data in got:
        try:
            tracker.observe(decode(data).seq)
        except PacketError:
            bad += 1
    assert c["corrupted"] <= bad <= 2 * c["corrupted"]
    # Delayed datagrams arrive after newer ones; duplicates are recognised.
    assert tracker.late > 0 and tracker.duplicates > 0


def test_blackout_drops_everything() -> None:
    got, c = _through_proxy(FaultRates(), seed=0)
    assert c["forwarded"] == N == len(got) and c["dropped"] == 0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sink:
        sink.bind((LOOPBACK, 0))
        with FaultProxy(sink.getsockname()) as proxy:
            proxy.blackout(10.0)
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as src:
                for _ in range(20):
                    src.sendto(b"x", proxy.address)
            deadline = time.monotonic() + 10.0
            while proxy.counts()["to_device"]["blackout"] < 20 and time.monotonic() < deadline:
                time.sleep(0.01)
            assert proxy.counts()["to_device"] == {
                "received": 20,
                "forwarded": 0,
                "dropped": 0,
                "corrupted": 0,
                "duplicated": 0,
                "delayed": 0,
                "blackout": 20,
            }
    with pytest.raises(InputError, match="blackout"):
        FaultProxy((LOOPBACK, 9)).blackout(-1.0)
