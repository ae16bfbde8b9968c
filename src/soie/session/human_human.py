"""The human-human experiment as a crash-safe session: ``--protocol human-human``.

A pair
    ``--participant P01 --partner P02``: one session of its own, ``human-human-P01-P02``,
    holding the pair's plan and both participants' calibrations (versions 1 and 2 of the
    session's calibration, each ``reason`` naming whose it is: ``first P01``). The
    participant is partner 0 of the pair, the partner partner 1; their numbers (the IDs'
    numbers, 1..44 for Börner et al.'s 22 pairs) pick the simulated participants on
    ``sim``: P01 and P02 are pair 0 of ``soie human-human``'s simulation.
The plan
    Four blocks of 10 trials, one per feedback pair of ``soie.experiments.
    human_human_dyad.BLOCKS`` (SN, SS, NS, NN: partner 0's then partner 1's view, S sharp,
    N noisy), in an order fixed by the seed (``SeedSequence(seed, spawn_key=(50,))``'s
    permutation), as :mod:`soie.experiments.human_human_dyad` simulates them; each
    participant's condition is self-partner (in block SN partner 0 is in SN, partner 1 in
    NS). Calibration comes first, for each participant.
Trials
    ``sim``: each trial is the simulated experiment's trial of that pair, block and trial
    (:func:`~soie.experiments.human_human_dyad.simulate_round`), from the participants' own
    streams, with the haptic estimates learnt over the block's earlier trials, rebuilt on a
    resume from what those trials recorded: a resumed session is bit for bit the
    uninterrupted one. ``udp://HOST:PORT``: both handles of a rig
    (:mod:`soie.device.two_handles`); the device renders only the spring, both motors are
    commanded 0 Nm, and a trial's 100 Hz samples are both handles' (the rig's screens show
    each participant their feedback). On a device without EMG the cocontraction is NaN.
Measures
    Per participant i = 1, 2: ``error_deg_i`` (RMS of the handle angle minus the target,
    deg), ``cocontraction_Nm_i`` and on ``sim`` the learner's state. The export's
    ``human_data.csv`` (:func:`soie.session.human_human_tables.human_data_table`) is the
    per-condition table that ``soie fit-human --data`` reads;
    :func:`~soie.session.human_human_tables.analyse_human_human` gives the simulated
    experiment's condition table and noise effects.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from soie._errors import InputError
from soie.data.store import SessionStore
from soie.model import DEG_PER_RAD
from soie.session.plan import participant_number, plain_value

__all__ = [
    "COHORT",
    "PROTOCOL",
    "HumanHumanPlan",
    "plan_human_human",
    "run_human_human_session",
]

#: The protocol's name.
PROTOCOL = "human-human"
#: Participant numbers go up to this (Börner et al.: 22 pairs).
COHORT = 44
_ORDER_KEY = 50
_DEVICE_LAST = 4
_FELT = ("felt_haptic_bias_deg", "felt_haptic_std_deg", "felt_haptic_tau_s")


@dataclass(frozen=True, eq=False)
class HumanHumanPlan:
    """Everything fixed when a pair's session is created.

    Attributes
    ----------
    session_id : str
    participants : (str, str)
        Partner 0's and partner 1's IDs.
    numbers : (int, int)
        Their 0-based numbers.
    seed : int
    device_kind : str
    planned : list of dict
        One per trial: ``index``, ``block``, ``block_number``, ``trial_in_block``,
        ``condition_1``, ``condition_2``, ``participant_1``, ``participant_2``.
    store_settings : dict
    """

    session_id: str
    participants: tuple[str, str]
    numbers: tuple[int, int]
    seed: int
    device_kind: str
    planned: list[dict[str, Any]] = field(repr=False)
    store_settings: dict[str, Any] = field(default_factory=dict)


def plan_human_human(
    participant: str,
    partner: str,
    *,
    device: str = "sim",
    seed: int = 0,
    trials: int | None = None,
) -> HumanHumanPlan:
    """The plan of a pair's session.

    Parameters
    ----------
    participant, partner : str
        Partner 0's and partner 1's IDs, ending in their numbers 1..44.
    device : str
        ``"sim"`` or ``"udp://HOST:PORT"``.
    seed : int
        Root seed: the block order, the simulated participants and their trials.
    trials : int, optional
        Only the first N trials.

    Returns
    -------
    HumanHumanPlan
    """
    from soie.device.two_handles import pair_device_kind
    from soie.experiments.human_human_dyad import BLOCKS, DyadSettings

    if partner is None:
        raise InputError("--protocol human-human needs --partner ID (e.g. --partner P02)")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")
    n0 = participant_number(participant, COHORT)
    n1 = participant_number(partner, COHORT)
    if n0 == n1:
        raise InputError(f"--participant {participant} and --partner {partner} are one person")
    kind = pair_device_kind(device)
    per_block = DyadSettings().trials_per_block
    total = per_block * len(BLOCKS)
    if trials is not None and (
        isinstance(trials, bool) or not isinstance(trials, int) or not 1 <= trials <= total
    ):
        raise InputError(f"--trials must be an integer in 1..{total}, got {trials!r}")
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(_ORDER_KEY,)))
    order = rng.permutation(len(BLOCKS)).tolist()
    planned: list[dict[str, Any]] = []
    for b in order:
        block = BLOCKS[b]
        for j in range(per_block):
            planned.append(
                {
                    "index": len(planned),
                    "block": block,
                    "block_number": int(b),
                    "trial_in_block": j,
                    "condition_1": block,
                    "condition_2": block[::-1],
                    "participant_1": str(participant),
                    "participant_2": str(partner),
                }
            )
    if trials is not None:
        planned = planned[:trials]
    settings = {
        "device": kind,
        "trials": trials,
        "trials_per_block": per_block,
        "last_trials": DyadSettings().last_trials,
        "partner": str(partner),
        "format": 1,
    }
    return HumanHumanPlan(
        session_id=f"{PROTOCOL}-{participant}-{partner}",
        participants=(str(participant), str(partner)),
        numbers=(n0, n1),
        seed=seed,
        device_kind=kind,
        planned=planned,
        store_settings=settings,
    )


def _calibrate(
    st: SessionStore, plan: HumanHumanPlan, humans: Any, link: Any = None
) -> tuple[list[int], list[Any]]:
    """Each participant's calibration, made once and stored: versions and results, in order."""
    from soie.analysis.emg import Calibration
    from soie.experiments.protocol import CalibrationResult, ProtocolSpec
    from soie.session.calibrate import calibration_data, calibration_fit, calibration_quality

    sid = plan.session_id
    have = {str(c["reason"]): int(c["version"]) for c in st.calibrations(sid)}
    versions = []
    for i, pid in enumerate(plan.participants):
        why = f"first {pid}"
        if why not in have:
            if link is not None:  # their two channels of the pair's EMG stream
                result = link.calibrate(i, ProtocolSpec().calibration, pid)
            elif humans is None:  # a device without EMG: no calibration to fit
                none = Calibration(a=math.nan, b=math.nan)
                result = CalibrationResult(flexor=none, extensor=none, duration_s=0.0)
            else:
                from soie.experiments.human_robot_sim import HumanRobotSettings
                from soie.session.record import simulated_participant

                who = simulated_participant(humans[i], HumanRobotSettings())
                result = who.calibrate(ProtocolSpec().calibration)
            have[why] = st.record_calibration(
                sid,
                calibration_data(result),
                fit=calibration_fit(result) | {"participant": pid},
                quality=calibration_quality(result),
                reason=why,
            )
        versions.append(have[why])
    from soie.session.calibrate import stored_result

    byv = {int(c["version"]): c for c in st.calibrations(sid)}
    return versions, [stored_result(byv[v]) for v in versions]


