"""Experiment sessions that lose nothing: the protocol, trial by trial, into a session store.

``soie session run`` drives one participant through the human-robot protocol
(:mod:`soie.experiments.protocol`) and records every trial into a
:class:`soie.data.store.SessionStore` the moment it ends: its 100 Hz time series as one
Parquet file, its measures and flags in the SQLite index, both committed atomically.

Plan
    The session's trial list (the randomised controller and condition order of
    :func:`soie.experiments.protocol.cohort_schedule`, with the robot's gains) is made
    once, when the session is created, and stored; a resumed session runs the stored
    plan. The participant ``ID`` (``P01``, ``7``) ends in its number n >= 1: the
    participant is number ``n - 1`` (0-based) of a cohort of ``cohort`` (12), which fixes
    the place in the counterbalancing and the simulated participant drawn.
Resume
    Killed at any moment, the store keeps every committed trial and nothing half-written;
    the same command resumes at the next trial. The calibration and the start-gating
    timeline are recomputed (the simulated ones are deterministic), and every trial draws
    its noise from its own stream (the simulated participant's
    ``SeedSequence(seed, spawn_key=(participant, 2, trial))``; on a device, the robot's
    sensing noise from ``spawn_key=(participant, 10, trial)``), so a resumed session is
    bit for bit the uninterrupted one.
Devices
    ``sim``: simulated participant and robot (:mod:`soie.experiments.human_robot`).
    ``udp://HOST:PORT``: the robot's handle on a rig over the UDP link
    (:class:`soie.device.udp.UdpDevice`), the controller run in the 1 kHz wall-clock loop
    (:func:`soie.rt.run_loop`) for each trial; the link's faults are counted per trial and
    a trial with any is marked (``device_fault``), its bad samples recorded as NaN with
    ``valid`` False, never as data. This link carries no EMG: ``effort_Nm`` is NaN.
Pacing
    ``speed`` X > 0 runs the session X times faster than real time (rests, start gate,
    countdown and, on ``sim``, the trials themselves); 0 runs it as fast as possible. On a
    device the trials always run in real time; ``speed`` scales the waits between them.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from soie._errors import InputError
from soie._io import atomic_write_json, write_frame
from soie.analysis.emg import Calibration, CalibrationProtocol
from soie.control.controller import ImpedanceController
from soie.control.safety import FAULT_NONFINITE, FAULT_PERIOD
from soie.control.schedule import Gains
from soie.data.store import SessionStatus, SessionStore
from soie.experiments.protocol import (
    CalibrationResult,
    ProtocolSpec,
    TrialSpec,
    cohort_schedule,
    trial_specs,
)
from soie.experiments.protocol import run_session as _plan_timeline
from soie.model import DEG_PER_RAD

if TYPE_CHECKING:
    from soie.device.udp import UdpDevice
    from soie.experiments.human_robot import HumanRobotSettings

__all__ = [
    "PROTOCOLS",
    "QUICK",
    "DeviceParticipant",
    "SessionPlan",
    "SessionRunResult",
    "TrialOutcome",
    "export_sessions",
    "open_store",
    "participant_number",
    "plan_session",
    "run_device_trial",
    "run_session",
    "session_id",
    "session_status",
]

#: Protocols ``soie session run`` knows.
PROTOCOLS: tuple[str, ...] = ("human-robot",)
#: Timing of ``--quick`` sessions, s (trial, rest, countdown); the rest is the paper's.
QUICK: dict[str, float] = {"trial_s": 1.0, "rest_s": 0.25, "countdown_s": 0.15}
_DEVICE_STREAM = 10  # spawn-key stream of the robot's sensing noise on a device
_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$")
_SPEC_FIELDS = tuple(f.name for f in fields(TrialSpec))


# ------------------------------------------------------------------------------ trials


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


def _plain(v: Any) -> Any:
    """A JSON-ready Python scalar (numpy scalars unwrapped)."""
    if isinstance(v, bool | np.bool_):
        return bool(v)
    if isinstance(v, int | np.integer):
        return int(v)
    if isinstance(v, float | np.floating):
        return float(v)
    return v if isinstance(v, str) or v is None else str(v)


def _rms(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if x.size else math.nan


class _Recorder:
    """A :class:`soie.rt.Device` wrapper that records every ``every``-th cycle."""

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
        self._t0: int | None = None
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
        now = time.perf_counter_ns()
        if self._t0 is None:
            self._t0 = now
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
        c["time_s"][i] = (now - self._t0) * 1e-9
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
) -> TrialOutcome:
    """Run one trial of the robot's controller against a device, in real time.

    The controller has the trial's gains (a solo trial: none, and no feedforward, so the
    robot is passive); the device gets the trial's sensing noise and is reset
    (:meth:`soie.device.udp.UdpDevice.start_trial`); then :func:`soie.rt.run_loop` runs
    for ``spec.duration_s``.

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
        Busy-wait margin of the loop before each deadline, s (:func:`soie.rt.run_loop`).
    realtime : bool
        Run the loop under SCHED_FIFO (:func:`soie.rt.run_loop`).

    Returns
    -------
    TrialOutcome
        Measures over the valid samples only; flags with the link's and the watchdog's
        counts.
    """
    from soie.rt import run_loop

    solo = spec.phase == "solo"
    controller = ImpedanceController(_device_gains(spec), feedforward=not solo)
    device.set_sensing_noise(spec.robot_bias_deg, robot_std_deg, rng)
    device.start_trial()
    n_cycles = max(1, round(spec.duration_s / period_s))
    rec = _Recorder(device, controller, n_cycles, max(1, int(record_every)))
    rt = run_loop(
        controller,
        rec,
        seconds=spec.duration_s,
        period_s=period_s,
        spin_s=spin_s,
        realtime=realtime,
    )
    device.write(0.0)  # leave the motor at rest until the next trial
    link = device.stats()
    samples = rec.frame()
    valid = samples["valid"].to_numpy()
    tgt = samples["target_deg"].to_numpy()
    measures: dict[str, Any] = {
        "human_noise": "N" if spec.human_noisy else "S",
        "robot_noise": "N" if spec.robot_noisy else "S",
        "human_error_deg": _rms(tgt - samples["human_deg"].to_numpy()),
        "robot_error_deg": _rms(tgt - samples["robot_deg"].to_numpy()),
        "prediction_error_deg": math.nan
        if solo
        else _rms(samples["prediction_deg"].to_numpy() - tgt),
        "interaction_torque_rms_Nm": _rms(samples["interaction_torque_Nm"].to_numpy()),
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
        Run each trial's loop under SCHED_FIFO (:func:`soie.rt.run_loop`).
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
    ) -> None:
        self.realtime = bool(realtime)
        self.device = device
        self.seed = int(seed)
        self.participant = int(participant)
        self.robot_std_deg = float(robot_std_deg)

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

    def run_trial(self, spec: TrialSpec) -> TrialOutcome:
        """Run one trial on the device (:func:`run_device_trial`).

        Parameters
        ----------
        spec : TrialSpec
        """
        return run_device_trial(
            self.device,
            spec,
            rng=self.trial_rng(spec.index),
            robot_std_deg=self.robot_std_deg,
            realtime=self.realtime,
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


def _sim_participant(human: Any, settings: HumanRobotSettings) -> Any:
    """A simulated participant that also returns each trial's samples."""
    from soie.experiments.human_robot_sim import simulate_trials
    from soie.experiments.participant import SimulatedParticipant

    class _Recorded(SimulatedParticipant):
        def run_trial(self, spec: TrialSpec) -> TrialOutcome:
            assert self.calibration is not None
            p = self.human.participant
            batch = simulate_trials(
                {p: self.human}, [spec], {p: self.calibration}, settings=self.settings
            )
            row = batch.trials.iloc[0].to_dict()
            samples = batch.samples.drop(columns=["participant", "index"]).reset_index(drop=True)
            samples.insert(1, "valid", True)
            measures = {str(k): _plain(v) for k, v in row.items() if k not in _SPEC_FIELDS}
            trips = int(row["watchdog_trips"])
            flags = {
                "device_fault": trips > 0,
                "watchdog_trips": trips,
                "saturated_steps": int(row["saturated_steps"]),
            }
            return TrialOutcome(samples=samples, measures=measures, flags=flags)

    return _Recorded(human, settings)


