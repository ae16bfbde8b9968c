"""A UDP link to a real-time rig: the controller-side device and a simulated Hi5 server.

Roles
-----
The **device** (a rig's real-time target, or :class:`SimHi5Server`) runs its own 1 kHz
clock. Every tick it applies the newest torque command, samples its handle and sends one
STATE packet (:mod:`soie.device.packet`) to the controller. The **controller side**
(:class:`UdpDevice`, a :class:`soie.rt.Device`) reads the newest STATE at the start of each
control cycle and sends one COMMAND after it. Each side only ever uses the newest packet it
has received.

Fault handling (the rules of ``docs/device.md``)
------------------------------------------------
On the controller side, every datagram is checked (length, CRC32, magic, version, kind):
a bad one is dropped and counted as ``malformed``. Sequence numbers sort the rest into
new, ``duplicates`` and ``late`` (out of order; dropped: a newer sample was already used),
and the gaps are counted as ``lost`` (:class:`soie.device.packet.SequenceTracker`).
:meth:`UdpDevice.read` then returns the newest STATE only if it is **fresh**: received
within ``max_age_s`` (2 ms, the watchdog's longest period) and acknowledging one of the
last ``max_ack_lag`` commands sent (so a link that delays everything is caught too).
One missing packet is so bridged by the previous sample, as a 2 ms period would be. A
stale read returns NaN sensors (``stale_reads``): the controller's own watchdog
(:mod:`soie.control.safety`) then trips and commands 0 Nm, and recovers after 100 good
cycles. No other safety logic is added on this side.

On the device side, commands go through the same checks. The motor applies the newest
command while it is at most ``command_timeout_s`` old, else 0 Nm (``FLAG_MOTOR_OFF``); a
NaN command is applied as 0 Nm. With no command for ``stream_timeout_s`` (0.5 s) the
device stops streaming until the next one. A COMMAND with ``FLAG_RESET`` (its rising
edge) starts a new trial: the simulated handle is put on the target at a new start phase.

Sensing noise of the robot (the experiment's "noisy robot", SPEC §4) is added on the
controller side, to the target position (``own_bias_deg``, ``own_std_deg``); the
simulated server sends the true target.
"""

from __future__ import annotations

import contextlib
import math
import select
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from types import TracebackType
from typing import Any
from urllib.parse import urlsplit

import numpy as np

from soie._errors import InputError
from soie.control.controller import Sensors
from soie.device.packet import (
    FLAG_MOTOR_OFF,
    FLAG_RESET,
    FLAG_SATURATED,
    KIND_COMMAND,
    KIND_STATE,
    Packet,
    PacketError,
    SequenceTracker,
    decode,
    encode,
)
from soie.model import DEG_PER_RAD
from soie.sim.hi5 import SPRING_NM_PER_RAD, Hi5Params, SimDevice
from soie.sim.target import HUMAN_ROBOT_TARGET, TargetSpec

__all__ = [
    "NAN_SENSORS",
    "LinkStats",
    "ServerStats",
    "SimHi5Server",
    "UdpDevice",
    "parse_udp_url",
]

#: What :meth:`UdpDevice.read` returns without fresh data: the watchdog trips on it.
NAN_SENSORS = Sensors(math.nan, math.nan, math.nan, math.nan, math.nan, math.nan)
_MAX_DATAGRAMS = 4096  # per drain: a bound on the work of one read or one tick
_RECV_BYTES = 2048
_UINT32 = 0xFFFFFFFF
_UINT64 = 0xFFFFFFFFFFFFFFFF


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


def _udp_socket(host: str, port: int, *, bind: bool) -> socket.socket:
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