def _simulated_trial(
    row: dict[str, Any], humans: Any, before: list[dict[str, Any]]
) -> tuple[pd.DataFrame, dict[str, Any]]:
    """One simulated trial; ``before``: the measures of the block's earlier trials."""
    from soie.experiments.human_human_dyad import (
        BLOCKS,
        DyadSettings,
        block_lambdas,
        simulate_round,
    )
    from soie.sim.senses import PRIOR_TAU_S, RunningMean

    s = DyadSettings()
    b = int(row["block_number"])
    learner = RunningMean([[0.0, h.wrist.partner_std_deg, PRIOR_TAU_S] for h in humans])
    for m in before:  # the learning over the block, replayed from what was recorded
        learner.update([[float(m[f"{k}_{i}"]) for k in _FELT] for i in (1, 2)])
    est = learner.value.copy()
    noisy = np.array([BLOCKS[b][i] == "N" for i in range(2)])
    lam = block_lambdas(list(humans), noisy, est, s.cloud, s.haptic == "markov").reshape(1, 2)
    rows, res = simulate_round([tuple(humans)], [b], int(row["trial_in_block"]), lam, s)
    measures: dict[str, Any] = {}
    for r in rows:
        i = int(r["partner"]) + 1
        for k in ("lambda", "cocontraction_Nm", "error_deg", *_FELT, "saturated_steps"):
            measures[f"{k}_{i}"] = plain_value(r[k])
        for k, e in zip(
            ("haptic_bias_estimate_deg", "haptic_std_estimate_deg", "haptic_tau_estimate_s"),
            est[i - 1],
            strict=True,
        ):
            measures[f"{k}_{i}"] = float(e)
    cols: dict[str, Any] = {
        "time_s": res.time_s,
        "valid": np.ones(res.time_s.size, dtype=bool),
        "target_deg": res.target_rad[:, 0] * DEG_PER_RAD,
    }
    for i in (0, 1):
        cols[f"angle_deg_{i + 1}"] = res.angle_rad[:, 0, i] * DEG_PER_RAD
        cols[f"sensed_target_deg_{i + 1}"] = res.sensed_target_rad[:, 0, i] * DEG_PER_RAD
        cols[f"interaction_torque_Nm_{i + 1}"] = res.sensed_torque_Nm[:, 0, i]
    return pd.DataFrame(cols), measures


