"""A fault-injecting UDP proxy for the device link.

:class:`FaultProxy` sits between the controller and the device on 127.0.0.1 and, for each
datagram and independently in each direction, with seeded probabilities
(:class:`FaultRates`): **drops** it; or **corrupts** it (one byte XOR-ed with a random
non-zero value, which the CRC32 catches); **duplicates** it (sent twice); **delays** it by
``delay_s`` (so it arrives after newer packets: late). :meth:`FaultProxy.blackout` drops
everything for a while (a pulled cable).

The soak harness that runs recorded sessions through the proxy and compares what was
recorded with what the device sent (``docs/device.md``'s fault table) is
:mod:`soie.session.soak`.
"""

from __future__ import annotations

import contextlib
import heapq
import math
import select
import socket
import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from soie._errors import InputError
from soie.device.transport import ServingThread, datagrams, udp_socket

__all__ = ["FaultProxy", "FaultRates"]

_MAX_HELD = 100_000  # delayed datagrams in flight at most


@dataclass(frozen=True)
class FaultRates:
    """Per-datagram fault probabilities of :class:`FaultProxy` (each direction).

    Attributes
    ----------
    drop : float
        Probability that a datagram is dropped, in [0, 1].
    corrupt : float
        Probability that a (not dropped) datagram has one byte changed.
    duplicate : float
        Probability that a datagram is sent twice.
    delay : float
        Probability that a datagram is held back by ``delay_s``.
    delay_s : float
        The delay, s (>= 0). 0.005: five control periods, so it arrives late.
    """

    drop: float = 0.0
    corrupt: float = 0.0
    duplicate: float = 0.0
    delay: float = 0.0
    delay_s: float = 0.005

    def __post_init__(self) -> None:
        for name in ("drop", "corrupt", "duplicate", "delay"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and 0.0 <= v <= 1.0):
                raise InputError(f"fault rate {name} must be in [0, 1], got {v!r}")
            object.__setattr__(self, name, float(v))
        d = self.delay_s
        if not (isinstance(d, int | float) and math.isfinite(d) and 0.0 <= d <= 10.0):
            raise InputError(f"delay_s must be in [0, 10] s, got {d!r}")
        object.__setattr__(self, "delay_s", float(d))

    def to_dict(self) -> dict[str, float]:
        """Plain dict."""
        return asdict(self)


_COUNTS = ("received", "forwarded", "dropped", "corrupted", "duplicated", "delayed", "blackout")


