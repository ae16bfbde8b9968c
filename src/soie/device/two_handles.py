"""Both Hi5 handles over UDP: one link per handle, the simulated dyad, the two-handle loop.

The link
--------
A two-handle rig speaks the one-handle link (:mod:`soie.device.packet`, version 1, 100
bytes) twice: handle 1 on ``udp://HOST:PORT``, handle 2 on ``udp://HOST:PORT+1``
(:func:`handle_addresses`). Each handle keeps its own sequence numbers, acknowledgements,
freshness rules and fault counters, exactly those of ``docs/device.md``; the
``partner_angle_rad`` and ``partner_velocity_rad_s`` of a handle's STATE are the *other
handle's*, sampled in the same device tick (the same ``time_ns``). Why a second link rather
than a wider packet is in ``docs/device.md`` ("Two handles").

The simulated dyad (:class:`SimDyadServer`)
    Both handles on the virtual spring (:class:`soie.sim.dyad.DyadPlant`, the exact 1 ms
    step of the simulated experiment), optionally a relaxed hand in handle 2
    (:class:`soie.sim.hi5.RelaxedHand`). Every tick each handle's newest command goes
    through the device-side rules of :mod:`soie.device.sim_server` (timeout: 0 Nm and
    ``FLAG_MOTOR_OFF``; NaN: 0 Nm; clipped at the motor limit with ``FLAG_SATURATED``).
    A trial starts when *both* handles' newest commands carry ``FLAG_RESET`` (the rising
    edge of the two together): both handles are put on the target at a new start phase,
    and each STATE carries ``FLAG_RESET`` while both still ask for it. In the human-human
    set-up the controller commands 0 Nm on both motors, so the device renders only the
    spring.
The two-handle loop (:func:`run_pair_loop`)
    Both controllers in one 1 kHz loop (:func:`soie.device.loop.run_loop`'s timing): each
    cycle reads both handles, updates both controllers, and writes both torques. When
    either controller's watchdog is tripped, both motors get 0 Nm that cycle.
"""

from __future__ import annotations

import socket
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from soie._errors import InputError
from soie.control.controller import ImpedanceController, Sensors
from soie.device.loop import RTResult, run_loop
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
from soie.device.sim_server import check_server_settings
from soie.device.transport import PacketInbox, ServingThread, udp_socket
from soie.device.udp import LinkStats, UdpDevice, parse_udp_url
from soie.sim.dyad import DyadParams, DyadPlant
from soie.sim.hi5 import SPRING_NM_PER_RAD, Hi5Params, RelaxedHand
from soie.sim.target import ROBOT_ROBOT_TARGET, TargetSpec

__all__ = [
    "PairDevice",
    "SimDyadServer",
    "handle_addresses",
    "pair_device_kind",
    "run_pair_loop",
]


def handle_addresses(url: str) -> tuple[tuple[str, int], tuple[str, int]]:
    """The two handles' addresses of a two-handle device ``udp://HOST:PORT``.

    Parameters
    ----------
    url : str
        Handle 1's address; handle 2 listens on the next port.

    Returns
    -------
    ((str, int), (str, int))
        ``(HOST, PORT)`` and ``(HOST, PORT + 1)``.
    """
    host, port = parse_udp_url(url)
    if port >= 65535:
        raise InputError(f"device {url!r}: handle 2 needs port {port + 1}, above 65535")
    return (host, port), (host, port + 1)


def pair_device_kind(device: str) -> str:
    """The kind of a two-handle ``--device``: ``sim`` (in-process) or ``udp``.

    Parameters
    ----------
    device : str
        ``"sim"`` or handle 1's ``udp://HOST:PORT`` (handle 2's port is checked too).

    Returns
    -------
    str
        ``"sim"`` or ``"udp"``.
    """
    if device == "sim":
        return "sim"
    if str(device).startswith("udp://"):
        handle_addresses(device)
        return "udp"
    raise InputError(f"unknown device {device!r}: use sim or udp://HOST:PORT")


@dataclass
class _Handle:
    """The device side of one handle's link."""

    sock: socket.socket | None
    inbox: PacketInbox
    client: Any = None
    cmd: Packet | None = None
    cmd_rx: int = 0
    in_reset: bool = False
    seq: int = 0
    sent: int = 0
    send_errors: int = 0
    motor_off: int = 0


