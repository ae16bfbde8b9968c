"""The wall-clock control loop: the controller at 1 kHz against a device (``soie rt``).

Timing rule
-----------
Deadlines are absolute, ``start + k * period`` from one start time read with
:func:`time.perf_counter_ns`, so errors never accumulate (no drift). Each cycle sleeps
until ``spin_s`` before its deadline (``time.sleep`` wakes late by tens of microseconds),
then busy-waits on the clock to the deadline, then runs read -> update -> write. A cycle
that starts more than ``late_threshold_s`` (0.5 ms) after its deadline is **late**. If a
cycle ends after the *next* deadline has already passed by more than a full period, the
deadlines missed are skipped (counted in ``missed_deadlines``) and the loop resumes on the
same grid, rather than running a burst of back-to-back cycles. The garbage collector is run
once before the loop and disabled during it, and re-enabled after. With ``realtime=True``
the loop asks for the SCHED_FIFO real-time policy for its thread (Linux; needs the
privilege, else it runs as before and says so in ``RTResult.realtime``) and restores the
previous policy afterwards: on a shared machine this is what keeps preemption by other
processes from making cycles late.

The controller receives the **measured** period (time between the starts of consecutive
cycles; 0 on the first) so its watchdog sees overruns.

Devices implement the small :class:`Device` protocol (``read() -> Sensors``,
``write(torque_Nm)``). ``"sim"`` is :class:`soie.sim.hi5.SimDevice`: one simulated handle
that advances exactly one control period per ``write``, on a spring to a partner that
follows the target; :func:`soie.device.open_device_url` adds ``udp://HOST:PORT``
(:class:`soie.device.udp.UdpDevice`).
"""

from __future__ import annotations

import contextlib
import gc
import math
import os
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from soie._errors import InputError
from soie.control.controller import ImpedanceController, Sensors
from soie.control.safety import SafetyLimits
from soie.control.schedule import GainSchedule
from soie.impedance_map import ImpedanceMap
from soie.impedance_map import impedance_map as compute_impedance_map

__all__ = ["DEVICES", "Device", "RTResult", "open_device", "realtime_policy", "run_loop", "run_rt"]

#: Device names :func:`open_device` knows.
DEVICES: tuple[str, ...] = ("sim",)


@runtime_checkable
class Device(Protocol):
    """A handle the loop can drive: one sensor read and one torque write per cycle."""

    def read(self) -> Sensors:
        """This cycle's sensor readings."""
        ...

    def write(self, torque_Nm: float) -> None:
        """Command a motor torque.

        Parameters
        ----------
        torque_Nm : float
            Motor torque, Nm, held until the next write.
        """
        ...


