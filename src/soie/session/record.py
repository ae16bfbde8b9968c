"""Recording one trial: the device trial in real time, and the simulated one with its samples.

On a device (``udp://HOST:PORT``), :func:`run_device_trial` runs the robot's controller in
the 1 kHz wall-clock loop (:func:`soie.device.loop.run_loop`) against the UDP link
(:class:`soie.device.udp.UdpDevice`) and records every tenth cycle (100 Hz); the link's
faults are counted and a trial with any is marked (``device_fault``), its bad samples
recorded as NaN with ``valid`` False, never as data. The measures are over the valid
samples: the RMS of :func:`soie.analysis.metrics.rms` omits NaN samples, the same
function the simulated path uses. This link carries no EMG: ``effort_Nm`` is NaN.
:class:`DeviceParticipant` is the protocol's participant side on that link; the robot's
sensing noise of each trial is drawn from ``SeedSequence(seed, spawn_key=(participant,
10, trial))``.

On ``sim``, :func:`simulated_participant` is the simulated participant of
:mod:`soie.experiments.human_robot`, returning each trial's samples too.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, fields
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from soie._errors import InputError
from soie.analysis.emg import Calibration, CalibrationProtocol
from soie.analysis.metrics import rms, rms_error
from soie.control.controller import ImpedanceController, Sensors
from soie.control.safety import FAULT_NONFINITE, FAULT_PERIOD
from soie.control.schedule import Gains
from soie.device.loop import run_loop
from soie.experiments.protocol import CalibrationResult, TrialSpec
from soie.model import DEG_PER_RAD
from soie.session.plan import plain_value

if TYPE_CHECKING:
    from soie.device.udp import UdpDevice
    from soie.experiments.human_robot_sim import HumanRobotSettings

__all__ = [
    "CycleHook",
    "DeviceParticipant",
    "TrialOutcome",
    "run_device_trial",
    "simulated_participant",
]

#: ``hook(t_s, q_rad, tau_Nm, tripped)``, once per control cycle of a trial: the cycle's time
#: from the trial's time 0 (s; on a device, the control loop's start, :func:`run_device_trial`),
#: the robot's measured angle (rad), the measured interaction torque its controller used (Nm)
#: and whether its watchdog is tripped.
CycleHook = Callable[[float, float, float, bool], None]

_DEVICE_STREAM = 10  # spawn-key stream of the robot's sensing noise on a device
_SPEC_FIELDS = tuple(f.name for f in fields(TrialSpec))


@dataclass(frozen=True, eq=False)
class TrialOutcome:
    """One trial as it is recorded.

    Attributes
    ----------
    samples : pandas.DataFrame
        The 100 Hz time series, one row per sample (columns in ``docs/device.md``); a
        ``valid`` column is False where the device gave no valid data (values NaN).
    measures : dict
        The trial's measures (``human_error_deg``, ``robot_error_deg``, ``effort_Nm``, ...)
        and its place on the session timeline (``start_s``, ``stop_s``, ...).
    flags : dict
        Marks of the trial: ``device_fault`` (any watchdog trip or invalid sample) and
        the counts behind it.
    """

    samples: pd.DataFrame
    measures: dict[str, Any]
    flags: dict[str, Any]


class _Recorder:
    """A :class:`soie.device.loop.Device` wrapper that records every ``every``-th cycle."""

    def __init__(
        self, device: UdpDevice, controller: ImpedanceController, n_cycles: int, every: int
    ) -> None:
        self.device = device
        self.controller = controller
        self.every = every
        n = n_cycles // every + 2
        self.n = 0
        self.cycles = 0
        self.invalid = 0
        self.trip_reasons: dict[str, int] = {}
        self._trips = 0
        self._row = -1
        self.cols: dict[str, np.ndarray] = {
            name: np.full(n, math.nan)
            for name in (
                "time_s",
                "device_time_s",
                "target_deg",
                "sensed_target_deg",
                "robot_deg",
                "robot_velocity_deg_s",
                "human_deg",
                "interaction_torque_Nm",
                "motor_torque_Nm",
                "command_Nm",
                "prediction_deg",
            )
        }
        self.seq = np.full(n, -1, dtype=np.int64)
        self.valid = np.zeros(n, dtype=bool)
        self.tripped = np.zeros(n, dtype=bool)

    def read(self) -> Any:
        s = self.device.read()
        k = self.cycles
        self.cycles += 1
        p = self.device.last_packet
        if p is None:
            self.invalid += 1
        if k % self.every or self.n >= self.seq.size:
            self._row = -1
            return s
        i = self._row = self.n
        self.n += 1
        c = self.cols
        if p is not None:
            self.valid[i] = True
            self.seq[i] = p.seq
            c["device_time_s"][i] = p.time_ns * 1e-9
            c["target_deg"][i] = p.target_rad * DEG_PER_RAD
            c["sensed_target_deg"][i] = s.target_rad * DEG_PER_RAD
            c["robot_deg"][i] = p.angle_rad * DEG_PER_RAD
            c["robot_velocity_deg_s"][i] = p.velocity_rad_s * DEG_PER_RAD
            c["human_deg"][i] = p.partner_angle_rad * DEG_PER_RAD
            c["interaction_torque_Nm"][i] = p.interaction_torque_Nm
            c["motor_torque_Nm"][i] = p.motor_torque_Nm
        return s

    def stamp(self, t_s: float) -> None:
        """The time of this cycle's start from the loop's time 0, s (after its write)."""
        if self._row >= 0:
            self.cols["time_s"][self._row] = t_s

    def write(self, torque_Nm: float) -> None:
        self.device.write(torque_Nm)
        wd = self.controller.watchdog
        if wd.trips != self._trips:
            self._trips = wd.trips
            reason = wd.fault or ""
            self.trip_reasons[reason] = self.trip_reasons.get(reason, 0) + 1
        i = self._row
        if i >= 0:
            self.cols["command_Nm"][i] = torque_Nm
            self.tripped[i] = self.controller.tripped
            if self.valid[i]:
                self.cols["prediction_deg"][i] = self.controller.decoded_target_rad * DEG_PER_RAD

    def frame(self) -> pd.DataFrame:
        n = self.n
        data: dict[str, Any] = {"time_s": self.cols["time_s"][:n], "seq": self.seq[:n]}
        data["valid"] = self.valid[:n]
        data["tripped"] = self.tripped[:n]
        for name, v in self.cols.items():
            if name != "time_s":
                data[name] = v[:n]
        return pd.DataFrame(data)


def _device_gains(spec: TrialSpec) -> Gains:
    k = float(spec.robot_stiffness_Nm_per_rad)
    d = float(spec.robot_damping_Nms_per_rad)
    if not (math.isfinite(k) and math.isfinite(d) and k >= 0 and d >= 0):
        raise InputError(f"trial {spec.index} has no robot gains")
    return Gains(lambda_=k / DEG_PER_RAD, rho_s=d / k if k > 0 else 0.01)


def run_device_trial(
    device: UdpDevice,
    spec: TrialSpec,
    *,
    rng: np.random.Generator,
    robot_std_deg: float = 0.05,
    period_s: float = 0.001,
    record_every: int = 10,
    spin_s: float = 0.0005,
    realtime: bool = False,
    limits: dict[str, float] | None = None,
    on_cycle: CycleHook | None = None,
    on_start: Callable[[], None] | None = None,
    stop: Any = None,
) -> TrialOutcome:
    """Run one trial of the robot's controller against a device, in real time.

    The controller has the trial's gains (a solo trial: none, and no feedforward, so the
    robot is passive); the device gets the trial's sensing noise and is reset
    (:meth:`soie.device.udp.UdpDevice.start_trial`); then
    :func:`soie.device.loop.run_loop` runs for ``spec.duration_s``.

    Time base
        The trial's time 0 is the control loop's start (``run_loop``'s time 0, after the
        reset, the recorder's set-up and the garbage collection): the recorded ``time_s``
        of a sample is its cycle's start from it (the time the controller was given), and
        ``on_cycle``'s ``t_s`` is the same number for the same cycle. ``on_start`` is
        called at that moment, so a caller can read another clock then (the session
        stamps LSL's, :class:`soie.session.lsl_link.TrialState`).

    Parameters
    ----------
    device : soie.device.udp.UdpDevice
        The link (its counters are reset by the trial).
    spec : TrialSpec
        The trial, with the robot's gains.
    rng : numpy.random.Generator
        Source of the robot's sensing noise in this trial.
    robot_std_deg : float
        Sensing noise std per control sample, deg. 0.05.
    period_s : float
        Control period, s. 0.001.
    record_every : int
        Control cycles per recorded sample (10: 100 Hz).
    spin_s : float
        Busy-wait margin of the loop before each deadline, s
        (:func:`soie.device.loop.run_loop`).
    realtime : bool
        Run the loop under SCHED_FIFO (:func:`soie.device.loop.run_loop`).
    limits : dict, optional
        Keyword arguments of :class:`soie.control.safety.SafetyLimits` (a rig's
        :meth:`soie.rig.Rig.safety_limits`); the defaults otherwise.
    on_cycle : callable, optional
        ``on_cycle(t_s, q_rad, tau_Nm, tripped)`` once per control cycle (:data:`CycleHook`):
        the handle angle and the measured interaction torque the controller used.
    on_start : callable, optional
        ``on_start()``, called once at the trial's time 0 (above), before its first cycle.
    stop : threading.Event, optional
        The loop's stop flag (:func:`soie.device.loop.run_loop`): set, the trial ends early.

    Returns
    -------
    TrialOutcome
        Measures over the valid samples only (NaN samples omitted); flags with the
        link's and the watchdog's counts.
    """
    solo = spec.phase == "solo"
    from soie.control.safety import SafetyLimits

    kw: dict[str, Any] = dict(limits or {})
    safety = SafetyLimits(**kw) if kw else None
    controller = ImpedanceController(_device_gains(spec), feedforward=not solo, limits=safety)
    device.set_sensing_noise(spec.robot_bias_deg, robot_std_deg, rng)
    device.start_trial()
    n_cycles = max(1, round(spec.duration_s / period_s))
    rec = _Recorder(device, controller, n_cycles, max(1, int(record_every)))
    stamp = rec.stamp
    cb = on_cycle

    def hook(t_s: float, s: Sensors, torque_Nm: float) -> None:
        stamp(t_s)
        if cb is not None:
            cb(t_s, s.angle_rad, s.interaction_torque_Nm, controller.tripped)

    def started(start_ns: int) -> None:
        if on_start is not None:
            on_start()

    rt = run_loop(
        controller,
        rec,
        seconds=spec.duration_s,
        period_s=period_s,
        spin_s=spin_s,
        realtime=realtime,
        on_cycle=hook,
        on_start=started,
        stop=stop,
    )
    device.write(0.0)  # leave the motor at rest until the next trial
    link = device.stats()
    samples = rec.frame()
    valid = samples["valid"].to_numpy()
    tgt = samples["target_deg"].to_numpy()
    measures: dict[str, Any] = {
        "human_noise": "N" if spec.human_noisy else "S",
        "robot_noise": "N" if spec.robot_noisy else "S",
        "human_error_deg": rms_error(tgt, samples["human_deg"].to_numpy()),
        "robot_error_deg": rms_error(tgt, samples["robot_deg"].to_numpy()),
        "prediction_error_deg": math.nan
        if solo
        else rms_error(samples["prediction_deg"].to_numpy(), tgt),
        "interaction_torque_rms_Nm": rms(samples["interaction_torque_Nm"].to_numpy()),
        "effort_Nm": math.nan,  # no EMG on this link
        "valid_fraction": float(valid.mean()) if valid.size else 0.0,
    }
    trips = int(controller.watchdog.trips)
    why = rec.trip_reasons
    flags: dict[str, Any] = {
        "device_fault": bool(trips > 0 or rec.invalid > 0),
        "watchdog_trips": trips,
        "trips_link": why.get(FAULT_NONFINITE, 0),
        "trips_overrun": why.get(FAULT_PERIOD, 0),
        "trips_sensor": trips - why.get(FAULT_NONFINITE, 0) - why.get(FAULT_PERIOD, 0),
        "fault": controller.fault or "",
        "invalid_cycles": rec.invalid,
        "cycles": rt.cycles,
        "late_cycles": rt.late_cycles,
        "missed_deadlines": rt.missed_deadlines,
        "realtime": rt.realtime,
    }
    flags.update({f"link_{k}": v for k, v in link.to_dict().items()})
    return TrialOutcome(samples=samples, measures=measures, flags=flags)


class DeviceParticipant:
    """The protocol's :class:`~soie.experiments.protocol.Participant` side on a device link.

    The robot's handle is on the link; whoever holds the partner handle is the rig's
    business. This link has no EMG and no cursor: the calibration is empty (NaN
    coefficients, no time), the start gate opens at once.

    Parameters
    ----------
    device : soie.device.udp.UdpDevice
        The link.
    seed : int
        Session seed (the robot's sensing-noise streams).
    participant : int
        Participant number in the cohort, 0-based.
    robot_std_deg : float
        Robot sensing noise std per control sample, deg. 0.05.
    realtime : bool
        Run each trial's loop under SCHED_FIFO (:func:`soie.device.loop.run_loop`).
    limits : dict, optional
        Safety limits of the controller (:func:`run_device_trial`).
    period_s : float
        Control period, s. 0.001.
    """

    batch_trials = False

    def __init__(
        self,
        device: UdpDevice,
        *,
        seed: int,
        participant: int,
        robot_std_deg: float = 0.05,
        realtime: bool = False,
        limits: dict[str, float] | None = None,
        period_s: float = 0.001,
    ) -> None:
        self.limits = limits
        self.period_s = float(period_s)
        self.realtime = bool(realtime)
        self.device = device
        self.seed = int(seed)
        self.participant = int(participant)
        self.robot_std_deg = float(robot_std_deg)
        self.stop: Any = None  # the session's stop flag (soie.session.controls)

    def calibrate(self, protocol: CalibrationProtocol) -> CalibrationResult:
        """No EMG on this link: NaN calibrations, taking no time.

        Parameters
        ----------
        protocol : soie.analysis.emg.CalibrationProtocol
            Not used.
        """
        none = Calibration(a=math.nan, b=math.nan)
        return CalibrationResult(flexor=none, extensor=none, duration_s=0.0)

    def time_to_centre(self) -> float:
        """No cursor on this link: 0 s."""
        return 0.0

    def hold_centre(self, seconds: float) -> bool:
        """No cursor on this link: the countdown always completes.

        Parameters
        ----------
        seconds : float
            Countdown length, s.
        """
        return True

    def trial_rng(self, index: int) -> np.random.Generator:
        """The sensing-noise generator of trial ``index``.

        Parameters
        ----------
        index : int
            Trial index in the session.
        """
        key = (self.participant, _DEVICE_STREAM, int(index))
        return np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=key))

    def run_trial(
        self,
        spec: TrialSpec,
        on_cycle: CycleHook | None = None,
        on_start: Callable[[], None] | None = None,
    ) -> TrialOutcome:
        """Run one trial on the device (:func:`run_device_trial`).

        Parameters
        ----------
        spec : TrialSpec
        on_cycle : callable, optional
            Called once per control cycle, live (:data:`CycleHook`).
        on_start : callable, optional
            Called once at the trial's time 0, the control loop's start.
        """
        return run_device_trial(
            self.device,
            spec,
            rng=self.trial_rng(spec.index),
            robot_std_deg=self.robot_std_deg,
            realtime=self.realtime,
            limits=self.limits,
            period_s=self.period_s,
            on_cycle=on_cycle,
            on_start=on_start,
            stop=self.stop,
        )

    def run_trials(self, trials: Sequence[TrialSpec]) -> pd.DataFrame:
        """Run trials in order; one row per trial (spec fields and measures).

        Parameters
        ----------
        trials : sequence of TrialSpec
        """
        rows = []
        for t in trials:
            out = self.run_trial(t)
            rows.append(asdict(t) | out.measures)
        return pd.DataFrame(rows)

    def show_score(self, trial: TrialSpec, error_deg: float) -> None:
        """Nothing to show on this link.

        Parameters
        ----------
        trial : TrialSpec
        error_deg : float
            The trial's tracking error, deg.
        """


def simulated_participant(human: Any, settings: HumanRobotSettings) -> Any:
    """A simulated participant whose ``run_trial`` also returns the trial's samples.

    Parameters
    ----------
    human : soie.sim.human.SimulatedHuman
        The simulated participant (one of ``draw_humans``).
    settings : soie.experiments.human_robot.HumanRobotSettings
        The simulated set-up (the ``settings`` of a :class:`soie.session.plan.SessionPlan`).

    Returns
    -------
    soie.experiments.human_robot.SimulatedParticipant
        Its ``run_trial(spec)`` returns a :class:`TrialOutcome`: the 100 Hz samples (with
        ``valid`` True), the measures, and the flags ``device_fault`` (any watchdog trip),
        ``watchdog_trips`` and ``saturated_steps``. ``run_trial(spec, on_cycle)`` also calls
        ``on_cycle`` (:data:`CycleHook`) once per simulated control cycle
        (:func:`soie.sim.dyad.observe_steps`), faster than real time: the simulation runs
        ahead of the clock. ``run_trial(spec, on_cycle, on_start)`` calls ``on_start`` first:
        a simulated trial's time 0 is the call itself (no device to reset, no loop to
        start), and its cycles' times count from it.
    """
    from soie.experiments.human_robot_sim import simulate_trials
    from soie.experiments.participant import SimulatedParticipant
    from soie.sim.dyad import observe_steps

    class _Recorded(SimulatedParticipant):
        _felt: dict[tuple[int, int], list[tuple[float, float, float]]]

        def _felt_before(
            self, spec: TrialSpec
        ) -> dict[tuple[int, int], list[tuple[float, float, float]]]:
            """What the human felt in this block's earlier trials (its learning).

            Kept across trials; after a resume it is rebuilt by simulating the block's
            earlier trials again, each from its own random stream (the same bits).
            """
            if not hasattr(self, "_felt"):
                self._felt = {}
            key = (self.human.participant, spec.block)
            done = len(self._felt.get(key, []))
            if spec.phase != "solo" and done < spec.trial_in_block:
                earlier = [
                    dataclasses.replace(
                        spec, index=spec.index - spec.trial_in_block + j, trial_in_block=j
                    )
                    for j in range(done, spec.trial_in_block)
                ]
                assert self.calibration is not None
                for e in earlier:
                    simulate_trials(
                        {self.human.participant: self.human},
                        [e],
                        {self.human.participant: self.calibration},
                        settings=dataclasses.replace(self.settings, samples="none"),
                        felt=self._felt,
                    )
            return self._felt

        def run_trial(
            self,
            spec: TrialSpec,
            on_cycle: CycleHook | None = None,
            on_start: Callable[[], None] | None = None,
        ) -> TrialOutcome:
            assert self.calibration is not None
            if on_start is not None:
                on_start()  # a simulated trial's time 0 is this call: nothing comes before
            p = self.human.participant
            with contextlib.ExitStack() as stack:
                if on_cycle is not None:
                    cb = on_cycle

                    # The robot is handle 0 of the simulated dyad, this trial its only one.
                    def hook(t_s: float, q: Any, tau: Any, tripped: Any) -> None:
                        cb(t_s, float(q[0, 0]), float(tau[0, 0]), bool(tripped[0, 0]))

                    stack.enter_context(observe_steps(hook))
                batch = simulate_trials(
                    {p: self.human},
                    [spec],
                    {p: self.calibration},
                    settings=self.settings,
                    felt=self._felt_before(spec),
                )
            row = batch.trials.iloc[0].to_dict()
            samples = batch.samples.drop(columns=["participant", "index"]).reset_index(drop=True)
            samples.insert(1, "valid", True)
            measures = {str(k): plain_value(v) for k, v in row.items() if k not in _SPEC_FIELDS}
            trips = int(row["watchdog_trips"])
            flags = {
                "device_fault": trips > 0,
                "watchdog_trips": trips,
                "saturated_steps": int(row["saturated_steps"]),
            }
            return TrialOutcome(samples=samples, measures=measures, flags=flags)

    return _Recorded(human, settings)
