"""What every end of the link shares: sockets, the datagram drain, the packet inbox and the
serving thread. Loopback only; every loop bounded."""

from __future__ import annotations

import socket
import threading
import time

import pytest

from soie._errors import InputError
from soie.device.packet import KIND_COMMAND, KIND_STATE, Packet, encode
from soie.device.transport import PacketInbox, ServingThread, datagrams, udp_socket

LOOPBACK = "127.0.0.1"


def _pair() -> tuple[socket.socket, socket.socket]:
    server = udp_socket(LOOPBACK, 0, bind=True)
    client = udp_socket(LOOPBACK, server.getsockname()[1], bind=False)
    return server, client


def _settle() -> None:
    time.sleep(0.02)  # loopback delivery is well under a millisecond


def test_udp_socket_binds_connects_and_refuses() -> None:
    server, client = _pair()
    try:
        assert server.getblocking() is False and client.getblocking() is False
        assert client.getpeername() == server.getsockname()
        with pytest.raises(InputError, match="cannot listen on"):
            udp_socket(LOOPBACK, server.getsockname()[1], bind=True)  # taken
        with pytest.raises(InputError, match="cannot resolve"):
            udp_socket("no-such-host.invalid", 9, bind=False)
    finally:
        server.close()
        client.close()


def test_datagrams_drains_what_is_waiting_up_to_the_limit() -> None:
    server, client = _pair()
    try:
        assert list(datagrams(server)) == []  # nothing waiting: returns at once
        for i in range(5):
            client.send(bytes([i]))
        _settle()
        got = list(datagrams(server, limit=3))
        assert [d for d, _ in got] == [b"\x00", b"\x01", b"\x02"]
        assert all(addr == client.getsockname() for _, addr in got)
        assert [d for d, _ in datagrams(server)] == [b"\x03", b"\x04"]
    finally:
        server.close()
        client.close()


def test_a_refused_receive_calls_on_error() -> None:
    # A connected socket whose peer is gone: the ICMP port unreachable of the send is
    # reported by the next receive (Linux).
    probe = udp_socket(LOOPBACK, 0, bind=True)
    port = probe.getsockname()[1]
    probe.close()
    client = udp_socket(LOOPBACK, port, bind=False)
    errors: list[int] = []
    try:
        client.send(b"x")
        _settle()
        assert list(datagrams(client, lambda: errors.append(1))) == []
    finally:
        client.close()
    assert errors in ([], [1])  # [1] where the stack reports it; never more than once


def test_the_inbox_checks_counts_and_orders() -> None:
    server, client = _pair()
    inbox = PacketInbox(KIND_COMMAND)
    try:
        for seq in (1, 2, 2, 4, 3):
            client.send(encode(Packet(KIND_COMMAND, seq)))
        client.send(encode(Packet(KIND_STATE, 5)))  # the wrong kind
        client.send(b"\x00" * 100)  # wrong magic and CRC
        _settle()
        got = [p.seq for p, _ in inbox.drain(server)]
        assert got == [1, 2, 4]
        assert (inbox.received, inbox.accepted, inbox.malformed) == (7, 3, 2)
        t = inbox.tracker
        assert (t.duplicates, t.late, t.lost) == (1, 1, 0)
        inbox.reset()
        assert (inbox.received, inbox.accepted, inbox.malformed, inbox.errors) == (0, 0, 0, 0)
        assert inbox.tracker.duplicates == 0
    finally:
        server.close()
        client.close()


class _Ticker(ServingThread):
    """Counts ticks until stopped; fails on request."""

    def __init__(self, fail: bool = False) -> None:
        super().__init__("ticker", "soie-test-ticker")
        self.ticks = 0
        self.closed = 0
        self.fail = fail

    def run(self, seconds: float | None) -> None:
        if self.fail:
            raise RuntimeError("boom")
        end = time.monotonic() + (5.0 if seconds is None else seconds)
        while not self.stopping.is_set() and time.monotonic() < end:
            self.ticks += 1
            self.stopping.wait(0.001)

    def close(self) -> None:
        self.closed += 1


def test_the_serving_thread_starts_stops_and_reports_its_error() -> None:
    with _Ticker() as t:
        assert any(th.name == "soie-test-ticker" for th in threading.enumerate())
        with pytest.raises(InputError, match="the ticker is already running"):
            t.start()
        end = time.monotonic() + 5.0
        while t.ticks == 0 and time.monotonic() < end:  # the thread may start late
            time.sleep(0.001)
    assert t.ticks > 0 and t.closed == 1
    t.serve(0.01)  # in the calling thread
    bad = _Ticker(fail=True).start()
    time.sleep(0.02)
    with pytest.raises(RuntimeError, match="boom"):
        bad.stop()
    bad.stop()  # the error is raised once