@dataclass(frozen=True)
class RTResult:
    """Timing of one wall-clock run.

    Attributes
    ----------
    cycles : int
        Cycles executed.
    late_cycles : int
        Cycles that started more than ``late_threshold_s`` after their deadline.
    missed_deadlines : int
        Deadlines skipped after an overrun longer than a period.
    late_fraction : float
        ``late_cycles / cycles``.
    period_p99_us, period_mean_us, period_max_us : float
        Statistics of the measured period between cycle starts, us.
    compute_p99_us, compute_median_us, compute_max_us : float
        Time from a cycle's start to the end of its write (read + update + write), us.
    lateness_p99_us : float
        99th percentile of start time minus deadline, us.
    watchdog_trips : int
        Trips of the controller's watchdog.
    realtime : bool
        Whether the loop ran under the SCHED_FIFO real-time policy.
    seconds : float
        Requested duration, s.
    period_s : float
        Nominal period, s.
    """

    cycles: int
    late_cycles: int
    missed_deadlines: int
    late_fraction: float
    period_p99_us: float
    period_mean_us: float
    period_max_us: float
    compute_p99_us: float
    compute_median_us: float
    compute_max_us: float
    lateness_p99_us: float
    watchdog_trips: int
    realtime: bool
    seconds: float
    period_s: float

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (the JSON of ``soie rt --json``)."""
        return asdict(self)


def run_loop(
    controller: ImpedanceController,
    device: Device,
    *,
    seconds: float,
    period_s: float = 0.001,
    spin_s: float = 0.0005,
    late_threshold_s: float = 0.0005,
    realtime: bool = False,
    clock: Callable[[], int] = time.perf_counter_ns,
    sleep: Callable[[float], None] = time.sleep,
    on_cycle: Callable[[float, Sensors, float], None] | None = None,
    on_start: Callable[[int], None] | None = None,
    stop: Any = None,
) -> RTResult:
    """Run ``controller`` against ``device`` in real time for ``seconds``.

    Parameters
    ----------
    controller : ImpedanceController
        The controller; its :meth:`~soie.control.controller.ImpedanceController.update`
        is called once per cycle.
    device : Device
        Read before and written after each update.
    seconds : float
        Duration, s (> 0); ``round(seconds / period_s)`` deadlines.
    period_s : float
        Control period, s. 0.001 (1 kHz).
    spin_s : float
        Busy-wait margin before each deadline, s.
    late_threshold_s : float
        Start delay above which a cycle counts as late, s.
    realtime : bool
        Try to run under SCHED_FIFO (see the module docstring).
    clock, sleep
        Time source (integer ns) and sleep function; for tests.
    on_cycle : callable, optional
        ``on_cycle(t_s, sensors, torque_Nm)``, called once per cycle after its write (the
        cycle's start from the loop's start, s; its readings; the torque written, Nm): a
        live stream of the state (:mod:`soie.session.lsl_link`). Its time is not in the
        cycle's compute time but delays the next deadline's wait: keep it short.
    on_start : callable, optional
        ``on_start(start_ns)``, called once with the loop's time 0 (the ``clock`` reading
        that every cycle's time and deadline count from) right after it is read, before the
        first cycle: after the garbage collection and the scheduling policy change, so a
        caller can stamp the loop's true start on another clock (LSL's, in a session).
    stop : threading.Event, optional
        The stop flag: once set, the loop ends after the cycle it is in (an experimenter's
        abort, :mod:`soie.session.controls`); the result counts the cycles run.

    Returns
    -------
    RTResult
        Cycle counts and timing statistics of the run.
    """
    if not (math.isfinite(seconds) and seconds > 0):
        raise InputError(f"seconds must be a number > 0, got {seconds!r}")
    if not (math.isfinite(period_s) and period_s > 0):
        raise InputError(f"period must be > 0 s, got {period_s!r}")
    n = max(1, round(seconds / period_s))
    period_ns = round(period_s * 1e9)
    spin_ns = round(spin_s * 1e9)
    starts = [0] * n
    ends = [0] * n
    lateness = [0] * n
    cycles = 0
    missed = 0
    update = controller.update
    read = device.read
    write = device.write
    gc.collect()
    gc.disable()
    with contextlib.ExitStack() as stack:
        stack.callback(gc.enable)
        granted = stack.enter_context(realtime_policy(realtime))
        start = clock()
        if on_start is not None:
            on_start(start)
        prev = start
        k = 0
        stopped = stop.is_set if stop is not None else None
        while k < n:
            if stopped is not None and cycles and stopped():
                break
            deadline = start + k * period_ns
            remaining = deadline - clock()
            if remaining > spin_ns:
                sleep((remaining - spin_ns) * 1e-9)
            while clock() < deadline:
                pass
            t = clock()
            sensors = read()
            torque = update((t - start) * 1e-9, 0.0 if cycles == 0 else (t - prev) * 1e-9, sensors)
            write(torque)
            end = clock()
            if on_cycle is not None:
                on_cycle((t - start) * 1e-9, sensors, torque)
            starts[cycles] = t
            ends[cycles] = end
            lateness[cycles] = t - deadline
            prev = t
            cycles += 1
            k += 1
            overdue = end - (start + k * period_ns)
            if overdue > period_ns:
                skip = min(overdue // period_ns, n - k)
                k += skip
                missed += skip
    s = np.asarray(starts[:cycles], dtype=np.int64)
    compute = (np.asarray(ends[:cycles], dtype=np.int64) - s) * 1e-3
    late = np.asarray(lateness[:cycles], dtype=np.int64) * 1e-3
    per = np.diff(s) * 1e-3 if cycles > 1 else np.array([math.nan])
    n_late = int(np.sum(late > late_threshold_s * 1e6))
    return RTResult(
        cycles=cycles,
        late_cycles=n_late,
        missed_deadlines=int(missed),
        late_fraction=n_late / cycles,
        period_p99_us=float(np.percentile(per, 99)),
        period_mean_us=float(np.mean(per)),
        period_max_us=float(np.max(per)),
        compute_p99_us=float(np.percentile(compute, 99)),
        compute_median_us=float(np.median(compute)),
        compute_max_us=float(np.max(compute)),
        lateness_p99_us=float(np.percentile(late, 99)),
        watchdog_trips=int(controller.watchdog.trips),
        realtime=granted,
        seconds=float(seconds),
        period_s=float(period_s),
    )


def _enter_realtime(priority: int = 50) -> tuple[int, Any] | None:
    """Switch this thread to SCHED_FIFO; the previous (policy, param), or None if refused."""
    if not hasattr(os, "sched_setscheduler"):
        return None
    try:
        previous = (os.sched_getscheduler(0), os.sched_getparam(0))
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError):
        return None
    return previous


def _leave_realtime(previous: tuple[int, Any]) -> None:
    """Restore the scheduling policy saved by :func:`_enter_realtime`."""
    try:
        os.sched_setscheduler(0, previous[0], previous[1])
    except OSError:  # pragma: no cover - restoring our own policy is always allowed
        pass


@contextlib.contextmanager
def realtime_policy(enabled: bool = True) -> Iterator[bool]:
    """Run the block under SCHED_FIFO when ``enabled`` and allowed; restore it after.

    Parameters
    ----------
    enabled : bool
        Ask for the real-time policy; with False the block runs unchanged.

    Yields
    ------
    bool
        Whether the real-time policy was granted.
    """
    previous = _enter_realtime() if enabled else None
    try:
        yield previous is not None
    finally:
        if previous is not None:
            _leave_realtime(previous)


def open_device(name: str, *, seed: int = 0, own_bias_deg: float = 0.0) -> Device:
    """The device called ``name``; only ``"sim"`` (a simulated Hi5 handle) for now.

    Parameters
    ----------
    name : str
        Device name, one of :data:`~soie.device.loop.DEVICES`.
    seed : int
        Seed of the simulated device's noise generator.
    own_bias_deg : float
        Bias of the simulated target sensing, deg.

    Returns
    -------
    Device
        For ``"sim"``, a :class:`soie.sim.hi5.SimDevice` with the default handle.

    Raises
    ------
    InputError
        For any other name.
    """
    if name == "sim":
        from soie.sim.hi5 import SimDevice

        return SimDevice(own_bias_deg=own_bias_deg, rng=np.random.default_rng(seed))
    raise InputError(f"unknown device {name!r}: use --device sim")


def run_rt(
    *,
    device: str | Device = "sim",
    seconds: float = 5.0,
    controller: str = "soie",
    own_bias_deg: float = 0.0,
    partner_bias_deg: float = 0.0,
    seed: int = 0,
    impedance_map: ImpedanceMap | None = None,
    period_s: float = 0.001,
    realtime: bool = False,
    limits: dict[str, float] | None = None,
) -> RTResult:
    """The SOIE controller in a wall-clock loop against a device.

    Parameters
    ----------
    device : str or Device
        ``"sim"`` or a :class:`Device`.
    seconds : float
        Duration, s.
    controller : str
        ``soie``, ``high`` or ``low``.
    own_bias_deg, partner_bias_deg : float
        Noise condition for the gain lookup (and the simulated sensing bias), deg.
    seed : int
        Seed of the simulated device's noise.
    impedance_map : ImpedanceMap, optional
        Gain schedule source; the paper's 8 x 8 map (biases 0..7 deg) by default.
    period_s : float
        Control period, s.
    realtime : bool
        Try the SCHED_FIFO real-time policy during the loop.
    limits : dict, optional
        Keyword arguments of :class:`soie.control.safety.SafetyLimits` (a rig's
        :meth:`soie.rig.Rig.safety_limits`: torque limit, sensor range, ...); the Hi5's
        defaults otherwise.

    Returns
    -------
    RTResult
        Timing of the run (see :func:`run_loop`).
    """
    dev = (
        open_device(device, seed=seed, own_bias_deg=own_bias_deg)
        if isinstance(device, str)
        else device
    )
    if impedance_map is None:
        impedance_map = compute_impedance_map(np.arange(8.0), np.arange(8.0))
    kw: dict[str, Any] = dict(limits or {})
    ctrl = ImpedanceController(
        GainSchedule(impedance_map, controller),
        own_bias_deg=own_bias_deg,
        partner_bias_deg=partner_bias_deg,
        limits=SafetyLimits(**kw) if kw else None,
    )
    return run_loop(ctrl, dev, seconds=seconds, period_s=period_s, realtime=realtime)
