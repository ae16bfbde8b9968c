"""A simulated Hi5 handle served over UDP at 1 kHz: the device side of the link.

:class:`SimHi5Server` speaks the protocol a rig's real-time target speaks
(``docs/device.md``), so the controller side (:class:`soie.device.udp.UdpDevice`) can be
tried on one machine: ``soie udp-sim-server``.

Device-side rules
-----------------
Every tick (its own 1 kHz clock) the server reads every waiting COMMAND through the same
checks as the controller side (length, CRC32, magic, version, kind; sequence numbers:
:class:`soie.device.transport.PacketInbox`), applies the newest, samples its handle and
sends one STATE to the address of the newest command. The motor applies the newest
command while it is at most ``command_timeout_s`` old, else 0 Nm (``FLAG_MOTOR_OFF``); a
NaN command is applied as 0 Nm. With no command for ``stream_timeout_s`` (0.5 s) the
device stops streaming until the next one. A COMMAND with ``FLAG_RESET`` (its rising
edge) starts a new trial: the simulated handle is put on the target at a new start phase.
The simulated partner's angle is the target's during a trial (the target's duration from a
reset) and 0 (the centre) before the first reset and between trials. The server sends the
true target; the robot's sensing noise is added on the controller
side.
"""

from __future__ import annotations

import math
import socket
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from soie._errors import InputError
from soie.device.packet import (
    FLAG_MOTOR_OFF,
    FLAG_RESET,
    FLAG_SATURATED,
    KIND_COMMAND,
    KIND_STATE,
    SEQ_MAX,
    Packet,
    encode,
)
from soie.device.transport import PacketInbox, ServingThread, udp_socket
from soie.device.udp import LinkStats
from soie.sim.hi5 import SPRING_NM_PER_RAD, Hi5Params, SimDevice
from soie.sim.target import HUMAN_ROBOT_TARGET, TargetSpec

__all__ = ["ServerStats", "SimHi5Server", "check_server_settings"]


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


def check_server_settings(*, seed: object, **seconds: object) -> None:
    """Refuse a simulated server's settings that are not numbers > 0 s, or a bad seed.

    Parameters
    ----------
    seed : int
        Must be an integer >= 0.
    **seconds : float
        The timing settings by name (``period_s``, ``command_timeout_s``, ...), s.

    Raises
    ------
    InputError
        Naming the first bad setting.
    """
    for name, v in seconds.items():
        if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
            raise InputError(f"{name} must be a number > 0, got {v!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")


class SimHi5Server(ServingThread):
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
        before), as :func:`soie.device.loop.run_loop` can.

    Notes
    -----
    A context manager: ``with SimHi5Server() as srv:`` starts the thread and stops and
    closes it on exit. ``serve`` runs it in the calling thread instead (the methods of
    :class:`soie.device.transport.ServingThread`).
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
        check_server_settings(
            period_s=period_s,
            command_timeout_s=command_timeout_s,
            stream_timeout_s=stream_timeout_s,
            max_seconds=max_seconds,
            seed=seed,
        )
        super().__init__("server", "soie-sim-hi5", realtime=realtime)
        self.hi5 = Hi5Params() if hi5 is None else hi5
        self.target = target
        self.spring = float(spring_Nm_per_rad)
        self.period_s = float(period_s)
        self.max_seconds = float(max_seconds)
        self._cmd_timeout_ns = round(command_timeout_s * 1e9)
        self._stream_timeout_ns = round(stream_timeout_s * 1e9)
        self._rng = np.random.default_rng(np.random.SeedSequence(seed))
        self._sock: socket.socket | None = udp_socket(host, int(port), bind=True)
        self.address: tuple[str, int] = self._sock.getsockname()[:2]
        self._device = self._new_device()
        self._inbox = PacketInbox(KIND_COMMAND)
        self._client: Any = None
        self._cmd: Packet | None = None
        self._cmd_rx = 0
        self._in_reset = False
        self._state_seq = 0
        self._ticks = self._missed = self._sent = self._motor_off = self._resets = 0
        self._send_errors = 0
        self._log_states = bool(log_states)
        self._log: dict[int, tuple[float, ...]] = {}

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
        return ServerStats(
            ticks=self._ticks,
            missed_ticks=self._missed,
            states_sent=self._sent,
            motor_off_ticks=self._motor_off,
            resets=self._resets,
            commands=LinkStats(
                sent=self._sent,
                send_errors=self._send_errors + self._inbox.errors,
                **self._inbox.counts(),
            ),
        )

    def state_log(self) -> dict[int, tuple[float, ...]]:
        """Every STATE sent, by seq: its nine float fields (needs ``log_states=True``)."""
        return dict(self._log)

    # ------------------------------------------------------------------ serving
    def _tick(self, now: int) -> None:
        sock = self._sock
        assert sock is not None
        for p, addr in self._inbox.drain(sock):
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
        self._state_seq = (self._state_seq + 1) & SEQ_MAX
        # The simulated partner moves exactly on the target during a trial (from a reset,
        # for the target's duration) and holds the centre between trials, as a participant
        # bringing the cursor to the start position (reported only: the spring's partner
        # is the target throughout).
        if self._resets and dev.time_s <= self.target.duration_s:
            partner, partner_v = s.target_rad, s.target_velocity_rad_s
        else:
            partner, partner_v = 0.0, 0.0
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
            partner,
            partner_v,
        )
        try:
            sock.sendto(encode(p), self._client)
            self._sent += 1
        except OSError:
            self._send_errors += 1
        if self._log_states and len(self._log) < 5_000_000:
            self._log[p.seq] = p.values
        dev.write(u)

    def run(self, seconds: float | None) -> None:
        """Serve at 1 kHz until ``stop``, ``seconds`` or ``max_seconds`` (the loop of ``serve``).

        Parameters
        ----------
        seconds : float, optional
            How long to serve, s (at most ``max_seconds``).
        """
        limit = self.max_seconds if seconds is None else min(float(seconds), self.max_seconds)
        self.paced(self.period_s, limit, self._tick)

    def is_open(self) -> bool:
        """Whether the socket is still open."""
        return self._sock is not None

    def close(self) -> None:
        """Close the socket (idempotent)."""
        sock, self._sock = self._sock, None
        if sock is not None:
            sock.close()
