"""The controller side of a UDP link to a real-time rig: :class:`UdpDevice`.

Roles
-----
The **device** (a rig's real-time target, or :class:`soie.device.sim_server.SimHi5Server`)
runs its own 1 kHz clock. Every tick it applies the newest torque command, samples its
handle and sends one STATE packet (:mod:`soie.device.packet`) to the controller. The
**controller side** (:class:`UdpDevice`, a :class:`soie.device.loop.Device`) reads the
newest STATE at the start of each control cycle and sends one COMMAND after it. Each side
only ever uses the newest packet it has received.

Fault handling (the rules of ``docs/device.md``)
------------------------------------------------
On the controller side, every datagram is checked (length, CRC32, magic, version, kind):
a bad one is dropped and counted as ``malformed``. Sequence numbers sort the rest into
new, ``duplicates`` and ``late`` (out of order; dropped: a newer sample was already used),
and the gaps are counted as ``lost`` (:class:`soie.device.transport.PacketInbox`).
:meth:`UdpDevice.read` then returns the newest STATE only if it is **fresh**: received
within ``max_age_s`` (2 ms, the watchdog's longest period) and acknowledging one of the
last ``max_ack_lag`` commands sent (so a link that delays everything is caught too).
One missing packet is so bridged by the previous sample, as a 2 ms period would be. A
stale read returns NaN sensors (``stale_reads``): the controller's own watchdog
(:mod:`soie.control.safety`) then trips and commands 0 Nm, and recovers after 100 good
cycles. No other safety logic is added on this side. The device side's rules are in
:mod:`soie.device.sim_server`.

Sensing noise of the robot (the experiment's "noisy robot", SPEC §4) is added on the
controller side, to the target position (``own_bias_deg``, ``own_std_deg``); the
simulated server sends the true target.
"""

from __future__ import annotations

import math
import select
import socket
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from urllib.parse import urlsplit

import numpy as np

from soie._errors import InputError
from soie.control.controller import Sensors
from soie.device.packet import (
    FLAG_RESET,
    KIND_COMMAND,
    KIND_STATE,
    SEQ_MAX,
    TIME_NS_MAX,
    Packet,
    encode,
)
from soie.device.transport import PacketInbox, udp_socket
from soie.model import DEG_PER_RAD

__all__ = [
    "NAN_SENSORS",
    "LinkStats",
    "UdpDevice",
    "parse_udp_url",
]

#: What :meth:`UdpDevice.read` returns without fresh data: the watchdog trips on it.
NAN_SENSORS = Sensors(math.nan, math.nan, math.nan, math.nan, math.nan, math.nan)


def parse_udp_url(url: str) -> tuple[str, int]:
    """Host and port of ``udp://HOST:PORT``.

    Parameters
    ----------
    url : str
        For example ``udp://127.0.0.1:9870``; an IPv4 address or a host name.

    Returns
    -------
    (str, int)

    Raises
    ------
    InputError
        For another scheme, a missing host or a port outside 1..65535.
    """
    parts = urlsplit(str(url))
    if parts.scheme != "udp" or not parts.netloc:
        raise InputError(f"device {url!r} is not udp://HOST:PORT")
    try:
        port = parts.port
    except ValueError:
        port = None
    if not parts.hostname or port is None or not 1 <= port <= 65535:
        raise InputError(f"device {url!r} needs a host and a port 1..65535: udp://HOST:PORT")
    if parts.path not in ("", "/") or parts.query or parts.fragment:
        raise InputError(f"device {url!r} has extra parts: use udp://HOST:PORT")
    return parts.hostname, port


@dataclass(frozen=True)
class LinkStats:
    """Counters of one receiving end of the link (since the last reset).

    Attributes
    ----------
    sent : int
        Packets sent.
    received : int
        Datagrams received.
    accepted : int
        Valid, new packets (used).
    malformed : int
        Datagrams dropped for their length, CRC, magic, version or kind.
    duplicates : int
        Packets whose seq was already received.
    late : int
        Packets that arrived after a newer one (dropped).
    lost : int
        Sequence numbers never received.
    stale_reads : int
        Reads without fresh data, answered with NaN sensors (controller side).
    held_reads : int
        Reads that reused the previous, still fresh sample (controller side).
    send_errors : int
        Sends or receives refused by the network stack (e.g. nobody listening).
    """

    sent: int = 0
    received: int = 0
    accepted: int = 0
    malformed: int = 0
    duplicates: int = 0
    late: int = 0
    lost: int = 0
    stale_reads: int = 0
    held_reads: int = 0
    send_errors: int = 0

    def to_dict(self) -> dict[str, int]:
        """Plain dict of the counters."""
        return asdict(self)