def _device_trial(
    pair: Any, row: dict[str, Any], *, period_s: float, realtime: bool, on_cycle: Any = None
) -> tuple[pd.DataFrame, dict[str, Any], dict[str, Any]]:
    """One trial on a rig: both motors at 0 Nm (the device renders the spring), recorded."""
    from soie.analysis.metrics import rms_error
    from soie.session.robot_robot_device import run_pair_trial
    from soie.sim.target import HUMAN_ROBOT_TARGET

    @dataclass(frozen=True)
    class _Passive:
        lambda_1: float = 0.0
        lambda_2: float = 0.0
        rho_s: float = 0.0
        bias_1_deg: float = 0.0
        bias_2_deg: float = 0.0

    rngs = [np.random.default_rng(0), np.random.default_rng(1)]
    samples, measures, flags = run_pair_trial(
        pair,
        _Passive(),
        rngs=rngs,
        sigma_deg=0.0,
        duration_s=HUMAN_ROBOT_TARGET.duration_s,
        feedforward=False,
        period_s=period_s,
        realtime=realtime,
    )
    keep = [
        c
        for c in samples.columns
        if not c.startswith(("decoded_target_deg", "motor_torque_Nm", "sensed_target_deg"))
    ]
    samples = samples[keep]
    tgt = samples["target_deg"].to_numpy(float)
    for i in (1, 2):
        measures[f"error_deg_{i}"] = rms_error(tgt, samples[f"angle_deg_{i}"].to_numpy(float))
        measures[f"cocontraction_Nm_{i}"] = math.nan  # no EMG on this link
    return samples, measures, flags