# ------------------------------------------------------------------------------ plans


def participant_number(participant_id: str, cohort: int = 12) -> int:
    """The 0-based cohort number of a participant ID (``P01`` -> 0, ``7`` -> 6).

    Parameters
    ----------
    participant_id : str
        Letters, digits, ``-`` and ``_`` (at most 64), ending in a number n >= 1.
    cohort : int
        Cohort size; n must be at most this.

    Returns
    -------
    int
        ``n - 1``.
    """
    pid = str(participant_id)
    if not _ID.match(pid):
        raise InputError(
            f"participant ID {pid!r} must be letters, digits, - or _ (at most 64), e.g. P01"
        )
    m = re.search(r"(\d+)$", pid)
    if m is None:
        raise InputError(
            f"participant ID {pid!r} must end in the participant's number, e.g. P01 or 7"
        )
    n = int(m.group(1))
    if not 1 <= n <= cohort:
        raise InputError(
            f"participant ID {pid!r}: its number must be 1..{cohort} (--cohort {cohort})"
        )
    return n - 1


def session_id(protocol: str, participant_id: str) -> str:
    """The store's id of a participant's session: ``PROTOCOL-ID``.

    Parameters
    ----------
    protocol : str
        One of :data:`PROTOCOLS`.
    participant_id : str
        The participant ID.
    """
    if protocol not in PROTOCOLS:
        raise InputError(f"unknown protocol {protocol!r}: use {', '.join(PROTOCOLS)}")
    return f"{protocol}-{participant_id}"