class UdpDevice:
    """The controller side of the UDP link: a :class:`soie.device.loop.Device`.

    Parameters
    ----------
    host : str
        The device's address (``127.0.0.1`` for the simulated server on this machine).
    port : int
        The device's UDP port.
    own_bias_deg, own_std_deg : float
        Sensing noise added to the target position on each read: bias and std, deg.
    rng : numpy.random.Generator, optional
        Source of that noise; ``default_rng(0)`` if None.
    max_age_s : float
        A sample older than this (since it was received) is stale, s. 0.002.
    max_ack_lag : int
        A sample acknowledging a command more than this many commands back is stale. 3.
    wait_s : float
        When no new sample has come since the previous read, wait up to this long for one
        before reusing the previous sample, s. 0.0005: half a control period, so that a
        sample due just after the cycle's start is not missed (the device's clock and the
        controller's drift in phase).
    timeout_s : float
        How long :meth:`start_trial` waits for the device to answer, s. 1.
    clock : callable, optional
        Monotonic clock in integer ns (:func:`time.perf_counter_ns`); for tests.

    Notes
    -----
    Use as a context manager, or call :meth:`close`. Call :meth:`start_trial` before a
    control loop: it resets the device and waits for its first samples.
    """

    def __init__(
        self,
        host: str,
        port: int,
        *,
        own_bias_deg: float = 0.0,
        own_std_deg: float = 0.0,
        rng: np.random.Generator | None = None,
        max_age_s: float = 0.002,
        max_ack_lag: int = 3,
        wait_s: float = 0.0005,
        timeout_s: float = 1.0,
        clock: Callable[[], int] = time.perf_counter_ns,
    ) -> None:
        if not (math.isfinite(max_age_s) and max_age_s > 0):
            raise InputError(f"max_age_s must be > 0, got {max_age_s!r}")
        if isinstance(max_ack_lag, bool) or not isinstance(max_ack_lag, int) or max_ack_lag < 0:
            raise InputError(f"max_ack_lag must be an integer >= 0, got {max_ack_lag!r}")
        if not (math.isfinite(timeout_s) and timeout_s > 0):
            raise InputError(f"timeout_s must be > 0, got {timeout_s!r}")
        if not (math.isfinite(wait_s) and 0 <= wait_s < max_age_s):
            raise InputError(f"wait_s must be >= 0 and below max_age_s, got {wait_s!r}")
        self._wait_s = float(wait_s)
        self.host = str(host)
        self.port = int(port)
        self._clock = clock
        self._max_age_ns = round(max_age_s * 1e9)
        self._max_ack_lag = max_ack_lag
        self.timeout_s = float(timeout_s)
        self.set_sensing_noise(own_bias_deg, own_std_deg, rng)
        self._sock: socket.socket | None = udp_socket(self.host, self.port, bind=False)
        self._inbox = PacketInbox(KIND_STATE)
        self._cmd_seq = 0
        self._latest: Packet | None = None
        self._latest_rx = 0
        self._used_seq = -1
        self.last_packet: Packet | None = None
        self.last_valid = False
        self._zero_stats()

    @property
    def url(self) -> str:
        """``udp://HOST:PORT`` of the device."""
        return f"udp://{self.host}:{self.port}"

    def _zero_stats(self) -> None:
        self._sent = self._stale = self._held = self._send_errors = 0
        self._inbox.reset()

    def set_sensing_noise(
        self, bias_deg: float, std_deg: float, rng: np.random.Generator | None = None
    ) -> None:
        """Set the sensing noise added to the target position.

        Parameters
        ----------
        bias_deg, std_deg : float
            Bias and per-read std, deg (std >= 0).
        rng : numpy.random.Generator, optional
            Source of the noise; ``default_rng(0)`` if None.
        """
        if not (math.isfinite(bias_deg) and math.isfinite(std_deg) and std_deg >= 0):
            raise InputError("sensing noise needs a finite bias and a finite std >= 0 (deg)")
        self._bias = float(bias_deg) / DEG_PER_RAD
        self._std = float(std_deg) / DEG_PER_RAD
        self._rng = np.random.default_rng(0) if rng is None else rng
        self._noise: list[float] = []
        self._ni = 0

    def _nu(self) -> float:
        if self._std == 0.0:
            return self._bias
        if self._ni >= len(self._noise):
            self._noise = self._rng.normal(self._bias, self._std, 4096).tolist()
            self._ni = 0
        v = self._noise[self._ni]
        self._ni += 1
        return v

    def stats(self) -> LinkStats:
        """The counters since the last :meth:`reset_stats` or :meth:`start_trial`."""
        return LinkStats(
            sent=self._sent,
            stale_reads=self._stale,
            held_reads=self._held,
            send_errors=self._send_errors + self._inbox.errors,
            **self._inbox.counts(),
        )

    def reset_stats(self) -> None:
        """Zero the counters and forget the sequence history."""
        self._zero_stats()
        self._latest = None
        self._used_seq = -1

    # ------------------------------------------------------------------ the link
    def _send(self, torque_Nm: float, flags: int) -> None:
        sock = self._require()
        self._cmd_seq = (self._cmd_seq + 1) & SEQ_MAX
        latest = self._latest
        data = encode(
            Packet(
                KIND_COMMAND,
                self._cmd_seq,
                0 if latest is None else latest.seq,
                self._clock() & TIME_NS_MAX,
                flags,
                motor_torque_Nm=float(torque_Nm),
            )
        )
        try:
            sock.send(data)
            self._sent += 1
        except OSError:
            self._send_errors += 1

    def _drain(self, now: int) -> None:
        for p, _ in self._inbox.drain(self._require()):
            self._latest = p
            self._latest_rx = now

    def _require(self) -> socket.socket:
        if self._sock is None:
            raise InputError(f"the link to {self.url} is closed")
        return self._sock

    def start_trial(self, timeout_s: float | None = None) -> None:
        """Reset the device (a new trial) and wait for its first sample after the reset.

        Zeroes the counters. Sends reset commands (0 Nm) every millisecond until a STATE
        acknowledging one arrives.

        Parameters
        ----------
        timeout_s : float, optional
            How long to wait, s; the constructor's ``timeout_s`` if None.

        Raises
        ------
        InputError
            When nothing answers in time.
        """
        wait_s = self.timeout_s if timeout_s is None else float(timeout_s)
        first_reset = self.begin_reset()
        end = time.monotonic() + wait_s
        while time.monotonic() < end:
            self.send_reset()
            time.sleep(0.001)
            if self.reset_acknowledged(first_reset):
                return
        raise InputError(
            f"no answer from the device at {self.url} within {wait_s:g} s: is it running?"
        )

    def begin_reset(self) -> int:
        """Zero the counters for a reset; the seq the first reset command will have.

        The steps of :meth:`start_trial`, for a caller that resets several links at once
        (:class:`soie.device.two_handles.PairDevice`): :meth:`begin_reset`, then
        :meth:`send_reset` every millisecond until :meth:`reset_acknowledged`.

        Returns
        -------
        int
            The seq of the next command sent.
        """
        self.reset_stats()
        return self._cmd_seq + 1

    def send_reset(self) -> None:
        """Send one reset command (0 Nm, ``FLAG_RESET``)."""
        self._send(0.0, FLAG_RESET)

    def reset_acknowledged(self, first_reset: int) -> bool:
        """Whether a STATE acknowledging a reset since ``first_reset`` has come.

        On True the counters start now, with that sample as the newest.

        Parameters
        ----------
        first_reset : int
            :meth:`begin_reset`'s seq.
        """
        self._drain(self._clock())
        p = self._latest
        if p is not None and p.flags & FLAG_RESET and p.ack >= first_reset:
            self._zero_stats()
            self._inbox.tracker.observe(p.seq)
            self._latest_rx = self._clock()
            self._used_seq = -1
            return True
        return False

    def read(self) -> Sensors:
        """The newest fresh sample, with sensing noise on the target; NaN sensors if stale.

        Returns
        -------
        soie.control.Sensors
            SI units. All NaN when no fresh sample is at hand (module docstring).
        """
        now = self._clock()
        self._drain(now)
        p = self._latest
        if self._wait_s > 0 and (p is None or p.seq == self._used_seq):
            sock = self._require()
            ready, _, _ = select.select([sock], [], [], self._wait_s)
            if ready:
                now = self._clock()
                self._drain(now)
                p = self._latest
        if (
            p is None
            or now - self._latest_rx > self._max_age_ns
            or self._cmd_seq - p.ack > self._max_ack_lag
        ):
            self._stale += 1
            self.last_packet = None
            self.last_valid = False
            return NAN_SENSORS
        if p.seq == self._used_seq:
            self._held += 1
        self._used_seq = p.seq
        self.last_packet = p
        self.last_valid = True
        return Sensors(
            p.angle_rad,
            p.velocity_rad_s,
            p.interaction_torque_Nm,
            p.target_rad + self._nu(),
            p.target_velocity_rad_s,
            p.target_acceleration_rad_s2,
        )

    def write(self, torque_Nm: float) -> None:
        """Send one torque command, Nm.

        Parameters
        ----------
        torque_Nm : float
            Motor torque to apply, Nm (the device clips it at its motor limit).
        """
        self._send(torque_Nm, 0)

    def close(self) -> None:
        """Close the socket (idempotent)."""
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def __enter__(self) -> UdpDevice:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