def run_human_human_session(
    store: str | Path | SessionStore,
    participant: str,
    partner: str,
    *,
    device: str = "sim",
    seed: int = 0,
    trials: int | None = None,
    realtime: bool = False,
    period_s: float = 0.001,
    on_trial: Callable[[dict[str, Any], Any], None] | None = None,
    display: dict[str, Any] | None = None,
    speed: float = 1.0,
    emg: str | None = None,
    emg_channels: Any = ((0, 1), (2, 3)),
    lsl_options: dict[str, Any] | None = None,
) -> Any:
    """Run (or resume) a pair's human-human session, recording each trial as it ends.

    Parameters
    ----------
    store : path or SessionStore
        The store folder (created if missing).
    participant, partner : str
        Partner 0's and partner 1's IDs.
    device : str
        ``"sim"`` or ``"udp://HOST:PORT"`` (handle 1; handle 2 on the next port).
    seed : int
        Root seed; part of the session.
    trials : int, optional
        Only the first N trials; part of the session.
    realtime : bool
        On a device, the loop under SCHED_FIFO.
    period_s : float
        On a device, the control period, s.
    on_trial : callable, optional
        ``on_trial(planned_row, outcome)`` after each trial is recorded.
    display : dict, optional
        Open both participants' screens (:class:`soie.session.pair_screens.PairScreens`):
        ``screens`` (two screen numbers), ``windowed``, ``photodiode``, ``geometry``.
    speed : float
        With the screens: session time per wall-clock time (dimensionless): X > 0 paces the
        rests, scores and, on ``sim``, the trials X times faster than real time; 0 as fast
        as possible.
    emg : str, optional
        ``lsl:NAME``: both participants' EMG from that stream (:mod:`soie.session.pair_emg`):
        their calibrations from it, each trial's EMG recorded with it (trials then last
        their real duration), the markers published.
    emg_channels : ((F1, E1), (F2, E2))
        Partner 0's and partner 1's flexor and extensor channels.
    lsl_options : dict, optional
        Further keywords of :class:`soie.session.lsl_link.LslSession`.

    Returns
    -------
    soie.session.run.SessionRunResult
    """
    from soie.session.record import TrialOutcome
    from soie.session.run import SessionRunResult

    tic = time.perf_counter()
    plan = plan_human_human(participant, partner, device=device, seed=seed, trials=trials)
    st = store if isinstance(store, SessionStore) else SessionStore(store)
    sid = plan.session_id
    planned = st.planned(sid) if sid in st.sessions() else plan.planned
    st.open_session(
        sid,
        protocol=PROTOCOL,
        participant=plan.participants[0],
        seed=seed,
        planned=planned,
        settings=plan.store_settings,
    )
    done = st.completed(sid)
    todo = [p for p in planned if int(p["index"]) not in done]
    recorded: list[int] = []
    marked = 0
    versions: list[int] = []
    humans = None
    if plan.device_kind == "sim":
        from soie.sim.population import draw_humans

        drawn = draw_humans(max(plan.numbers) + 1, seed=seed)
        humans = (drawn[plan.numbers[0]], drawn[plan.numbers[1]])
    cals: list[Any] = []
    link = None
    if todo and emg is not None:
        from soie.session.pair_emg import PairEmg

        link = PairEmg(sid, emg, emg_channels, **(lsl_options or {}))
    pair = None
    screens = None
    stopped: str | None = None
    from soie.experiments.protocol import ProtocolSpec
    from soie.sim.target import HUMAN_ROBOT_TARGET

    rest_s = ProtocolSpec().rest_s
    duration = HUMAN_ROBOT_TARGET.duration_s
    try:
        if todo:
            if link is not None:
                link.marker("session_start", session=sid, participant=plan.participants[0])
            versions, cals = _calibrate(st, plan, humans, link)
        if todo and humans is None:
            from soie.device.two_handles import PairDevice

            pair = PairDevice(device)
        if todo and display is not None:
            from soie.session.pair_screens import PairScreens

            opts = dict(display)
            screens = PairScreens(
                tuple(opts.pop("screens", (0, 1))), plan.numbers, seed=seed, speed=speed, **opts
            )
            screens.rest(rest_s)
        for row in todo:
            if screens is not None:
                screens.start_trial(row, duration)
            t0 = math.nan
            if link is not None:
                t0 = link.now()
                link.marker(
                    "trial_start",
                    trial=int(row["index"]),
                    condition=row["block"],
                    controller="spring",
                )
            if pair is None:
                before = [
                    _stored_measures(st, sid, int(p["index"]))
                    for p in planned
                    if p["block"] == row["block"] and p["trial_in_block"] < row["trial_in_block"]
                ]
                samples, measures = _simulated_trial(row, humans, before)
                flags: dict[str, Any] = {"device_fault": False}
                if screens is not None:
                    screens.replay(samples, duration)
            else:
                samples, measures, flags = _device_trial(
                    pair,
                    row,
                    period_s=period_s,
                    realtime=realtime,
                    on_cycle=None if screens is None else screens.live,
                )
            emg_frame = None
            if link is not None:
                emg_frame, lost = _trial_emg(link, t0, duration, cals, measures, flags, humans)
                if lost is not None:
                    stopped = lost
                link.marker("trial_end", trial=int(row["index"]), valid=lost is None)
            frames = None
            if screens is not None:
                errs = (measures["error_deg_1"], measures["error_deg_2"])
                screens.score(errs, rest_s)
                frames = screens.frames(int(row["index"]))
                if screens.lost():
                    flags["valid"] = False
                    flags["invalid_reason"] = "display lost"
                    stopped = "paused: display lost"
            for i, v in enumerate(versions, start=1):
                measures[f"calibration_version_{i}"] = v
            st.record_trial(
                sid,
                int(row["index"]),
                samples,
                measures=measures,
                flags=flags,
                frames=frames,
                emg=emg_frame,
            )
            recorded.append(int(row["index"]))
            marked += bool(flags.get("device_fault", False))
            if on_trial is not None:
                on_trial(row, TrialOutcome(samples, measures, flags))
            if stopped is not None:
                break
    finally:
        if pair is not None:
            pair.close()
        if screens is not None:
            screens.close()
        if link is not None:
            link.marker("session_end", session=sid)
            link.close()
    return SessionRunResult(
        session_id=sid,
        recorded=recorded,
        already_done=len(done),
        status=st.status(sid),
        marked=marked,
        wall_s=time.perf_counter() - tic,
        stopped=stopped,
        calibration_version=versions[-1] if versions else None,
        calibration_reused=bool(done),
    )