def _split_session_id(sid: str) -> tuple[str, str]:
    for proto in PROTOCOLS:
        if sid.startswith(proto + "-"):
            return proto, sid[len(proto) + 1 :]
    return "", sid


@dataclass(frozen=True, eq=False)
class SessionPlan:
    """Everything fixed when a session is created.

    Attributes
    ----------
    session_id : str
    protocol : str
    participant_id : str
    participant : int
        0-based number in the cohort.
    seed : int
    device_kind : str
        ``"sim"`` or ``"udp"``.
    protocol_spec : ProtocolSpec
        Counts and timing.
    settings : HumanRobotSettings
        The simulated set-up (target length = the trial length).
    specs : list of TrialSpec
        The planned trials, in order.
    planned : list of dict
        What the store keeps per trial: the spec's fields plus ``first_controller`` and
        ``participant_id``.
    store_settings : dict
        The session settings the store checks on resume.
    """

    session_id: str
    protocol: str
    participant_id: str
    participant: int
    seed: int
    device_kind: str
    protocol_spec: ProtocolSpec
    settings: HumanRobotSettings
    specs: list[TrialSpec] = field(repr=False)
    planned: list[dict[str, Any]] = field(repr=False)
    store_settings: dict[str, Any] = field(default_factory=dict)


def _device_kind(device: str) -> str:
    if device == "sim":
        return "sim"
    if str(device).startswith("udp://"):
        from soie.device.udp import parse_udp_url

        parse_udp_url(device)
        return "udp"
    raise InputError(f"unknown device {device!r}: use sim or udp://HOST:PORT")


def plan_session(
    participant_id: str,
    *,
    protocol: str = "human-robot",
    device: str = "sim",
    seed: int = 0,
    cohort: int = 12,
    quick: bool = False,
    trials: int | None = None,
) -> SessionPlan:
    """The plan of a participant's session (what the store fixes when it is created).

    Parameters
    ----------
    participant_id : str
        ``P01`` ... (see :func:`participant_number`).
    protocol : str
        ``"human-robot"``.
    device : str
        ``"sim"`` or ``"udp://HOST:PORT"`` (only its kind is part of the plan).
    seed : int
        Root seed: randomisation, simulated participants, trial noise.
    cohort : int
        Cohort size for the counterbalancing (>= 1). 12.
    quick : bool
        1 s trials, 0.25 s rests, 0.15 s countdowns (:data:`QUICK`); same code path.
    trials : int, optional
        Only the first N trials of the protocol.

    Returns
    -------
    SessionPlan
    """
    from soie.experiments.human_robot import HumanRobotSettings, gains_dict, robot_gains

    sid = session_id(protocol, participant_id)
    if isinstance(cohort, bool) or not isinstance(cohort, int) or cohort < 1:
        raise InputError(f"cohort must be an integer >= 1, got {cohort!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")
    number = participant_number(participant_id, cohort)
    kind = _device_kind(device)
    pspec = (
        ProtocolSpec(
            trial_s=QUICK["trial_s"], rest_s=QUICK["rest_s"], countdown_s=QUICK["countdown_s"]
        )
        if quick
        else ProtocolSpec()
    )
    if trials is not None and (
        isinstance(trials, bool) or not isinstance(trials, int) or not 1 <= trials
    ):
        raise InputError(f"--trials must be an integer >= 1, got {trials!r}")
    if trials is not None and trials > pspec.n_trials:
        raise InputError(f"--trials {trials}: the protocol has {pspec.n_trials} trials")
    base = HumanRobotSettings()
    settings = replace(
        base, target=replace(base.target, duration_s=pspec.trial_s), samples="all", chunk_trials=1
    )
    schedule = cohort_schedule(cohort, seed=seed, spec=pspec)
    specs = trial_specs(schedule, gains_dict(robot_gains(settings)), participant=number)
    if trials is not None:
        specs = specs[:trials]
    first = schedule.loc[schedule["participant"] == number, "first_controller"].iloc[0]
    planned = [
        {k: _plain(v) for k, v in asdict(s).items()}
        | {"first_controller": str(first), "participant_id": str(participant_id)}
        for s in specs
    ]
    store_settings = {
        "cohort": cohort,
        "device": kind,
        "quick": bool(quick),
        "trials": trials,
        "hic": settings.hic,
        "format": 1,
    }
    return SessionPlan(
        session_id=sid,
        protocol=protocol,
        participant_id=str(participant_id),
        participant=number,
        seed=seed,
        device_kind=kind,
        protocol_spec=pspec,
        settings=settings,
        specs=specs,
        planned=planned,
        store_settings=store_settings,
    )


