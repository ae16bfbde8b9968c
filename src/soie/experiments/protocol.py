"""The human-robot protocol (Methods, "Experiment protocol and procedure"), device-agnostic.

Per participant: EMG calibration (flexion then extension holds at 1-4 Nm), 10 solo trials,
then 8 blocks of 10 interaction trials: 4 blocks with one controller (SOIE or the
high-impedance controller HIC), then 4 with the other, each block one noise condition
(robot-human: SN, SS, NS, NN), in a random order. Trials last 20 s; before each, a 5 s rest,
then the start gate (the trial is armed only once the cursor is at the centre of the
screen, so a participant can take a break by keeping it away), then a 3 s countdown that
restarts if the cursor leaves the centre. The tracking error is shown after each trial.

Randomisation (deterministic for a seed; a cohort-level stream, so it balances across the
participants of the cohort):

- **controller order**: exactly half of the participants (one more of one kind for an odd
  number) start with SOIE, who is drawn at random;
- **condition order**: ``balance="latin"`` (default) takes each participant's order of the
  four conditions, for each controller, from a randomly relabelled Williams Latin square,
  its rows dealt evenly across participants in a random order, so every condition is in
  every block position equally often per controller (exactly so for a multiple of four
  participants) and each condition follows each other equally often. ``balance="random"``
  draws an independent random permutation per participant and controller (the paper says
  only "random order").

The participant (or device) side is the :class:`Participant` protocol: a simulated
participant (:class:`soie.experiments.participant.SimulatedParticipant`) implements it now,
and a real set-up can implement the same five members later. :func:`run_session` drives it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Literal, Protocol, runtime_checkable

import numpy as np
import pandas as pd

from soie._errors import InputError
from soie.analysis.emg import Calibration, CalibrationProtocol, calibration_protocol

__all__ = [
    "CONDITIONS",
    "CONTROLLERS",
    "CalibrationResult",
    "Participant",
    "ProtocolSpec",
    "SessionResult",
    "TrialSpec",
    "cohort_schedule",
    "run_session",
    "trial_specs",
    "williams_square",
]

#: Controllers compared in the human-robot experiment.
CONTROLLERS: tuple[str, ...] = ("SOIE", "HIC")
#: Noise conditions, robot-human (S sharp, N noisy).
CONDITIONS: tuple[str, ...] = ("SN", "SS", "NS", "NN")
#: Seed-sequence spawn key of the protocol's randomisation (participants use (i,)).
_PROTOCOL_STREAM = (1_000_003,)


@dataclass(frozen=True)
class ProtocolSpec:
    """Counts and timing of the protocol.

    Attributes
    ----------
    n_solo : int
        Solo trials before the interaction trials. Paper: 10.
    trials_per_block : int
        Trials per block (one condition, one controller). Paper: 10.
    trial_s, rest_s, countdown_s : float
        Trial length, rest before a trial, countdown, s. Paper: 20, 5, 3.
    conditions, controllers : tuple of str
        Paper: SN, SS, NS, NN and SOIE, HIC.
    balance : {"latin", "random"}
        How condition orders are randomised (module docstring).
    calibration : CalibrationProtocol
        The EMG calibration (:func:`soie.analysis.emg.calibration_protocol`).
    """

    n_solo: int = 10
    trials_per_block: int = 10
    trial_s: float = 20.0
    rest_s: float = 5.0
    countdown_s: float = 3.0
    conditions: tuple[str, ...] = CONDITIONS
    controllers: tuple[str, ...] = CONTROLLERS
    balance: Literal["latin", "random"] = "latin"
    calibration: CalibrationProtocol = field(default_factory=calibration_protocol)

    def __post_init__(self) -> None:
        for name in ("n_solo", "trials_per_block"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < (0 if name == "n_solo" else 1):
                raise InputError(
                    f"{name} must be an integer >= {0 if name == 'n_solo' else 1}, got {v!r}"
                )
        for name in ("trial_s", "rest_s", "countdown_s"):
            v = float(getattr(self, name))
            if not math.isfinite(v) or v < 0 or (name == "trial_s" and v == 0):
                raise InputError(f"{name} must be a finite number of seconds >= 0, got {v!r}")
        if len(set(self.conditions)) != len(self.conditions) or not self.conditions:
            raise InputError("conditions must be distinct names")
        unknown = sorted(set(self.conditions) - set(CONDITIONS))
        if unknown:
            raise InputError(f"unknown condition(s) {unknown}: use SN, SS, NS, NN")
        if len(set(self.controllers)) != len(self.controllers) or not self.controllers:
            raise InputError("controllers must be distinct names")
        if self.balance not in ("latin", "random"):
            raise InputError(f"balance must be 'latin' or 'random', got {self.balance!r}")

    @property
    def n_blocks(self) -> int:
        """Interaction blocks: controllers x conditions (8)."""
        return len(self.controllers) * len(self.conditions)

    @property
    def n_interaction(self) -> int:
        """Interaction trials per participant (80)."""
        return self.n_blocks * self.trials_per_block

    @property
    def n_trials(self) -> int:
        """All trials per participant (90)."""
        return self.n_solo + self.n_interaction


@dataclass(frozen=True)
class TrialSpec:
    """One trial, everything a device needs to run it.

    Attributes
    ----------
    participant : int
    index : int
        Position in the session, 0-based (solo trials first).
    phase : {"solo", "interaction"}
    block : int
        Interaction block 0..7; -1 for solo trials.
    half : int
        0 for the first controller's blocks, 1 for the second's; -1 solo.
    trial_in_block : int
        0-based trial number within the block (within the solo trials for those).
    controller : str
        "SOIE" or "HIC"; "none" for solo trials.
    condition : str
        Robot-human noise condition ("SN", ...); "solo" for solo trials.
    robot_noisy, human_noisy : bool
        Robot sensing bias 7.01 deg (noisy) or 0; human cloud (noisy) or disk.
    robot_bias_deg : float
        The robot's sensing bias delta_nu, deg.
    human_partner_bias_deg : float
        The human bias the robot's SOIE assumes (2.56 sharp, 3.67 noisy; 0 solo), deg.
    robot_stiffness_Nm_per_rad, robot_damping_Nms_per_rad : float
        The robot's impedance in this trial (NaN until set by :func:`trial_specs`).
    duration_s : float
        Trial length, s.
    """

    participant: int
    index: int
    phase: str
    block: int
    half: int
    trial_in_block: int
    controller: str
    condition: str
    robot_noisy: bool
    human_noisy: bool
    robot_bias_deg: float
    human_partner_bias_deg: float
    robot_stiffness_Nm_per_rad: float = math.nan
    robot_damping_Nms_per_rad: float = math.nan
    duration_s: float = 20.0


def williams_square(k: int) -> np.ndarray:
    """A k x k Latin square from the Williams sequence (balanced for carry-over, even k).

    Row 0 is ``0, 1, k-1, 2, k-2, ...``; row r adds r modulo k.

    Parameters
    ----------
    k : int
        Number of conditions, >= 1.

    Returns
    -------
    ndarray of int, shape (k, k)
    """
    if isinstance(k, bool) or not isinstance(k, int) or k < 1:
        raise InputError(f"k must be an integer >= 1, got {k!r}")
    first = [0]
    lo, hi = 1, k - 1
    take_lo = True
    while len(first) < k:
        first.append(lo if take_lo else hi)
        if take_lo:
            lo += 1
        else:
            hi -= 1
        take_lo = not take_lo
    row = np.array(first)
    return np.array([(row + r) % k for r in range(k)])


def cohort_schedule(
    n_participants: int,
    *,
    seed: int = 0,
    spec: ProtocolSpec | None = None,
    robot_bias_deg: float = 7.01,
    human_bias_deg: tuple[float, float] = (2.56, 3.67),
) -> pd.DataFrame:
    """The trial list of a cohort: one row per trial of every participant, in session order.

    Parameters
    ----------
    n_participants : int
        Participants, >= 1.
    seed : int
        Seed of the randomisation.
    spec : ProtocolSpec, optional
        Counts and timing (paper defaults).
    robot_bias_deg : float
        The noisy robot's sensing bias, deg. 7.01.
    human_bias_deg : (float, float)
        The human bias the robot's SOIE assumes, (sharp, noisy), deg. (2.56, 3.67).

    Returns
    -------
    pandas.DataFrame
        The fields of :class:`TrialSpec` (robot gains NaN) plus ``first_controller``.
    """
    p = ProtocolSpec() if spec is None else spec
    if (
        isinstance(n_participants, bool)
        or not isinstance(n_participants, int | np.integer)
        or n_participants < 1
    ):
        raise InputError(
            f"the number of participants must be an integer >= 1, got {n_participants!r}"
        )
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")
    n = int(n_participants)
    rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=_PROTOCOL_STREAM))
    ctrl = list(p.controllers)
    k_c = len(ctrl)
    # Controller order: the first controller dealt evenly, then shuffled across participants.
    first_idx = rng.permutation(np.arange(n) % k_c)
    conds = list(p.conditions)
    k = len(conds)
    square = williams_square(k)
    relabel = rng.permutation(k)
    orders: dict[tuple[int, str], list[str]] = {}
    for c in ctrl:
        if p.balance == "latin":
            rows = rng.permutation(np.arange(n) % k)
            for i in range(n):
                orders[(i, c)] = [conds[relabel[j]] for j in square[rows[i]]]
        else:
            for i in range(n):
                orders[(i, c)] = [conds[j] for j in rng.permutation(k)]
    records: list[dict[str, Any]] = []
    s_bias, n_bias = (float(v) for v in human_bias_deg)
    for i in range(n):
        seq = [ctrl[(first_idx[i] + h) % k_c] for h in range(k_c)]
        trials: list[dict[str, Any]] = []
        for j in range(p.n_solo):
            trials.append(
                {
                    "phase": "solo",
                    "block": -1,
                    "half": -1,
                    "trial_in_block": j,
                    "controller": "none",
                    "condition": "solo",
                    "robot_noisy": False,
                    "human_noisy": False,
                    "robot_bias_deg": 0.0,
                    "human_partner_bias_deg": 0.0,
                }
            )
        block = 0
        for h, c in enumerate(seq):
            for cond in orders[(i, c)]:
                robot_noisy = cond[0] == "N"
                human_noisy = cond[1] == "N"
                for j in range(p.trials_per_block):
                    trials.append(
                        {
                            "phase": "interaction",
                            "block": block,
                            "half": h,
                            "trial_in_block": j,
                            "controller": c,
                            "condition": cond,
                            "robot_noisy": robot_noisy,
                            "human_noisy": human_noisy,
                            "robot_bias_deg": robot_bias_deg if robot_noisy else 0.0,
                            "human_partner_bias_deg": n_bias if human_noisy else s_bias,
                        }
                    )
                block += 1
        for index, fields in enumerate(trials):
            trial = TrialSpec(participant=i, index=index, duration_s=p.trial_s, **fields)
            records.append(asdict(trial) | {"first_controller": seq[0]})
    return pd.DataFrame.from_records(records)


def trial_specs(
    schedule: pd.DataFrame,
    gains: dict[tuple[str, str], tuple[float, float]] | None = None,
    *,
    participant: int | None = None,
) -> list[TrialSpec]:
    """The :class:`TrialSpec` list of a schedule, with the robot's gains filled in.

    Parameters
    ----------
    schedule : pandas.DataFrame
        From :func:`cohort_schedule`.
    gains : dict, optional
        ``(controller, condition) -> (stiffness Nm/rad, damping Nm s/rad)``; solo trials
        get ``("none", "solo")`` if present, else 0.
    participant : int, optional
        Keep only this participant's trials.
    """
    df = schedule if participant is None else schedule[schedule["participant"] == participant]
    names = [f for f in TrialSpec.__dataclass_fields__]
    out = []
    for row in df[names].to_dict(orient="records"):
        if gains is not None:
            key = (str(row["controller"]), str(row["condition"]))
            if key in gains:
                row["robot_stiffness_Nm_per_rad"], row["robot_damping_Nms_per_rad"] = gains[key]
            elif row["phase"] == "solo":
                row["robot_stiffness_Nm_per_rad"], row["robot_damping_Nms_per_rad"] = 0.0, 0.0
            else:
                raise InputError(f"no robot gains for controller {key[0]} in condition {key[1]}")
        out.append(_spec_from_row({str(k): v for k, v in row.items()}))
    return out


def _spec_from_row(row: dict[str, Any]) -> TrialSpec:
    """A TrialSpec with plain Python values (a table row holds numpy scalars)."""
    kinds = {"int": int, "str": str, "bool": bool, "float": float}
    values = {}
    for name, f in TrialSpec.__dataclass_fields__.items():
        cast = kinds[str(f.type)]
        values[name] = cast(row[name])
    return TrialSpec(**values)


# ------------------------------------------------------------------------------ the device side


@dataclass(frozen=True, eq=False)
class CalibrationResult:
    """The EMG calibration of one participant.

    Attributes
    ----------
    flexor, extensor : soie.analysis.emg.Calibration
        Fitted ``tau = a u + b`` of each muscle.
    duration_s : float
        Time the calibration took, s.
    recording : object
        The raw recording (device-specific; :class:`soie.sim.emg.CalibrationRecording`
        for a simulated participant), or None.
    """

    flexor: Calibration
    extensor: Calibration
    duration_s: float
    recording: Any = None


@runtime_checkable
class Participant(Protocol):
    """The participant/device side of the protocol.

    A simulated participant implements it by simulation (simulated time); a real set-up
    (a Hi5 with its real-time controller and a person) by waiting on the hardware. Every
    trial's robot settings are in its :class:`TrialSpec`.
    """

    #: True when :meth:`run_trials` may be given many trials at once (their outcomes do
    #: not depend on what happens between them); False: one trial per call, in order.
    batch_trials: bool

    def calibrate(self, protocol: CalibrationProtocol) -> CalibrationResult:
        """Run the EMG calibration and return the fitted torque models.

        Parameters
        ----------
        protocol : CalibrationProtocol
            The holds to request.
        """
        ...

    def time_to_centre(self) -> float:
        """Block until the cursor is at the centre; return the seconds it took."""
        ...

    def hold_centre(self, seconds: float) -> bool:
        """Run the countdown; True if the cursor stayed at the centre throughout.

        Parameters
        ----------
        seconds : float
            Countdown length, s.
        """
        ...

    def run_trials(self, trials: Sequence[TrialSpec]) -> pd.DataFrame:
        """Run trials in order; one row per trial, with ``index`` and ``human_error_deg``.

        Parameters
        ----------
        trials : sequence of TrialSpec
            One trial, or several when ``batch_trials`` is True.
        """
        ...

    def show_score(self, trial: TrialSpec, error_deg: float) -> None:
        """Show the trial's tracking error to the participant.

        Parameters
        ----------
        trial : TrialSpec
            The trial just run.
        error_deg : float
            Its tracking error, deg.
        """
        ...


@dataclass(frozen=True, eq=False)
class SessionResult:
    """One participant's session.

    Attributes
    ----------
    calibration : CalibrationResult
    timeline : pandas.DataFrame
        One row per trial: ``index``, ``rest_start_s``, ``centre_wait_s``,
        ``countdown_restarts``, ``start_s``, ``stop_s`` (session time, s, from the start
        of the calibration).
    trials : pandas.DataFrame or None
        The device's trial rows merged with the timeline; None when not executed.
    specs : list of TrialSpec
    """

    calibration: CalibrationResult
    timeline: pd.DataFrame
    trials: pd.DataFrame | None
    specs: list[TrialSpec]


def run_session(
    participant: Participant,
    specs: Sequence[TrialSpec],
    *,
    spec: ProtocolSpec | None = None,
    execute: bool = True,
    max_restarts: int = 100,
) -> SessionResult:
    """Run one participant's session: calibration, then every trial behind the start gate.

    Parameters
    ----------
    participant : Participant
        The participant/device side.
    specs : sequence of TrialSpec
        The session's trials in order (:func:`trial_specs`).
    spec : ProtocolSpec, optional
        Timing (rest, countdown) and the calibration.
    execute : bool
        Run the trials. False plans the timeline only (calibration and gating) and leaves
        the trials to the caller, e.g. to simulate a whole cohort in one batch.
    max_restarts : int
        Countdown restarts allowed before a trial is given up as an error.

    Returns
    -------
    SessionResult
    """
    p = ProtocolSpec() if spec is None else spec
    if not isinstance(participant, Participant):
        raise InputError("participant must implement soie.experiments.protocol.Participant")
    cal = participant.calibrate(p.calibration)
    clock = float(cal.duration_s)
    rows = []
    done: list[pd.DataFrame] = []
    immediate = execute and not participant.batch_trials
    for t in specs:
        rest_start = clock
        clock += p.rest_s
        wait = float(participant.time_to_centre())
        clock += wait
        restarts = 0
        while not participant.hold_centre(p.countdown_s):
            restarts += 1
            if restarts > max_restarts:
                raise InputError(
                    f"trial {t.index}: the cursor never stayed at the centre for the countdown"
                )
            clock += p.countdown_s + float(participant.time_to_centre())
        clock += p.countdown_s
        start = clock
        clock += t.duration_s
        rows.append(
            {
                "index": t.index,
                "rest_start_s": rest_start,
                "centre_wait_s": wait,
                "countdown_restarts": restarts,
                "start_s": start,
                "stop_s": clock,
            }
        )
        if immediate:
            one = participant.run_trials([t])
            participant.show_score(t, float(one["human_error_deg"].iloc[0]))
            done.append(one)
    timeline = pd.DataFrame.from_records(
        rows,
        columns=[
            "index",
            "rest_start_s",
            "centre_wait_s",
            "countdown_restarts",
            "start_s",
            "stop_s",
        ],
    )
    trials = None
    if execute:
        if participant.batch_trials:
            res = participant.run_trials(list(specs))
            for t, err in zip(specs, res["human_error_deg"], strict=True):
                participant.show_score(t, float(err))
        else:
            res = pd.concat(done, ignore_index=True) if done else pd.DataFrame({"index": []})
        trials = res.merge(timeline, on="index", how="left")
    return SessionResult(calibration=cal, timeline=timeline, trials=trials, specs=list(specs))