class SimDyadServer(ServingThread):
    """Both simulated Hi5 handles on the spring, served over two UDP links at 1 kHz.

    Parameters
    ----------
    host : str
        Address to listen on. ``127.0.0.1``.
    port : int
        Handle 1's UDP port (handle 2: the next); 0 picks a free pair.
    hi5 : Hi5Params, optional
        The handles (paper defaults).
    target : TargetSpec
        The target of every trial (the robot-robot multisine by default).
    spring_Nm_per_rad : float
        Virtual spring between the handles, Nm/rad. 17.2.
    hand : bool
        A relaxed hand (1.28 Nm/rad, 0.064 Nm s/rad) in handle 2.
    seed : int
        Seed of the start phases.
    period_s, command_timeout_s, stream_timeout_s, max_seconds : float
        As :class:`soie.device.sim_server.SimHi5Server`, s.
    log_states : bool
        Keep every STATE sent, per handle (:meth:`state_log`).
    realtime : bool
        Serve under SCHED_FIFO when allowed.
    """

    def __init__(
        self,
        *,
        host: str = "127.0.0.1",
        port: int = 0,
        hi5: Hi5Params | None = None,
        target: TargetSpec = ROBOT_ROBOT_TARGET,
        spring_Nm_per_rad: float = SPRING_NM_PER_RAD,
        hand: bool = False,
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
        super().__init__("server", "soie-sim-dyad", realtime=realtime)
        self.hi5 = Hi5Params() if hi5 is None else hi5
        self.target = target
        self.hand = bool(hand)
        self.period_s = float(period_s)
        self.max_seconds = float(max_seconds)
        params = DyadParams(
            hi5=self.hi5,
            spring_Nm_per_rad=float(spring_Nm_per_rad),
            hand_2=RelaxedHand() if hand else None,
        )
        self.plant = DyadPlant.from_params(params)
        self._cmd_timeout_ns = round(command_timeout_s * 1e9)
        self._stream_timeout_ns = round(stream_timeout_s * 1e9)
        self._rng = np.random.default_rng(np.random.SeedSequence(seed))
        self._handles = self._bind(host, int(port))
        first = self._handles[0].sock
        assert first is not None
        self.address: tuple[str, int] = first.getsockname()[:2]
        self._resets = self._ticks = self._missed = 0
        self._in_reset = False
        self._log_states = bool(log_states)
        self._log: list[dict[int, tuple[float, ...]]] = [{}, {}]
        self._new_trial()

    def _bind(self, host: str, port: int) -> list[_Handle]:
        for _ in range(50 if port == 0 else 1):
            a = udp_socket(host, port, bind=True)
            p = a.getsockname()[1]
            try:
                b = udp_socket(host, p + 1, bind=True)
            except InputError:
                a.close()
                if port:
                    raise
                continue
            return [_Handle(a, PacketInbox(KIND_COMMAND)), _Handle(b, PacketInbox(KIND_COMMAND))]
        raise InputError(f"no two free neighbouring UDP ports on {host}")

    @property
    def url(self) -> str:
        """``udp://HOST:PORT`` of handle 1 (handle 2: the next port)."""
        return f"udp://{self.address[0]}:{self.address[1]}"

    def _new_trial(self) -> None:
        self._shown = self.target.draw(self._rng)
        q, v, _ = (float(x) for x in self._shown.kinematics(0.0))
        self._x = np.array([q, q, v, v])
        self._steps = 0

    @property
    def resets(self) -> int:
        """Trials started (rising edges of both handles' FLAG_RESET)."""
        return self._resets

    def link_stats(self, handle: int) -> LinkStats:
        """The command side's counters of handle 1 or 2.

        Parameters
        ----------
        handle : int
            1 or 2.
        """
        h = self._handles[int(handle) - 1]
        return LinkStats(
            sent=h.sent, send_errors=h.send_errors + h.inbox.errors, **h.inbox.counts()
        )

    def state_log(self, handle: int) -> dict[int, tuple[float, ...]]:
        """Every STATE sent on handle 1 or 2, by seq: its nine float fields.

        Parameters
        ----------
        handle : int
            1 or 2.
        """
        return dict(self._log[int(handle) - 1])

    def _tick(self, now: int) -> None:
        hs = self._handles
        for h in hs:
            assert h.sock is not None
            for p, addr in h.inbox.drain(h.sock):
                h.client, h.cmd, h.cmd_rx = addr, p, now
                h.in_reset = bool(p.flags & FLAG_RESET)
        both = all(h.in_reset for h in hs)
        if both and not self._in_reset:
            self._new_trial()
            self._resets += 1
        self._in_reset = both
        u = [0.0, 0.0]
        flags = [FLAG_RESET if both else 0, FLAG_RESET if both else 0]
        live = [False, False]
        m = self.hi5.motor_max_torque_Nm
        for i, h in enumerate(hs):
            if h.cmd is None or h.client is None or now - h.cmd_rx > self._stream_timeout_ns:
                continue
            live[i] = True
            v = h.cmd.motor_torque_Nm
            if now - h.cmd_rx > self._cmd_timeout_ns or v - v != 0.0:
                v = 0.0
                flags[i] |= FLAG_MOTOR_OFF
                h.motor_off += 1
            if v > m or v < -m:
                v = m if v > m else -m
                flags[i] |= FLAG_SATURATED
            u[i] = v
        t = self._steps * self.plant.dt
        q_t, v_t, a_t = (float(x) for x in self._shown.kinematics(t))
        x = self._x
        tau = x @ self.plant.torque_map
        r = self.hi5.torque_sensor_range_Nm
        for i, h in enumerate(hs):
            if not live[i]:
                continue
            assert h.cmd is not None and h.sock is not None
            h.seq = (h.seq + 1) & SEQ_MAX
            p = Packet(
                KIND_STATE,
                h.seq,
                h.cmd.seq,
                round(t * 1e9),
                flags[i],
                float(x[i]),
                float(x[2 + i]),
                float(min(max(tau[i], -r), r)),
                u[i],
                q_t,
                v_t,
                a_t,
                float(x[1 - i]),
                float(x[3 - i]),
            )
            try:
                h.sock.sendto(encode(p), h.client)
                h.sent += 1
            except OSError:
                h.send_errors += 1
            if self._log_states and len(self._log[i]) < 5_000_000:
                self._log[i][p.seq] = p.values
        self._x = self.plant.step(x, np.array(u))
        self._steps += 1

    def run(self, seconds: float | None) -> None:
        """Serve at 1 kHz until ``stop``, ``seconds`` or ``max_seconds``.

        Parameters
        ----------
        seconds : float, optional
            How long to serve, s (at most ``max_seconds``).
        """
        limit = self.max_seconds if seconds is None else min(float(seconds), self.max_seconds)
        self.paced(self.period_s, limit, self._tick)

    def is_open(self) -> bool:
        """Whether the sockets are still open."""
        return all(h.sock is not None for h in self._handles)

    def close(self) -> None:
        """Close both sockets (idempotent)."""
        for h in self._handles:
            sock, h.sock = h.sock, None
            if sock is not None:
                sock.close()


class PairDevice:
    """The controller side of a two-handle device: a :class:`soie.device.udp.UdpDevice` each.

    Parameters
    ----------
    url : str
        Handle 1's ``udp://HOST:PORT`` (:func:`handle_addresses`).
    second : str, optional
        Handle 2's ``udp://HOST:PORT`` when it is not the next port (a proxy in front of
        each link, in tests).
    timeout_s : float
        How long :meth:`start_trial` waits for both handles, s. 1.
    **link : dict
        Further keywords of :class:`soie.device.udp.UdpDevice` (freshness limits).
    """

    def __init__(
        self, url: str, *, second: str | None = None, timeout_s: float = 1.0, **link: Any
    ) -> None:
        (h1, p1), (h2, p2) = handle_addresses(url)
        if second is not None:
            h2, p2 = parse_udp_url(second)
        self.url = str(url)
        self.timeout_s = float(timeout_s)
        first = UdpDevice(h1, p1, timeout_s=timeout_s, **link)
        try:
            other = UdpDevice(h2, p2, timeout_s=timeout_s, **link)
        except BaseException:
            first.close()
            raise
        self.handles: tuple[UdpDevice, UdpDevice] = (first, other)

    def set_sensing_noise(
        self, biases_deg: Sequence[float], std_deg: float, rngs: Sequence[np.random.Generator]
    ) -> None:
        """Each handle's sensing noise on the target.

        Parameters
        ----------
        biases_deg : (float, float)
            Handle 1's and handle 2's sensing bias, deg.
        std_deg : float
            Per-read std, deg.
        rngs : (Generator, Generator)
            Each handle's noise source.
        """
        for dev, b, rng in zip(self.handles, biases_deg, rngs, strict=True):
            dev.set_sensing_noise(float(b), float(std_deg), rng)

    def start_trial(self, timeout_s: float | None = None) -> None:
        """Reset both handles (a new trial) and wait until both acknowledge the reset.

        Parameters
        ----------
        timeout_s : float, optional
            How long to wait, s; the constructor's ``timeout_s`` if None.

        Raises
        ------
        InputError
            When either handle does not answer in time.
        """
        wait_s = self.timeout_s if timeout_s is None else float(timeout_s)
        firsts = [d.begin_reset() for d in self.handles]
        end = time.monotonic() + wait_s
        done = [False, False]
        while time.monotonic() < end:
            for i, d in enumerate(self.handles):
                if not done[i]:
                    d.send_reset()
            time.sleep(0.001)
            for i, d in enumerate(self.handles):
                done[i] = done[i] or d.reset_acknowledged(firsts[i])
            if all(done):
                return
        late = " and ".join(str(i + 1) for i in range(2) if not done[i])
        raise InputError(
            f"no answer from handle {late} of the device at {self.url} within {wait_s:g} s: "
            "is it running?"
        )

    def read(self) -> tuple[Sensors, Sensors]:
        """Both handles' newest fresh samples (NaN sensors where stale)."""
        return self.handles[0].read(), self.handles[1].read()

    def write(self, torques_Nm: Sequence[float]) -> None:
        """Send each handle its torque command.

        Parameters
        ----------
        torques_Nm : (float, float)
            Handle 1's and handle 2's motor torque, Nm.
        """
        self.handles[0].write(float(torques_Nm[0]))
        self.handles[1].write(float(torques_Nm[1]))

    def stats(self) -> tuple[LinkStats, LinkStats]:
        """Both links' counters since the trial's start."""
        return self.handles[0].stats(), self.handles[1].stats()

    def close(self) -> None:
        """Close both links (idempotent)."""
        for d in self.handles:
            d.close()

    def __enter__(self) -> PairDevice:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _PairWatchdog:
    """The two controllers' watchdogs seen as one (trips summed)."""

    def __init__(self, controllers: Sequence[ImpedanceController]) -> None:
        self.controllers = controllers

    @property
    def trips(self) -> int:
        return sum(int(c.watchdog.trips) for c in self.controllers)


class _PairController:
    """Both controllers as one of :func:`run_loop`: either tripped -> both motors at 0 Nm."""

    def __init__(self, controllers: Sequence[ImpedanceController]) -> None:
        self.controllers = controllers
        self.watchdog = _PairWatchdog(controllers)
        self.stopped_cycles = 0

    def update(
        self, time_s: float, period_s: float, sensors: tuple[Sensors, Sensors]
    ) -> tuple[float, float]:
        c1, c2 = self.controllers
        u1 = c1.update(time_s, period_s, sensors[0])
        u2 = c2.update(time_s, period_s, sensors[1])
        if c1.tripped or c2.tripped:
            self.stopped_cycles += 1
            return 0.0, 0.0
        return u1, u2


def run_pair_loop(
    controllers: Sequence[ImpedanceController],
    device: Any,
    *,
    seconds: float,
    period_s: float = 0.001,
    spin_s: float = 0.0005,
    realtime: bool = False,
    on_cycle: Callable[[float, tuple[Sensors, Sensors], tuple[float, float]], None] | None = None,
    on_start: Callable[[int], None] | None = None,
) -> tuple[RTResult, int]:
    """Both handles' controllers in one wall-clock 1 kHz loop.

    Parameters
    ----------
    controllers : (ImpedanceController, ImpedanceController)
        Handle 1's and handle 2's controller.
    device : PairDevice
        Anything with ``read() -> (Sensors, Sensors)`` and ``write((u1, u2))``.
    seconds : float
        Duration, s.
    period_s, spin_s : float
        Control period and busy-wait margin, s (:func:`soie.device.loop.run_loop`).
    realtime : bool
        Run under SCHED_FIFO when allowed.
    on_cycle : callable, optional
        ``on_cycle(t_s, (s1, s2), (u1, u2))`` after each cycle's write.
    on_start : callable, optional
        ``on_start(start_ns)`` at the loop's time 0.

    Returns
    -------
    (RTResult, int)
        The loop's timing (``watchdog_trips``: both controllers' trips), and the cycles in
        which both motors were held at 0 Nm because either watchdog was tripped.
    """
    if len(controllers) != 2:
        raise InputError("run_pair_loop needs two controllers, one per handle")
    pair = _PairController(controllers)
    rt = run_loop(
        cast(Any, pair),
        cast(Any, device),
        seconds=seconds,
        period_s=period_s,
        spin_s=spin_s,
        realtime=realtime,
        on_cycle=cast(Any, on_cycle),
        on_start=on_start,
    )
    return rt, pair.stopped_cycles