def _spec_of(planned: dict[str, Any]) -> TrialSpec:
    kinds = {"int": int, "str": str, "bool": bool, "float": float}
    return TrialSpec(**{f.name: kinds[str(f.type)](planned[f.name]) for f in fields(TrialSpec)})


# ------------------------------------------------------------------------------ the runner


@dataclass(frozen=True)
class SessionRunResult:
    """What one ``soie session run`` did.

    Attributes
    ----------
    session_id : str
    recorded : list of int
        Trial indices recorded by this run, in order.
    already_done : int
        Trials that were recorded before this run.
    status : SessionStatus
        The store's status after the run.
    marked : int
        Trials of this run flagged ``device_fault``.
    wall_s : float
        Wall time of the run, s.
    """

    session_id: str
    recorded: list[int]
    already_done: int
    status: SessionStatus
    marked: int
    wall_s: float

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``soie session run --json``."""
        out = self.status.to_dict()
        out.update(
            recorded_now=len(self.recorded),
            already_done=self.already_done,
            marked=self.marked,
            wall_s=self.wall_s,
        )
        return out


def open_store(root: str | Path, *, create: bool = False) -> SessionStore:
    """A session store folder; with ``create`` False it must already hold a store.

    Parameters
    ----------
    root : path
        The ``--store`` folder.
    create : bool
        Create the store if it is missing.
    """
    path = Path(root)
    if not create and not (path / "store.sqlite").is_file():
        raise InputError(f"no session store in {path}: run `soie session run --store {path}`")
    return SessionStore(path)


def _sleep_until(deadline: float) -> None:
    """Sleep until ``time.perf_counter()`` reaches ``deadline`` (bounded steps)."""
    for _ in range(1_000_000):
        left = deadline - time.perf_counter()
        if left <= 0:
            return
        time.sleep(min(left, 0.5))


def run_session(
    store: str | Path | SessionStore,
    participant_id: str,
    *,
    protocol: str = "human-robot",
    device: str = "sim",
    seed: int = 0,
    speed: float = 1.0,
    cohort: int = 12,
    quick: bool = False,
    trials: int | None = None,
    realtime: bool = False,
    on_trial: Callable[[TrialSpec, TrialOutcome], None] | None = None,
) -> SessionRunResult:
    """Run (or resume) a participant's session, recording each trial as it ends.

    Parameters
    ----------
    store : path or SessionStore
        The store folder (created if missing).
    participant_id : str
        ``P01`` ... (:func:`participant_number`).
    protocol : str
        ``"human-robot"``.
    device : str
        ``"sim"`` or ``"udp://HOST:PORT"``.
    seed : int
        Root seed; part of the session (a resume must give the same).
    speed : float
        Speed-up factor over real time (dimensionless, > 0), or 0 for as fast as possible
        (module docstring).
    cohort : int
        Cohort size of the counterbalancing. 12.
    quick : bool
        Shortened timing (:data:`QUICK`); part of the session.
    trials : int, optional
        Only the first N trials; part of the session.
    realtime : bool
        On a device, run each trial's control loop under SCHED_FIFO (Linux, needs the
        privilege; :func:`soie.rt.run_loop`).
    on_trial : callable, optional
        Called as ``on_trial(spec, outcome)`` after each trial is recorded.

    Returns
    -------
    SessionRunResult
    """
    tic = time.perf_counter()
    if not (isinstance(speed, int | float) and math.isfinite(speed) and speed >= 0):
        raise InputError(f"--speed must be a number >= 0 (0: as fast as possible), got {speed!r}")
    plan = plan_session(
        participant_id,
        protocol=protocol,
        device=device,
        seed=seed,
        cohort=cohort,
        quick=quick,
        trials=trials,
    )
    st = store if isinstance(store, SessionStore) else SessionStore(store)
    sid = plan.session_id
    planned = plan.planned
    if sid in st.sessions():
        planned = st.planned(sid)  # the stored plan is the plan; the settings must match
    st.open_session(
        sid,
        protocol=protocol,
        participant=plan.participant_id,
        seed=seed,
        planned=planned,
        settings=plan.store_settings,
    )
    specs = [_spec_of(p) for p in planned]
    done = st.completed(sid)
    todo = [s for s in specs if s.index not in done]
    recorded: list[int] = []
    marked = 0
    if todo:
        with _trial_source(plan, device, realtime) as participant:
            timeline = _plan_timeline(
                participant, specs, spec=plan.protocol_spec, execute=False
            ).timeline
            rows = {int(r["index"]): r for r in timeline.to_dict(orient="records")}
            first = todo[0].index
            anchor_session = 0.0 if first == 0 else float(rows[first]["rest_start_s"])
            anchor_wall = time.perf_counter()
            for spec in todo:
                row = rows[spec.index]
                if speed > 0 and plan.device_kind != "sim":
                    _sleep_until(anchor_wall + (row["start_s"] - anchor_session) / speed)
                outcome = participant.run_trial(spec)
                if speed > 0:
                    if plan.device_kind == "sim":
                        _sleep_until(anchor_wall + (row["stop_s"] - anchor_session) / speed)
                    else:  # the trial ran in real time: the next waits count from now
                        anchor_wall, anchor_session = time.perf_counter(), float(row["stop_s"])
                measures = dict(outcome.measures)
                for k in (
                    "rest_start_s",
                    "centre_wait_s",
                    "countdown_restarts",
                    "start_s",
                    "stop_s",
                ):
                    measures[k] = _plain(row[k])
                st.record_trial(
                    sid, spec.index, outcome.samples, measures=measures, flags=outcome.flags
                )
                recorded.append(spec.index)
                marked += bool(outcome.flags.get("device_fault", False))
                if on_trial is not None:
                    on_trial(spec, TrialOutcome(outcome.samples, measures, outcome.flags))
    return SessionRunResult(
        session_id=sid,
        recorded=recorded,
        already_done=len(done),
        status=st.status(sid),
        marked=marked,
        wall_s=time.perf_counter() - tic,
    )


class _trial_source:
    """Context manager: the participant side of a plan (opens and closes a device link)."""

    def __init__(self, plan: SessionPlan, device: str, realtime: bool) -> None:
        self.plan = plan
        self.device = device
        self.realtime = realtime
        self._link: Any = None

    def __enter__(self) -> Any:
        plan = self.plan
        if plan.device_kind == "sim":
            from soie.sim.population import draw_humans

            human = draw_humans(plan.participant + 1, seed=plan.seed)[plan.participant]
            return _sim_participant(human, plan.settings)
        from soie.device.udp import UdpDevice, parse_udp_url

        host, port = parse_udp_url(self.device)
        self._link = UdpDevice(host, port)
        return DeviceParticipant(
            self._link,
            seed=plan.seed,
            participant=plan.participant,
            robot_std_deg=plan.settings.robot_std_deg,
            realtime=self.realtime,
        )

    def __exit__(self, *exc: object) -> None:
        if self._link is not None:
            self._link.close()


# ------------------------------------------------------------------------------ status, export


def _session_ids(st: SessionStore, protocol: str, participant_id: str | None) -> list[str]:
    if participant_id is None:
        return st.sessions()
    sid = session_id(protocol, participant_id)
    if sid not in st.sessions():
        raise InputError(f"no session of participant {participant_id!r} in {st.root}")
    return [sid]


def session_status(
    store: str | Path, *, participant_id: str | None = None, protocol: str = "human-robot"
) -> dict[str, Any]:
    """The status of one session, or of every session of a store with their totals.

    Parameters
    ----------
    store : path
        The store folder (must exist).
    participant_id : str, optional
        One participant's session; all sessions if None.
    protocol : str
        The session's protocol. ``"human-robot"``.

    Returns
    -------
    dict
        ``completed_trials``, ``expected_trials``, ``duplicates``, ``corrupt``,
        ``orphans``, ``complete`` (and ``session_id``, ``next_trial`` for one session;
        ``sessions``, a list of those, for all).
    """
    st = open_store(store)
    ids = _session_ids(st, protocol, participant_id)
    per = [st.status(s).to_dict() for s in ids]
    if participant_id is not None:
        return per[0]
    keys = ("completed_trials", "expected_trials", "duplicates", "corrupt", "orphans")
    out: dict[str, Any] = {k: sum(int(d[k]) for d in per) for k in keys}
    out["complete"] = all(d["complete"] for d in per) if per else False
    out["sessions"] = per
    return out


def export_sessions(
    store: str | Path, out_dir: str | Path, *, participant_id: str | None = None
) -> dict[str, Any]:
    """Write the analysis-ready tables of a store.

    Files in ``out_dir``:

    - ``trials.parquet`` and ``trials.csv``: one row per recorded trial whose file matches
      its checksum, with the columns the human-robot analysis reads
      (:func:`soie.experiments.human_analysis.analyse`): ``participant`` (the ID),
      ``participant_number``, ``session_id``, ``index``, the plan (``phase``, ``block``,
      ``half``, ``trial_in_block``, ``controller``, ``condition``, ...), the measures
      (``human_error_deg``, ``effort_Nm``, ``robot_error_deg``, ``human_noise``,
      ``robot_noise``, ...), the timeline and the flags (``flag_device_fault``, ...);
    - ``samples.parquet``: every trial's time series, keyed by ``session_id`` and
      ``index``;
    - ``condition_means.csv``: :func:`soie.experiments.human_analysis.condition_means` of
      the trials without ``device_fault`` (when there are interaction trials);
    - ``export.json``: the counts below.

    Parameters
    ----------
    store : path
        The store folder (must exist).
    out_dir : path
        Output folder (created).
    participant_id : str, optional
        Only this participant's session.

    Returns
    -------
    dict
        ``sessions``, ``trials``, ``skipped_corrupt``, ``marked``, ``samples``, ``files``.
    """
    from soie.experiments.human_analysis import condition_means

    st = open_store(store)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a folder")
    ids = _session_ids(st, "human-robot", participant_id)
    tables: list[pd.DataFrame] = []
    samples: list[pd.DataFrame] = []
    skipped = 0
    for sid in ids:
        table = st.trial_table(sid)
        if table.empty:
            continue
        keep = []
        for idx in table["trial_index"].tolist():
            try:
                ts = st.read_trial(sid, int(idx))
            except InputError:
                skipped += 1
                continue
            keep.append(int(idx))
            samples.append(ts.assign(session_id=sid, index=int(idx)))
        t = table[table["trial_index"].isin(keep)].copy()
        _, pid = _split_session_id(sid)
        t["participant_number"] = t["participant"]
        t["participant"] = t["participant_id"] if "participant_id" in t else pid
        t = t.drop(columns=["index", "participant_id"], errors="ignore")
        t = t.rename(columns={"trial_index": "index"})
        tables.append(t)
    trials = pd.concat(tables, ignore_index=True) if tables else pd.DataFrame()
    if not trials.empty:
        lead = ["participant", "participant_number", "session_id", "index"]
        trials = trials[lead + [c for c in trials.columns if c not in lead]]
    out.mkdir(parents=True, exist_ok=True)
    files = [
        write_frame(trials, out / "trials.parquet"),
        write_frame(trials, out / "trials.csv"),
    ]
    smp = pd.concat(samples, ignore_index=True) if samples else pd.DataFrame()
    if not smp.empty:
        lead = ["session_id", "index"]
        smp = smp[lead + [c for c in smp.columns if c not in lead]]
    files.append(write_frame(smp, out / "samples.parquet"))
    marked = 0
    if not trials.empty and "flag_device_fault" in trials:
        marked = int(trials["flag_device_fault"].fillna(False).astype(bool).sum())
    good = trials
    if marked:
        good = trials[~trials["flag_device_fault"].fillna(False).astype(bool)]
    if not good.empty and (good["phase"] == "interaction").any():
        files.append(write_frame(condition_means(good), out / "condition_means.csv"))
    summary = {
        "sessions": len(ids),
        "trials": len(trials),
        "skipped_corrupt": skipped,
        "marked": marked,
        "samples": len(smp),
        "files": [str(Path(f).name) for f in files] + ["export.json"],
    }
    atomic_write_json(out / "export.json", summary)
    return summary
