"""What every end of the UDP link shares: its sockets, the datagram drain, the serving thread.

Three programs speak the link: the controller side (:class:`soie.device.udp.UdpDevice`),
the simulated Hi5 (:class:`soie.device.sim_server.SimHi5Server`) and the fault proxy
(:class:`soie.device.faults.FaultProxy`). Each reads its non-blocking sockets the same
way: every datagram waiting, at most :data:`MAX_DATAGRAMS` per call so one read or one
tick stays bounded (:func:`datagrams`); the two ends that decode packets also check,
count and order them the same way (:class:`PacketInbox`). The two that serve from a
thread of their own start, stop and report errors the same way (:class:`ServingThread`).
"""

from __future__ import annotations

import contextlib
import socket
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any, Self

from soie._errors import InputError
from soie.device.loop import realtime_policy
from soie.device.packet import Packet, PacketError, SequenceTracker, decode

__all__ = [
    "MAX_DATAGRAMS",
    "RECV_BYTES",
    "PacketInbox",
    "ServingThread",
    "datagrams",
    "udp_socket",
]

#: Datagrams read per drain at most: a bound on the work of one read or one tick.
MAX_DATAGRAMS = 4096
#: Receive buffer per datagram, bytes (a packet is 100).
RECV_BYTES = 2048


def udp_socket(host: str, port: int, *, bind: bool) -> socket.socket:
    """A non-blocking IPv4 UDP socket, bound to ``(host, port)`` or connected to it.

    Parameters
    ----------
    host : str
        An IPv4 address or a host name.
    port : int
        UDP port; with ``bind``, 0 picks a free one.
    bind : bool
        Listen on the address (a server) rather than connect to it (a client).

    Returns
    -------
    socket.socket

    Raises
    ------
    InputError
        When the host does not resolve or the address cannot be bound or reached.
    """
    try:
        infos = socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)
    except socket.gaierror as exc:
        raise InputError(f"cannot resolve udp host {host!r}: {exc}") from None
    addr = infos[0][4]
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        if bind:
            sock.bind(addr)
        else:
            sock.connect(addr)
    except OSError as exc:
        sock.close()
        verb = "listen on" if bind else "reach"
        raise InputError(f"cannot {verb} udp://{host}:{port}: {exc.strerror or exc}") from None
    sock.setblocking(False)
    return sock


def datagrams(
    sock: socket.socket,
    on_error: Callable[[], None] | None = None,
    limit: int = MAX_DATAGRAMS,
) -> Iterator[tuple[bytes, Any]]:
    """Every datagram waiting on a non-blocking socket, with its sender's address.

    Stops when the socket has nothing more, after ``limit`` datagrams, or at the first
    error the network stack reports (for example an ICMP port unreachable on a connected
    socket), which calls ``on_error`` once.

    Parameters
    ----------
    sock : socket.socket
        A non-blocking UDP socket.
    on_error : callable, optional
        Called without arguments when a receive fails.
    limit : int
        Datagrams at most. :data:`MAX_DATAGRAMS`.

    Yields
    ------
    (bytes, address)
        The datagram and where it came from.
    """
    for _ in range(limit):
        try:
            data, addr = sock.recvfrom(RECV_BYTES)
        except BlockingIOError:
            return
        except OSError:
            if on_error is not None:
                on_error()
            return
        yield data, addr


class PacketInbox:
    """Receives packets of one kind: checks, counts and orders them.

    Every datagram is decoded (length, CRC32, magic, version; :func:`soie.device.packet.decode`)
    and must be of ``kind``; a bad one is counted ``malformed`` and dropped. The sequence
    numbers of the rest go through a :class:`~soie.device.packet.SequenceTracker`: only new
    ones are passed on (``accepted``), duplicates and late ones are dropped and counted there.

    Parameters
    ----------
    kind : int
        The packet kind this end receives (:data:`~soie.device.packet.KIND_STATE` or
        :data:`~soie.device.packet.KIND_COMMAND`).

    Attributes
    ----------
    tracker : SequenceTracker
        Duplicates, late and lost sequence numbers.
    received, accepted, malformed, errors : int
        Datagrams received, new valid packets passed on, datagrams dropped as malformed,
        receives the network stack refused.
    """

    def __init__(self, kind: int) -> None:
        self.kind = int(kind)
        self.tracker = SequenceTracker()
        self.received = self.accepted = self.malformed = self.errors = 0

    def reset(self) -> None:
        """Zero the counters and forget the sequence history."""
        self.received = self.accepted = self.malformed = self.errors = 0
        self.tracker.reset()

    def counts(self) -> dict[str, int]:
        """The receiving counters, by their :class:`soie.device.udp.LinkStats` names.

        Returns
        -------
        dict
            ``received``, ``accepted``, ``malformed``, ``duplicates``, ``late``, ``lost``.
        """
        t = self.tracker
        return {
            "received": self.received,
            "accepted": self.accepted,
            "malformed": self.malformed,
            "duplicates": t.duplicates,
            "late": t.late,
            "lost": t.lost,
        }

    def _refused(self) -> None:
        self.errors += 1

    def drain(self, sock: socket.socket) -> Iterator[tuple[Packet, Any]]:
        """The new valid packets waiting on ``sock``, oldest first (see :func:`datagrams`).

        Parameters
        ----------
        sock : socket.socket
            The end's non-blocking socket.

        Yields
        ------
        (Packet, address)
            Each new packet of this inbox's kind and its sender.
        """
        tracker = self.tracker
        for data, addr in datagrams(sock, self._refused):
            self.received += 1
            try:
                p = decode(data)
            except PacketError:
                self.malformed += 1
                continue
            if p.kind != self.kind:
                self.malformed += 1
                continue
            if tracker.observe(p.seq) == "new":
                self.accepted += 1
                yield p, addr


