"""The robot-robot experiment as a crash-safe session: ``soie session run --protocol robot-robot``.

The plan
    The paper's 192 trials (:mod:`soie.experiments.robot_robot`: each robot's sensing bias
    b1, b2 in 0..7 deg, 8 x 8 conditions, each with the ``soie``, ``high`` and ``low``
    controllers; ``--quick``: biases 0, 3, 7 deg, 27 trials) in a random order fixed by the
    seed (``SeedSequence(seed, spawn_key=(40,))``'s permutation). Each trial's gains are
    those of the simulated experiment: robot 1 ``map.lookup(b1, b2)``, robot 2
    ``map.lookup(b2, b1)`` for SOIE, the map's lambda_max / lambda_min on both robots for
    high / low, the map being the one of the chosen reading (``--reading``). ``--hand``
    records that an experimenter's relaxed hand is in handle 2 (on ``sim`` the simulated
    hand is put there, as in ``soie robot-robot``). The plan is stored when the session is
    created; a resume with other settings is refused, naming each that differs.
Trials
    ``sim``: each trial is the simulated experiment's trial of that condition and controller,
    with the condition's own random stream
    (:func:`soie.experiments.robot_robot.trial_seed`), so the session's measures are those
    of ``soie robot-robot`` for the same seed whatever the order, and a resumed session is
    bit for bit the uninterrupted one. ``udp://HOST:PORT``: both handles of a rig
    (:mod:`soie.device.two_handles`; handle 2 on the next port), both controllers in one
    1 kHz loop, each robot's sensing noise from ``SeedSequence(seed, spawn_key=(41, trial,
    robot))``; a trial with a watchdog trip or a stale read is marked ``device_fault``.
Measures
    Both paths record the same 100 Hz columns (:data:`SAMPLE_COLUMNS`) and compute the
    measures with :func:`soie.experiments.robot_robot_measures.trial_measures`, the
    simulated experiment's; :func:`analyse_robot_robot` applies its
    :func:`~soie.experiments.robot_robot_measures.summarise` to an export's trials.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from soie._errors import InputError
from soie.data.store import SessionStore
from soie.model import DEG_PER_RAD
from soie.session.plan import plain_value

__all__ = [
    "PROTOCOL",
    "SAMPLE_COLUMNS",
    "RobotRobotPlan",
    "RobotRobotTrial",
    "analyse_robot_robot",
    "plan_robot_robot",
    "reading_impedance_map",
    "run_robot_robot_session",
    "simulated_trial",
]

#: The protocol's name.
PROTOCOL = "robot-robot"
#: The 100 Hz columns of a recorded trial (robot i = 1, 2): time_s, valid, target_deg, and
#: per robot angle_deg_i, sensed_target_deg_i, decoded_target_deg_i,
#: interaction_torque_Nm_i, motor_torque_Nm_i (deg, Nm).
SAMPLE_COLUMNS: tuple[str, ...] = (
    "time_s",
    "valid",
    "target_deg",
    *(
        f"{name}_{i}"
        for i in (1, 2)
        for name in (
            "angle_deg",
            "sensed_target_deg",
            "decoded_target_deg",
            "interaction_torque_Nm",
            "motor_torque_Nm",
        )
    ),
)
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$")
_ORDER_KEY = 40
_DEVICE_KEY = 41
_SIGMA_DEG = 0.05


@dataclass(frozen=True)
class RobotRobotTrial:
    """One planned trial of the robot-robot session.

    Attributes
    ----------
    index : int
        Place in the session's order (0-based).
    trial : int
        The trial's number in ``soie robot-robot``'s table (condition-major order).
    controller : str
        ``soie``, ``high`` or ``low``.
    bias_1_deg, bias_2_deg : float
        Robot 1's and robot 2's sensing bias, deg.
    lambda_1, lambda_2 : float
        Their impedance, Nm/deg.
    rho_s : float
        Damping ratio D / K of both, s.
    """

    index: int
    trial: int
    controller: str
    bias_1_deg: float
    bias_2_deg: float
    lambda_1: float
    lambda_2: float
    rho_s: float

    @property
    def stiffness(self) -> np.ndarray:
        """K_c of both robots, Nm/rad, shape (2,)."""
        return np.array([self.lambda_1, self.lambda_2]) * DEG_PER_RAD


@dataclass(frozen=True, eq=False)
class RobotRobotPlan:
    """Everything fixed when a robot-robot session is created.

    Attributes
    ----------
    session_id : str
    label : str
        The session's ``--participant`` (``R01`` by default).
    seed : int
    device_kind : str
        ``"sim"`` or ``"udp"``.
    reading : str
    hand : bool
    motor_std_Nm : float
    trials : list of RobotRobotTrial
    planned : list of dict
        What the store keeps per trial.
    store_settings : dict
        The settings a resume must match.
    """

    session_id: str
    label: str
    seed: int
    device_kind: str
    reading: str
    hand: bool
    motor_std_Nm: float
    trials: list[RobotRobotTrial] = field(repr=False)
    planned: list[dict[str, Any]] = field(repr=False)
    store_settings: dict[str, Any] = field(default_factory=dict)


def reading_impedance_map(reading: str, motor_std_Nm: float | None = None) -> Any:
    """The SOIE impedance map a robot-robot session's gains come from (Fig. 2A).

    Parameters
    ----------
    reading : str
        The reading (:mod:`soie.readings`).
    motor_std_Nm : float, optional
        The motor-noise std of its model, Nm; the experiment's default if None.

    Returns
    -------
    soie.impedance_map.ImpedanceMap
        Over own x partner biases 0..7 deg, as ``soie robot-robot`` computes it.
    """
    from soie.readings import DEFAULT_MOTOR_STD_NM

    std = DEFAULT_MOTOR_STD_NM if motor_std_Nm is None else float(motor_std_Nm)
    return _impedance_map(reading, std)


def _impedance_map(reading: str, motor_std_Nm: float, hand: bool = True) -> Any:
    # As soie.experiments.robot_robot.run_robot_robot makes it: "sampled" models the run's
    # plant (its period, spring, the hand in handle 2 or not, motor and sensing noise).
    from dataclasses import replace

    from soie.experiments.robot_robot import FULL_BIASES_DEG, sampled_model
    from soie.impedance_map import impedance_map
    from soie.params import SOIEParams
    from soie.sim.dyad import DyadParams
    from soie.sim.hi5 import RelaxedHand

    full = np.asarray(FULL_BIASES_DEG)
    params = SOIEParams().with_(motor_std_Nm=float(motor_std_Nm))
    model = None
    if reading == "sampled":
        dyad = replace(
            DyadParams(), hand_2=RelaxedHand() if hand else None, motor_std_Nm=motor_std_Nm
        )
        model = sampled_model(dyad, params, _SIGMA_DEG)
    return impedance_map(full, full, params, reading=reading, sampled=model)


def plan_robot_robot(
    label: str = "R01",
    *,
    device: str = "sim",
    seed: int = 0,
    reading: str = "paper",
    hand: bool = True,
    quick: bool = False,
    trials: int | None = None,
) -> RobotRobotPlan:
    """The plan of a robot-robot session (what the store fixes when it is created).

    Parameters
    ----------
    label : str
        The session's name (``--participant``): letters, digits, ``-``, ``_``.
    device : str
        ``"sim"`` or ``"udp://HOST:PORT"`` (only its kind is part of the plan).
    seed : int
        Root seed: the order, the simulated trials' streams, the device's sensing noise.
    reading : str
        The model of the impedance map (:mod:`soie.readings`).
    hand : bool
        A relaxed hand in handle 2.
    quick : bool
        Biases 0, 3, 7 deg (27 trials) instead of 0..7 (192).
    trials : int, optional
        Only the first N trials of the order.

    Returns
    -------
    RobotRobotPlan
    """
    from soie.control.schedule import GainSchedule
    from soie.device.two_handles import pair_device_kind
    from soie.experiments.robot_robot import CONTROLLERS, FULL_BIASES_DEG, QUICK_BIASES_DEG
    from soie.readings import DEFAULT_MOTOR_STD_NM, check_reading

    if not _NAME.match(str(label)):
        raise InputError(f"session name {label!r} must be letters, digits, - or _ (e.g. R01)")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")
    name = check_reading(reading)
    kind = pair_device_kind(device)
    biases = QUICK_BIASES_DEG if quick else FULL_BIASES_DEG
    rows = [(b1, b2, c) for b1 in biases for b2 in biases for c in CONTROLLERS]
    if trials is not None and (
        isinstance(trials, bool) or not isinstance(trials, int) or not 1 <= trials <= len(rows)
    ):
        raise InputError(f"--trials must be an integer in 1..{len(rows)}, got {trials!r}")
    motor_std = float(DEFAULT_MOTOR_STD_NM)
    imap = _impedance_map(name, motor_std, hand)
    order = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(_ORDER_KEY,)))
    perm = order.permutation(len(rows))
    if trials is not None:
        perm = perm[:trials]
    specs = []
    for index, t in enumerate(perm.tolist()):
        b1, b2, c = rows[t]
        sched = GainSchedule(imap, c)
        lam1 = float(sched.lambdas(np.array([b1]), np.array([b2]))[0])
        lam2 = float(sched.lambdas(np.array([b2]), np.array([b1]))[0])
        specs.append(RobotRobotTrial(index, t, c, b1, b2, lam1, lam2, float(imap.rho_s)))
    planned = [
        {k: plain_value(v) for k, v in s.__dict__.items()} | {"reading": name, "hand": hand}
        for s in specs
    ]
    settings = {
        "device": kind,
        "reading": name,
        "hand": bool(hand),
        "quick": bool(quick),
        "trials": trials,
        "motor_std_Nm": motor_std,
        "sigma_deg": _SIGMA_DEG,
        "format": 1,
    }
    return RobotRobotPlan(
        session_id=f"{PROTOCOL}-{label}",
        label=str(label),
        seed=seed,
        device_kind=kind,
        reading=name,
        hand=bool(hand),
        motor_std_Nm=motor_std,
        trials=specs,
        planned=planned,
        store_settings=settings,
    )


def _trial_of(row: dict[str, Any]) -> RobotRobotTrial:
    keys = RobotRobotTrial.__dataclass_fields__
    return RobotRobotTrial(**{k: row[k] for k in keys})


def _dyad(hand: bool, motor_std_Nm: float) -> Any:
    from soie.sim.dyad import DyadParams
    from soie.sim.hi5 import RelaxedHand

    return replace(DyadParams(), hand_2=RelaxedHand() if hand else None, motor_std_Nm=motor_std_Nm)


def simulated_trial(
    trial: RobotRobotTrial, *, seed: int, hand: bool = True, motor_std_Nm: float | None = None
) -> tuple[pd.DataFrame, dict[str, Any]]:
    """One trial simulated exactly as ``soie robot-robot`` simulates it.

    The condition's stream :func:`soie.experiments.robot_robot.trial_seed` draws the start
    phase, the two robots' sensing noise (std 0.05 deg) and the motor noise, in the order
    the batch draws them.

    Parameters
    ----------
    trial : RobotRobotTrial
    seed : int
        The session's root seed.
    hand : bool
        A relaxed hand in handle 2.
    motor_std_Nm : float, optional
        Each motor's torque noise per 1 ms, Nm; the experiment's default if None.

    Returns
    -------
    (pandas.DataFrame, dict)
        The 100 Hz samples (:data:`SAMPLE_COLUMNS`) and the measures of
        :func:`~soie.experiments.robot_robot_measures.trial_measures`.
    """
    from soie.experiments.robot_robot import trial_seed
    from soie.readings import DEFAULT_MOTOR_STD_NM
    from soie.sim.dyad import draw_motor_noise, draw_sensing_noise, simulate_dyad
    from soie.sim.target import ROBOT_ROBOT_TARGET

    std = DEFAULT_MOTOR_STD_NM if motor_std_Nm is None else float(motor_std_Nm)
    dyad = _dyad(hand, std)
    target = ROBOT_ROBOT_TARGET
    b = np.array([[trial.bias_1_deg, trial.bias_2_deg]])
    rngs = [np.random.default_rng(trial_seed(seed, trial.bias_1_deg, trial.bias_2_deg))]
    zeros = target.zeros()
    t0 = np.array([zeros[rngs[0].integers(0, zeros.size)]])
    n_steps = round(target.duration_s / dyad.hi5.control_period_s)
    nu = draw_sensing_noise(rngs, n_steps, b, _SIGMA_DEG)
    torque_noise = None
    if dyad.hi5.torque_noise_std_Nm > 0:
        torque_noise = np.stack(
            [rng.normal(0.0, dyad.hi5.torque_noise_std_Nm, (n_steps, 2)) for rng in rngs], axis=1
        )
    zeta = draw_motor_noise(rngs, n_steps, dyad.motor_std_Nm) if dyad.motor_std_Nm > 0 else None
    K = trial.stiffness[None, :]
    result = simulate_dyad(
        target.at(t0),
        K,
        trial.rho_s * K,
        nu,
        params=dyad,
        torque_noise_Nm=torque_noise,
        motor_noise_Nm=zeta,
    )
    cols: dict[str, Any] = {
        "time_s": result.time_s,
        "valid": np.ones(result.time_s.size, dtype=bool),
        "target_deg": result.target_rad[:, 0] * DEG_PER_RAD,
    }
    for i in (0, 1):
        cols[f"angle_deg_{i + 1}"] = result.angle_rad[:, 0, i] * DEG_PER_RAD
        cols[f"sensed_target_deg_{i + 1}"] = result.sensed_target_rad[:, 0, i] * DEG_PER_RAD
        cols[f"decoded_target_deg_{i + 1}"] = result.decoded_target_rad[:, 0, i] * DEG_PER_RAD
        cols[f"interaction_torque_Nm_{i + 1}"] = result.sensed_torque_Nm[:, 0, i]
        cols[f"motor_torque_Nm_{i + 1}"] = result.motor_torque_Nm[:, 0, i]
    return pd.DataFrame(cols), _measures(result, t0_s=float(t0[0]))


def _measures(result: Any, **extra: Any) -> dict[str, Any]:
    from soie.experiments.robot_robot_measures import trial_measures

    row = trial_measures(result).iloc[0].to_dict()
    return {str(k): plain_value(v) for k, v in row.items()} | extra


def samples_result(samples: pd.DataFrame, trial: RobotRobotTrial) -> Any:
    """A one-trial :class:`soie.sim.dyad.DyadResult` of recorded samples (invalid: NaN).

    Parameters
    ----------
    samples : pandas.DataFrame
        A trial's :data:`SAMPLE_COLUMNS`.
    trial : RobotRobotTrial
        Its plan (the gains).

    Returns
    -------
    soie.sim.dyad.DyadResult
    """
    from soie.sim.dyad import DyadResult

    def pair(name: str, scale: float = 1.0) -> np.ndarray:
        a = np.stack([samples[f"{name}_{i}"].to_numpy(float) for i in (1, 2)], axis=1)
        return (a / scale)[:, None, :]

    tgt = samples["target_deg"].to_numpy(float)[:, None] / DEG_PER_RAD
    nan = np.full_like(tgt, math.nan)
    K = trial.stiffness[None, :]
    ang = pair("angle_deg", DEG_PER_RAD)
    return DyadResult(
        time_s=samples["time_s"].to_numpy(float),
        target_rad=tgt,
        target_velocity_rad_s=nan,
        target_acceleration_rad_s2=nan,
        angle_rad=ang,
        velocity_rad_s=np.full_like(ang, math.nan),
        sensed_target_rad=pair("sensed_target_deg", DEG_PER_RAD),
        interaction_torque_Nm=pair("interaction_torque_Nm"),
        sensed_torque_Nm=pair("interaction_torque_Nm"),
        motor_torque_Nm=pair("motor_torque_Nm"),
        decoded_target_rad=pair("decoded_target_deg", DEG_PER_RAD),
        stiffness_Nm_per_rad=K,
        damping_Nms_per_rad=trial.rho_s * K,
        saturated_steps=np.zeros((1, 2), dtype=np.int64),
        watchdog_trips=np.zeros((1, 2), dtype=np.int64),
    )


def run_robot_robot_session(
    store: str | Path | SessionStore,
    label: str | None = None,
    *,
    device: str = "sim",
    seed: int = 0,
    reading: str = "paper",
    hand: bool = True,
    quick: bool = False,
    trials: int | None = None,
    realtime: bool = False,
    limits: dict[str, float] | None = None,
    period_s: float = 0.001,
    on_trial: Callable[[Any, Any], None] | None = None,
) -> Any:
    """Run (or resume) a robot-robot session, recording each trial as it ends.

    Parameters
    ----------
    store : path or SessionStore
        The store folder (created if missing).
    label : str, optional
        The session's name; ``R01`` if None.
    device : str
        ``"sim"`` or ``"udp://HOST:PORT"`` (handle 1; handle 2 on the next port).
    seed : int
        Root seed; part of the session.
    reading : str
        The impedance map's model; part of the session.
    hand : bool
        A relaxed hand in handle 2; part of the session.
    quick : bool
        27 trials (biases 0, 3, 7 deg); part of the session.
    trials : int, optional
        Only the first N trials; part of the session.
    realtime : bool
        On a device, the loop under SCHED_FIFO.
    limits : dict, optional
        On a device, both controllers' safety limits (a rig's).
    period_s : float
        On a device, the control period, s.
    on_trial : callable, optional
        ``on_trial(trial, outcome)`` after each trial is recorded.

    Returns
    -------
    soie.session.run.SessionRunResult
    """
    from soie.session.record import TrialOutcome
    from soie.session.run import SessionRunResult

    tic = time.perf_counter()
    plan = plan_robot_robot(
        "R01" if label is None else label,
        device=device,
        seed=seed,
        reading=reading,
        hand=hand,
        quick=quick,
        trials=trials,
    )
    st = store if isinstance(store, SessionStore) else SessionStore(store)
    sid = plan.session_id
    planned = st.planned(sid) if sid in st.sessions() else plan.planned
    st.open_session(
        sid,
        protocol=PROTOCOL,
        participant=plan.label,
        seed=seed,
        planned=planned,
        settings=plan.store_settings,
    )
    done = st.completed(sid)
    todo = [_trial_of(p) for p in planned if int(p["index"]) not in done]
    recorded: list[int] = []
    marked = 0
    pair = None
    if todo and plan.device_kind == "udp":
        from soie.device.two_handles import PairDevice

        pair = PairDevice(device)
    try:
        for trial in todo:
            if pair is None:
                samples, measures = simulated_trial(
                    trial, seed=seed, hand=plan.hand, motor_std_Nm=plan.motor_std_Nm
                )
                flags: dict[str, Any] = {"device_fault": False}
            else:
                from soie.session.robot_robot_device import run_pair_trial

                samples, measures, flags = run_pair_trial(
                    pair,
                    trial,
                    rngs=[
                        np.random.default_rng(
                            np.random.SeedSequence(seed, spawn_key=(_DEVICE_KEY, trial.index, r))
                        )
                        for r in (1, 2)
                    ],
                    sigma_deg=_SIGMA_DEG,
                    limits=limits,
                    period_s=period_s,
                    realtime=realtime,
                )
                measures = _measures(samples_result(samples, trial)) | measures
            st.record_trial(sid, trial.index, samples, measures=measures, flags=flags)
            recorded.append(trial.index)
            marked += bool(flags.get("device_fault", False))
            if on_trial is not None:
                on_trial(trial, TrialOutcome(samples, measures, flags))
    finally:
        if pair is not None:
            pair.close()
    return SessionRunResult(
        session_id=sid,
        recorded=recorded,
        already_done=len(done),
        status=st.status(sid),
        marked=marked,
        wall_s=time.perf_counter() - tic,
    )


def analyse_robot_robot(trials: pd.DataFrame) -> dict[str, Any]:
    """Fig. 2's measures and statistics of a robot-robot export, as the simulation computes them.

    Parameters
    ----------
    trials : pandas.DataFrame
        ``soie session export``'s trials of robot-robot sessions (one row per trial with
        ``controller``, ``bias_1_deg``, ``bias_2_deg`` and the measures), or the
        ``trials.parquet`` of ``soie robot-robot``.

    Returns
    -------
    dict
        :func:`soie.experiments.robot_robot_measures.summarise` of the trials without
        ``flag_device_fault``, plus ``excluded_device_fault``.
    """
    from soie.experiments.robot_robot_measures import summarise

    need = ("controller", "bias_1_deg", "bias_2_deg", "error_rms_deg", "effort_rms_Nm")
    missing = [c for c in need if c not in trials.columns]
    if missing:
        raise InputError(
            f"the trial table lacks {', '.join(missing)}: give a robot-robot export's "
            "trials.parquet"
        )
    bad = np.zeros(len(trials), dtype=bool)
    if "flag_device_fault" in trials:
        bad = trials["flag_device_fault"].fillna(False).astype(bool).to_numpy()
    good = trials.loc[~bad]
    if good.empty:
        raise InputError("no trial without a device fault to analyse")
    out = summarise(good)
    out["excluded_device_fault"] = int(bad.sum())
    return out