class UdpDevice:
    """The controller side of the UDP link: a :class:`soie.rt.Device`.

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
        self._sock: socket.socket | None = _udp_socket(self.host, self.port, bind=False)
        self._tracker = SequenceTracker()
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
        self._sent = self._received = self._accepted = self._malformed = 0
        self._stale = self._held = self._send_errors = 0
        self._tracker.reset()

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
        t = self._tracker
        return LinkStats(
            sent=self._sent,
            received=self._received,
            accepted=self._accepted,
            malformed=self._malformed,
            duplicates=t.duplicates,
            late=t.late,
            lost=t.lost,
            stale_reads=self._stale,
            held_reads=self._held,
            send_errors=self._send_errors,
        )

    def reset_stats(self) -> None:
        """Zero the counters and forget the sequence history."""
        self._zero_stats()
        self._latest = None
        self._used_seq = -1

    # ------------------------------------------------------------------ the link
    def _send(self, torque_Nm: float, flags: int) -> None:
        sock = self._require()
        self._cmd_seq = (self._cmd_seq + 1) & _UINT32
        latest = self._latest
        data = encode(
            Packet(
                KIND_COMMAND,
                self._cmd_seq,
                0 if latest is None else latest.seq,
                self._clock() & _UINT64,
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
        sock = self._require()
        tracker = self._tracker
        for _ in range(_MAX_DATAGRAMS):
            try:
                data = sock.recv(_RECV_BYTES)
            except BlockingIOError:
                return
            except OSError:  # e.g. ICMP port unreachable reported on a connected socket
                self._send_errors += 1
                return
            self._received += 1
            try:
                p = decode(data)
            except PacketError:
                self._malformed += 1
                continue
            if p.kind != KIND_STATE:
                self._malformed += 1
                continue
            if tracker.observe(p.seq) == "new":
                self._accepted += 1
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
        self.reset_stats()
        first_reset = self._cmd_seq + 1
        end = time.monotonic() + wait_s
        while time.monotonic() < end:
            self._send(0.0, FLAG_RESET)
            time.sleep(0.001)
            self._drain(self._clock())
            p = self._latest
            if p is not None and p.flags & FLAG_RESET and p.ack >= first_reset:
                # Reset acknowledged: counters start now, with this sample as the newest.
                self._zero_stats()
                self._tracker.observe(p.seq)
                self._latest_rx = self._clock()
                self._used_seq = -1
                return
        raise InputError(
            f"no answer from the device at {self.url} within {wait_s:g} s: is it running?"
        )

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

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


# ------------------------------------------------------------------------------ the server


@dataclass(frozen=True)
class ServerStats:
    """Counters of :class:`SimHi5Server`.

    Attributes
    ----------
    ticks : int
        1 kHz ticks run (idle ones included).
    missed_ticks : int
        Ticks skipped because the thread woke more than a period late.
    states_sent : int
        STATE packets sent.
    motor_off_ticks : int
        Streaming ticks that applied 0 Nm for want of a fresh command.
    resets : int
        Trials started (rising edges of FLAG_RESET).
    commands : LinkStats
        The command side's counters (received, accepted, malformed, duplicates, late, lost).
    """

    ticks: int
    missed_ticks: int
    states_sent: int
    motor_off_ticks: int
    resets: int
    commands: LinkStats

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict."""
        return asdict(self)