class ServingThread:
    """Base of a loopback service that runs at its own pace in a background thread.

    A subclass implements :meth:`run` (serve until ``stopping`` is set or ``seconds``
    pass) and :meth:`close` (close its sockets). This class gives it :meth:`serve` (in the
    calling thread, under the SCHED_FIFO policy when ``realtime``), :meth:`start` and
    :meth:`stop` (a background thread; an error raised in it is raised again by
    :meth:`stop`) and the context manager (start on entry, stop on exit).

    Parameters
    ----------
    name : str
        What the service is, for messages (``"server"``, ``"proxy"``).
    thread_name : str
        Name of the background thread.
    realtime : bool
        Serve under the SCHED_FIFO real-time policy (Linux, needs the privilege; else as
        before), as :func:`soie.device.loop.run_loop` can.

    Attributes
    ----------
    stopping : threading.Event
        Set by :meth:`stop`; :meth:`run` returns soon after.
    """

    def __init__(self, name: str, thread_name: str, *, realtime: bool = False) -> None:
        self.name = str(name)
        self.thread_name = str(thread_name)
        self.realtime = bool(realtime)
        self.stopping = threading.Event()
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None
        self._ticks = self._missed = 0  # periods served and skipped by :meth:`paced`

    def paced(self, period_s: float, seconds: float, tick: Callable[[int], None]) -> None:
        """Call ``tick(now_ns)`` once per period until ``stopping`` or ``seconds`` pass.

        The deadlines are fixed from the start (no drift); periods the thread fell behind
        on are skipped, not caught up. ``_ticks`` and ``_missed`` count the periods served
        and skipped as it goes, so a subclass's statistics can be read while it serves.

        Parameters
        ----------
        period_s : float
            The period, s.
        seconds : float
            How long to serve, s.
        tick : callable
            Called with ``time.perf_counter_ns()`` at each period served.
        """
        period_ns = round(period_s * 1e9)
        clock = time.perf_counter_ns
        start = clock()
        end = start + round(seconds * 1e9)
        k = 0
        while not self.stopping.is_set():
            now = clock()
            if now >= end:
                break
            deadline = start + k * period_ns
            if deadline > now:
                self.stopping.wait((deadline - now) * 1e-9)
                now = clock()
            behind = (now - deadline) // period_ns
            if behind >= 1:
                k += behind
                self._missed += behind
            tick(now)
            self._ticks += 1
            k += 1

    def run(self, seconds: float | None) -> None:
        """Serve until ``stopping`` is set or ``seconds`` pass (the subclass's loop).

        Parameters
        ----------
        seconds : float, optional
            How long to serve, s; the subclass's own limit if None.
        """
        raise NotImplementedError

    def close(self) -> None:
        """Close the service's sockets (the subclass's; idempotent)."""
        raise NotImplementedError

    def is_open(self) -> bool:
        """Whether the service can still serve (its sockets are open)."""
        return True

    def serve(self, seconds: float | None = None) -> None:
        """Serve in the calling thread until :meth:`stop`, ``seconds`` or the service's limit.

        Parameters
        ----------
        seconds : float, optional
            How long to serve, s.
        """
        with realtime_policy(self.realtime):
            self.run(seconds)

    def _target(self) -> None:
        try:
            self.serve()
        except BaseException as exc:  # pragma: no cover - reported by stop()
            self._error = exc

    def start(self) -> Self:
        """Serve in a background thread; returns self."""
        if self._thread is not None:
            raise InputError(f"the {self.name} is already running")
        if not self.is_open():
            raise InputError(f"the {self.name} is closed")
        self.stopping.clear()
        self._thread = threading.Thread(target=self._target, name=self.thread_name, daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop the thread (waits up to ``timeout_s``) and close the sockets.

        Parameters
        ----------
        timeout_s : float
            How long to wait for the thread, s.
        """
        self.stopping.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None
        with contextlib.suppress(OSError):
            self.close()
        if self._error is not None:
            err, self._error = self._error, None
            raise err

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