class FaultProxy(ServingThread):
    """A UDP proxy on loopback that injects faults (see the module docstring).

    The controller sends to ``address``; the proxy forwards to ``upstream`` (the
    device) from a socket of its own and sends the device's replies back to the
    controller's address.

    Parameters
    ----------
    upstream : (str, int)
        The device's address.
    rates : FaultRates, optional
        Fault probabilities (none by default).
    seed : int
        Seed; each direction draws from its own spawned stream.
    host : str
        Address to listen on. ``127.0.0.1``.
    max_seconds : float
        The thread stops by itself after this long, s. 600.
    realtime : bool
        Forward under the SCHED_FIFO real-time policy (Linux, needs the privilege).

    Notes
    -----
    A context manager (starts the thread; stops it and closes the sockets on exit);
    ``serve`` forwards in the calling thread instead (the methods of
    :class:`soie.device.transport.ServingThread`).
    """

    def __init__(
        self,
        upstream: tuple[str, int],
        *,
        rates: FaultRates | None = None,
        seed: int = 0,
        host: str = "127.0.0.1",
        max_seconds: float = 600.0,
        realtime: bool = False,
    ) -> None:
        if not (math.isfinite(max_seconds) and max_seconds > 0):
            raise InputError(f"max_seconds must be > 0, got {max_seconds!r}")
        super().__init__("proxy", "soie-fault-proxy", realtime=realtime)
        self.rates = FaultRates() if rates is None else rates
        self.upstream = (str(upstream[0]), int(upstream[1]))
        self.max_seconds = float(max_seconds)
        front = udp_socket(host, 0, bind=True)
        try:
            back = udp_socket(host, 0, bind=True)
        except BaseException:
            front.close()
            raise
        self._front, self._back = front, back
        self.address: tuple[str, int] = front.getsockname()[:2]
        ss = np.random.SeedSequence(int(seed)).spawn(2)
        self._rng = {"to_device": np.random.default_rng(ss[0])}
        self._rng["to_controller"] = np.random.default_rng(ss[1])
        self._counts = {d: dict.fromkeys(_COUNTS, 0) for d in self._rng}
        self._held: list[tuple[int, int, str, bytes]] = []
        self._n_held = 0
        self._controller: Any = None
        self._blackout_until = 0

    @property
    def url(self) -> str:
        """``udp://HOST:PORT`` to give the controller."""
        return f"udp://{self.address[0]}:{self.address[1]}"

    def counts(self) -> dict[str, dict[str, int]]:
        """Per direction (``to_device``, ``to_controller``): datagrams received (taken in by
        the proxy), forwarded, dropped, corrupted, duplicated, delayed, and dropped in a
        blackout."""
        return {d: dict(c) for d, c in self._counts.items()}

    def blackout(self, seconds: float) -> None:
        """Drop every datagram, both ways, for ``seconds`` from now.

        Parameters
        ----------
        seconds : float
            Length of the blackout, s (>= 0).
        """
        if not (math.isfinite(seconds) and seconds >= 0):
            raise InputError(f"blackout needs a length >= 0 s, got {seconds!r}")
        self._blackout_until = time.perf_counter_ns() + round(seconds * 1e9)

    def _send(self, direction: str, data: bytes) -> None:
        try:
            if direction == "to_device":
                self._back.sendto(data, self.upstream)
            elif self._controller is not None:
                self._front.sendto(data, self._controller)
            else:
                return
            self._counts[direction]["forwarded"] += 1
        except OSError:
            pass  # nobody listening: the datagram is gone, as on a real network

    def _inject(self, direction: str, data: bytes, now: int) -> None:
        c = self._counts[direction]
        c["received"] += 1
        if now < self._blackout_until:
            c["blackout"] += 1
            return
        r = self.rates
        u = self._rng[direction].random(6)  # a fixed number of draws per datagram
        if u[0] < r.drop:
            c["dropped"] += 1
            return
        if u[1] < r.corrupt and data:
            pos = int(u[4] * len(data))
            flip = 1 + int(u[5] * 255)
            b = bytearray(data)
            b[pos] ^= flip
            data = bytes(b)
            c["corrupted"] += 1
        copies = 2 if u[2] < r.duplicate else 1
        if copies == 2:
            c["duplicated"] += 1
        if u[3] < r.delay and len(self._held) < _MAX_HELD:
            c["delayed"] += 1
            due = now + round(r.delay_s * 1e9)
            for _ in range(copies):
                self._n_held += 1
                heapq.heappush(self._held, (due, self._n_held, direction, data))
            return
        for _ in range(copies):
            self._send(direction, data)

    def _pump(self, sock: socket.socket, direction: str, now: int) -> None:
        for data, addr in datagrams(sock):
            if direction == "to_device":
                self._controller = addr
            self._inject(direction, data, now)

    def run(self, seconds: float | None) -> None:
        """Forward until ``stop``, ``seconds`` or ``max_seconds`` (the loop of ``serve``).

        Parameters
        ----------
        seconds : float, optional
            How long to run, s (at most ``max_seconds``).
        """
        limit = self.max_seconds if seconds is None else min(float(seconds), self.max_seconds)
        clock = time.perf_counter_ns
        end = clock() + round(limit * 1e9)
        socks = [self._front, self._back]
        while not self.stopping.is_set():
            now = clock()
            if now >= end:
                break
            while self._held and self._held[0][0] <= now:
                _, _, direction, data = heapq.heappop(self._held)
                self._send(direction, data)
            wait = 0.02
            if self._held:
                wait = min(wait, max(0.0, (self._held[0][0] - now) * 1e-9))
            ready, _, _ = select.select(socks, [], [], wait)
            now = clock()
            if self._front in ready:
                self._pump(self._front, "to_device", now)
            if self._back in ready:
                self._pump(self._back, "to_controller", now)

    def close(self) -> None:
        """Close both sockets (idempotent)."""
        for s in (self._front, self._back):
            with contextlib.suppress(OSError):
                s.close()