class SimHi5Server:
    """A simulated Hi5 handle served over UDP at 1 kHz (see the module docstring).

    The handle is :class:`soie.sim.hi5.SimDevice` (exact zero-order-hold step, motor
    saturation, torque sensor range) on the virtual spring to a partner that follows the
    target; each reset draws the target's start phase from ``seed``'s stream.

    Parameters
    ----------
    host : str
        Address to listen on. ``127.0.0.1``.
    port : int
        UDP port; 0 picks a free one (see ``address``).
    hi5 : Hi5Params, optional
        The handle (paper defaults).
    target : TargetSpec
        The target of every trial (the human-robot multisine by default).
    spring_Nm_per_rad : float
        Virtual spring to the partner, Nm/rad. 17.2.
    seed : int
        Seed of the start phases.
    period_s : float
        Tick period, s. 0.001 (1 kHz).
    command_timeout_s : float
        Commands older than this are not applied (0 Nm), s. 0.003.
    stream_timeout_s : float
        Streaming stops this long after the last command, s. 0.5.
    max_seconds : float
        The serving thread stops by itself after this long, s. 600.
    log_states : bool
        Keep every STATE sent (:meth:`state_log`), for checks of what was recorded.
    realtime : bool
        Serve under the SCHED_FIFO real-time policy (Linux, needs the privilege; else as
        before), as :func:`soie.rt.run_loop` can.

    Notes
    -----
    A context manager: ``with SimHi5Server() as srv:`` starts the thread and stops and
    closes it on exit. :meth:`serve` runs it in the calling thread instead.
    """

    def __init__(
        self,
        *,
        host: str = "127.0.0.1",
        port: int = 0,
        hi5: Hi5Params | None = None,
        target: TargetSpec = HUMAN_ROBOT_TARGET,
        spring_Nm_per_rad: float = SPRING_NM_PER_RAD,
        seed: int = 0,
        period_s: float = 0.001,
        command_timeout_s: float = 0.003,
        stream_timeout_s: float = 0.5,
        max_seconds: float = 600.0,
        log_states: bool = False,
        realtime: bool = False,
    ) -> None:
        for name, v in (
            ("period_s", period_s),
            ("command_timeout_s", command_timeout_s),
            ("stream_timeout_s", stream_timeout_s),
            ("max_seconds", max_seconds),
        ):
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise InputError(f"{name} must be a number > 0, got {v!r}")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise InputError(f"seed must be an integer >= 0, got {seed!r}")
        self.hi5 = Hi5Params() if hi5 is None else hi5
        self.target = target
        self.spring = float(spring_Nm_per_rad)
        self.period_s = float(period_s)
        self.max_seconds = float(max_seconds)
        self._cmd_timeout_ns = round(command_timeout_s * 1e9)
        self._stream_timeout_ns = round(stream_timeout_s * 1e9)
        self._rng = np.random.default_rng(np.random.SeedSequence(seed))
        self._sock: socket.socket | None = _udp_socket(host, int(port), bind=True)
        self.address: tuple[str, int] = self._sock.getsockname()[:2]
        self._device = self._new_device()
        self._tracker = SequenceTracker()
        self._client: Any = None
        self._cmd: Packet | None = None
        self._cmd_rx = 0
        self._in_reset = False
        self._state_seq = 0
        self._ticks = self._missed = self._sent = self._motor_off = self._resets = 0
        self._received = self._accepted = self._malformed = self._send_errors = 0
        self._log_states = bool(log_states)
        self.realtime = bool(realtime)
        self._log: dict[int, tuple[float, ...]] = {}
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None

    @property
    def url(self) -> str:
        """``udp://HOST:PORT`` to give the controller."""
        return f"udp://{self.address[0]}:{self.address[1]}"

    def _new_device(self) -> SimDevice:
        return SimDevice(
            self.hi5,
            target=self.target.draw(self._rng),
            spring_Nm_per_rad=self.spring,
            own_bias_deg=0.0,
            own_std_deg=0.0,
            rng=self._rng,
        )

    def stats(self) -> ServerStats:
        """The counters so far."""
        t = self._tracker
        return ServerStats(
            ticks=self._ticks,
            missed_ticks=self._missed,
            states_sent=self._sent,
            motor_off_ticks=self._motor_off,
            resets=self._resets,
            commands=LinkStats(
                sent=self._sent,
                received=self._received,
                accepted=self._accepted,
                malformed=self._malformed,
                duplicates=t.duplicates,
                late=t.late,
                lost=t.lost,
                send_errors=self._send_errors,
            ),
        )

    def state_log(self) -> dict[int, tuple[float, ...]]:
        """Every STATE sent, by seq: its nine float fields (needs ``log_states=True``)."""
        return dict(self._log)

    # ------------------------------------------------------------------ serving
    def _tick(self, now: int) -> None:
        sock = self._sock
        assert sock is not None
        tracker = self._tracker
        for _ in range(_MAX_DATAGRAMS):
            try:
                data, addr = sock.recvfrom(_RECV_BYTES)
            except BlockingIOError:
                break
            except OSError:
                self._send_errors += 1
                break
            self._received += 1
            try:
                p = decode(data)
            except PacketError:
                self._malformed += 1
                continue
            if p.kind != KIND_COMMAND:
                self._malformed += 1
                continue
            if tracker.observe(p.seq) != "new":
                continue
            self._accepted += 1
            self._client = addr
            self._cmd = p
            self._cmd_rx = now
            reset = bool(p.flags & FLAG_RESET)
            if reset and not self._in_reset:
                self._device = self._new_device()
                self._resets += 1
            self._in_reset = reset
        cmd = self._cmd
        if cmd is None or self._client is None or now - self._cmd_rx > self._stream_timeout_ns:
            return
        flags = FLAG_RESET if self._in_reset else 0
        u = cmd.motor_torque_Nm
        if now - self._cmd_rx > self._cmd_timeout_ns or u - u != 0.0:
            u = 0.0
            flags |= FLAG_MOTOR_OFF
            self._motor_off += 1
        m = self.hi5.motor_max_torque_Nm
        if u > m or u < -m:
            u = m if u > m else -m
            flags |= FLAG_SATURATED
        dev = self._device
        s = dev.read()
        assert s.target_velocity_rad_s is not None and s.target_acceleration_rad_s2 is not None
        self._state_seq = (self._state_seq + 1) & _UINT32
        p = Packet(
            KIND_STATE,
            self._state_seq,
            cmd.seq,
            round(dev.time_s * 1e9),
            flags,
            s.angle_rad,
            s.velocity_rad_s,
            s.interaction_torque_Nm,
            u,
            s.target_rad,
            s.target_velocity_rad_s,
            s.target_acceleration_rad_s2,
            s.target_rad,  # the simulated partner moves exactly on the target
            s.target_velocity_rad_s,
        )
        try:
            sock.sendto(encode(p), self._client)
            self._sent += 1
        except OSError:
            self._send_errors += 1
        if self._log_states and len(self._log) < 5_000_000:
            self._log[p.seq] = p.values
        dev.write(u)

    def serve(self, seconds: float | None = None) -> None:
        """Serve in the calling thread until :meth:`stop`, ``seconds`` or ``max_seconds``.

        Parameters
        ----------
        seconds : float, optional
            How long to serve, s (at most ``max_seconds``).
        """
        from soie.rt import realtime_policy

        with realtime_policy(self.realtime):
            self._serve(seconds)

    def _serve(self, seconds: float | None) -> None:
        limit = self.max_seconds if seconds is None else min(float(seconds), self.max_seconds)
        period_ns = round(self.period_s * 1e9)
        clock = time.perf_counter_ns
        start = clock()
        end = start + round(limit * 1e9)
        k = 0
        while not self._stop.is_set():
            now = clock()
            if now >= end:
                break
            deadline = start + k * period_ns
            if deadline > now:
                self._stop.wait((deadline - now) * 1e-9)
                now = clock()
            behind = (now - deadline) // period_ns
            if behind >= 1:
                k += behind
                self._missed += behind
            self._tick(now)
            self._ticks += 1
            k += 1

    def _run(self) -> None:
        try:
            self.serve()
        except BaseException as exc:  # pragma: no cover - reported by stop()
            self._error = exc

    def start(self) -> SimHi5Server:
        """Serve in a background thread; returns self."""
        if self._thread is not None:
            raise InputError("the server is already running")
        self._require()
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="soie-sim-hi5", daemon=True)
        self._thread.start()
        return self

    def _require(self) -> socket.socket:
        if self._sock is None:
            raise InputError("the server is closed")
        return self._sock

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop the thread (waits up to ``timeout_s``) and close the socket.

        Parameters
        ----------
        timeout_s : float
            How long to wait for the thread, s.
        """
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None
        if self._sock is not None:
            with contextlib.suppress(OSError):
                self._sock.close()
            self._sock = None
        if self._error is not None:
            err, self._error = self._error, None
            raise err

    def __enter__(self) -> SimHi5Server:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()