def _trial_emg(
    link: Any,
    t0: float,
    duration_s: float,
    cals: list[Any],
    measures: dict[str, Any],
    flags: dict[str, Any],
    humans: Any,
) -> tuple[pd.DataFrame, str | None]:
    """A trial's EMG of both participants (after its real duration); its measures and flags."""
    from soie.session.pair_emg import emg_cocontraction

    for _ in range(1_000_000):  # a simulated trial takes its real time too
        left = t0 + duration_s - link.now()
        if left <= 0:
            break
        time.sleep(min(left, 0.01))
    parts = link.windows(t0, t0 + duration_s)
    for i, fr in enumerate(parts, start=1):
        flags[f"emg_samples_{i}"] = len(fr)
        coc = emg_cocontraction(fr, cals[i - 1], link.fs_hz)
        measures[f"emg_cocontraction_Nm_{i}"] = coc
        if humans is None:  # on a rig the cocontraction is the EMG's
            measures[f"cocontraction_Nm_{i}"] = coc
    lost = link.lost_reason
    flags["valid"] = lost is None
    if lost is not None:
        flags["invalid_reason"] = lost
    frame = pd.concat([fr.assign(partner=i) for i, fr in enumerate(parts, start=1)])
    return frame.reset_index(drop=True), lost


def _stored_measures(st: SessionStore, sid: str, index: int) -> dict[str, Any]:
    table = st.trial_table(sid)
    row = table.loc[table["trial_index"] == index]
    if row.empty:
        raise InputError(f"trial {index} of {sid} is missing: the block's learning needs it")
    return {str(k): v for k, v in row.iloc[0].to_dict().items()}
