"""The protocol's phases as the participant lives them, published on the live channel.

Between trials and during them the session publishes what the screen draws
(:class:`soie.session.feed.SessionFeed`), at the session's pace:

- :func:`show_calibration`: the holds, each with its requested torque (+ flexion,
  - extension, Nm) and the measured one when the device measures it;
- :func:`show_score`: a trial's error, right after it;
- :func:`before_trial`: the rest (or the message that the
  condition changes), the start gate and the countdown, run by
  :class:`soie.session.feed.LiveGate` on the handle angle. On ``sim`` the simulated
  participant's handle follows the session's timeline (a row of
  :func:`soie.experiments.protocol.run_session`'s): it stays off the centre for the row's
  ``centre_wait_s``, then comes to the centre; for each of the row's
  ``countdown_restarts`` it leaves again just before the countdown ends and comes back,
  so that the live gate reproduces the recorded timeline;
- :func:`replay_trial`: a simulated trial's 100 Hz samples, each published at its time
  (``--speed`` scales it), so that the screen and the console see them as on a rig.
"""

from __future__ import annotations

import math
from typing import Any

import pandas as pd

from soie._errors import InputError
from soie.analysis.emg import CalibrationProtocol
from soie.experiments.protocol import TrialSpec
from soie.model import DEG_PER_RAD
from soie.session.feed import (
    CENTRE_TOLERANCE_DEG,
    DISPLAY_LOST,
    LiveGate,
    SessionFeed,
    trial_dots,
)
from soie.session.plan import SessionPlan
from soie.session.record import TrialOutcome
from soie.session.state import SessionMachine

__all__ = [
    "SCORE_S",
    "before_trial",
    "device_between_trials",
    "device_cycle_hook",
    "display_flags",
    "publish_trial_start",
    "recorded_stop_s",
    "replay_trial",
    "rest_phase",
    "show_calibration",
    "show_score",
    "sim_handle_path",
    "why_stopped",
]

#: How long the previous trial's error is shown, s, out of the next rest (at most half).
SCORE_S = 2.0
_OFF_DEG = 10.0  # where the simulated handle waits off the centre, deg


def show_calibration(feed: SessionFeed, protocol: CalibrationProtocol) -> None:
    """Publish the calibration holds at the session's pace (requested torque; rest: 0).

    Parameters
    ----------
    feed : SessionFeed
    protocol : soie.analysis.emg.CalibrationProtocol
    """
    segs = protocol.segments()
    holds = [
        (float(a), float(b), float(lv) * (1.0 if d == "flexion" else -1.0))
        for d, lv, a, b in zip(
            segs["direction"], segs["level_Nm"], segs["start_s"], segs["stop_s"], strict=True
        )
    ]

    def step(t: float) -> dict[str, Any]:
        req = next((r for a, b, r in holds if a <= t < b), 0.0)
        return {"phase": "calibration", "requested_Nm": req, "measured_Nm": math.nan}

    feed.wait(float(protocol.duration_s), step)


def sim_handle_path(row: dict[str, Any], rest_s: float, countdown_s: float) -> Any:
    """The simulated handle between trials: a function of time from the gate's opening.

    Parameters
    ----------
    row : dict
        The trial's timeline row (``rest_start_s``, ``centre_wait_s``,
        ``countdown_restarts``, ``start_s``).
    rest_s, countdown_s : float
        The protocol's rest and countdown, s.

    Returns
    -------
    callable
        ``handle(t_s) -> deg`` for ``t_s`` in ``[0, start_s - rest_start_s - rest_s]``.
    """
    wait = float(row["centre_wait_s"])
    n = int(row["countdown_restarts"])
    total = float(row["start_s"]) - float(row["rest_start_s"]) - rest_s
    away = max(0.0, total - wait - (n + 1) * countdown_s) / n if n else 0.0
    leave = 0.9 * countdown_s  # each failed countdown: leave before it ends, come back
    marks = []
    t = wait
    for _ in range(n):
        marks.append((t + leave, t + countdown_s + away))
        t += countdown_s + away

    def handle(t_s: float) -> float:
        if t_s < wait:
            return _OFF_DEG
        return _OFF_DEG if any(a <= t_s < b for a, b in marks) else 0.0

    return handle


def before_trial(
    feed: SessionFeed,
    spec: TrialSpec,
    row: dict[str, Any],
    *,
    rest_s: float,
    countdown_s: float,
    score_deg: float | None,
    new_condition: bool,
) -> dict[str, Any]:
    """Score, rest, start gate and countdown before one trial, published live.

    Parameters
    ----------
    feed : SessionFeed
    spec : TrialSpec
        The coming trial.
    row : dict
        Its timeline row.
    rest_s, countdown_s : float
        The protocol's rest and countdown, s.
    score_deg : float, optional
        The previous trial's error, deg, shown by :func:`show_score` out of this rest
        (None: the first trial of the run, a full rest).
    new_condition : bool
        The coming trial opens a block of another condition: the rest says so.

    Returns
    -------
    dict
        What the live gate measured: ``centre_wait_s``, ``countdown_restarts``.
    """
    base = {
        "trial": spec.index,
        "solo": int(spec.phase == "solo"),
        "visual": 2 if spec.human_noisy else 1,
        "trial_duration_s": float(spec.duration_s),
        "trial_time_s": math.nan,
        "centre_tolerance_deg": CENTRE_TOLERANCE_DEG,
        "lambda_": float(spec.robot_stiffness_Nm_per_rad) / DEG_PER_RAD,
        "target_deg": math.nan,
    }
    score_s = min(SCORE_S, rest_s / 2) if score_deg is not None else 0.0
    rest = rest_phase(new_condition)
    feed.wait(rest_s - score_s, lambda t: base | {"phase": rest, "human_deg": _OFF_DEG})
    gate = LiveGate(countdown_s)
    handle = sim_handle_path(row, rest_s, countdown_s)
    total = float(row["start_s"]) - float(row["rest_start_s"]) - rest_s

    def step(t: float) -> dict[str, Any]:
        h = handle(t)
        phase, left = gate.update(t, h)
        shown = "countdown" if phase == "go" else phase
        return base | {"phase": shown, "countdown_s": left, "human_deg": h}

    feed.wait(total, step)
    if feed.speed <= 0:  # nothing was waited out: the gate is the timeline's
        return {
            "centre_wait_s": float(row["centre_wait_s"]),
            "countdown_restarts": int(row["countdown_restarts"]),
        }
    return {"centre_wait_s": gate.centre_wait_s, "countdown_restarts": gate.restarts}


def show_score(feed: SessionFeed, error_deg: float, rest_s: float) -> None:
    """Show a trial's tracking error right after it (:data:`SCORE_S`, at most half a rest).

    Parameters
    ----------
    feed : SessionFeed
    error_deg : float
        The trial's RMS tracking error, deg.
    rest_s : float
        The protocol's rest, s.
    """
    err = float(error_deg)
    feed.wait(min(SCORE_S, rest_s / 2), lambda t: {"phase": "score", "score_deg": err})


def replay_trial(feed: SessionFeed, spec: TrialSpec, samples: pd.DataFrame) -> bool:
    """Publish a simulated trial's samples in time; False if the screen was lost meanwhile.

    Parameters
    ----------
    feed : SessionFeed
    spec : TrialSpec
    samples : pandas.DataFrame
        The trial's 100 Hz samples (``time_s``, ``target_deg``, ``robot_deg``,
        ``human_deg``, ``interaction_torque_Nm``).

    Returns
    -------
    bool
        True when the trial was shown to its end (always True without a screen).
    """
    t = samples["time_s"].to_numpy(float)
    cols = {
        "target_deg": samples["target_deg"].to_numpy(float),
        "robot_deg": samples["robot_deg"].to_numpy(float),
        "human_deg": samples["human_deg"].to_numpy(float),
        "torque_Nm": samples["interaction_torque_Nm"].to_numpy(float),
    }
    import bisect

    def step(now: float) -> dict[str, Any]:
        i = max(0, bisect.bisect_right(t, now) - 1)
        return {"phase": "trial", "trial_time_s": float(t[i])} | {
            k: float(v[i]) for k, v in cols.items()
        }

    feed.wait(float(spec.duration_s), step)
    return not feed.lost


def why_stopped(machine: SessionMachine) -> str:
    """The run's ``stopped``: ``paused: <reason>`` or ``aborted``.

    Parameters
    ----------
    machine : SessionMachine
    """
    if machine.state == "aborting":
        return "aborted"
    return f"paused: {machine.pause_reason or 'experimenter'}"


def rest_phase(new_condition: bool) -> str:
    """The live phase of a rest: the condition-change message when a new condition begins.

    Parameters
    ----------
    new_condition : bool
        The next trial begins a new condition.

    Returns
    -------
    str
        ``"condition_change"`` or ``"rest"``.
    """
    return "condition_change" if new_condition else "rest"


def publish_trial_start(
    feed: SessionFeed,
    plan: SessionPlan,
    spec: TrialSpec,
    participant: Any,
    *,
    new_condition: bool = False,
) -> dict[str, Any]:
    """Publish a trial's dots (its seed stream) and the start of its rest.

    The trial's index comes with its rest's phase in one record, so that no flip shows the
    previous trial's score screen as this trial's.

    Parameters
    ----------
    feed : SessionFeed
    plan : soie.session.plan.SessionPlan
    spec : TrialSpec
    participant : object
        The session's participant side (on ``sim``, its ``human``).
    new_condition : bool
        The trial begins a new condition (its rest is the condition-change message).

    Returns
    -------
    dict
        Empty: the gate's measures come later (:func:`before_trial`).
    """
    human = getattr(participant, "human", None) if plan.device_kind == "sim" else None
    dots, key = trial_dots(
        spec, seed=plan.seed, participant=plan.participant, human=human, settings=plan.settings
    )
    if dots is not None:
        feed.writer.publish_dots(
            spec.index,
            dots.angle_deg[0],
            dots.velocity_deg_s[0],
            dots.vertical_mm[0],
            dots.duration_s,
        )
    feed.publish(
        trial=spec.index,
        phase=rest_phase(new_condition),
        dot_seed=key[0],
        dot_key0=key[1],
        dot_key1=key[2],
        dot_key2=key[3],
    )
    return {}


def display_flags(feed: SessionFeed, outcome: TrialOutcome, frames: Any) -> TrialOutcome:
    """The trial's display counts in its flags; invalid if the screen was lost.

    Parameters
    ----------
    feed : SessionFeed
    outcome : soie.session.record.TrialOutcome
    frames : pandas.DataFrame or None
        The trial's flips.

    Returns
    -------
    soie.session.record.TrialOutcome
        With ``display_frames``, ``display_dropped``, ``display_refresh_hz``, ``valid``
        and, when the screen was lost, ``invalid_reason``.
    """
    if not feed.has_display:
        return outcome
    feed.poll()  # a device trial runs without looking at the screen: look now
    flags = dict(outcome.flags)
    flags["display_frames"] = 0 if frames is None else len(frames)
    flags["display_dropped"] = 0 if frames is None else int(frames["dropped"].sum())
    flags["display_refresh_hz"] = feed.refresh_hz
    flags["valid"] = bool(flags.get("valid", True)) and not feed.lost
    if feed.lost:
        flags["invalid_reason"] = DISPLAY_LOST
    return TrialOutcome(outcome.samples, outcome.measures, flags)


def device_between_trials(
    feed: SessionFeed,
    device: Any,
    spec: TrialSpec,
    *,
    rest_s: float,
    countdown_s: float,
    period_s: float = 0.001,
    score_deg: float | None = None,
    new_condition: bool = False,
) -> dict[str, Any]:
    """Between trials on a device: the link at zero torque, the gate on the handle, live.

    A 1 kHz loop reads the device and commands 0 Nm every cycle (the link keeps running),
    publishes the robot's and the partner handle's angles, shows the score (if any) and the
    rest, then runs :class:`soie.session.feed.LiveGate` on the partner handle's measured
    angle until the countdown completes. A pause asked for meanwhile ends it early.

    Parameters
    ----------
    feed : SessionFeed
    device : soie.device.udp.UdpDevice
        The link.
    spec : TrialSpec
        The coming trial.
    rest_s, countdown_s : float
        Rest and countdown, s (wall time).
    period_s : float
        The loop's period, s.
    score_deg : float, optional
        The previous trial's error, deg.
    new_condition : bool
        The coming trial opens a block of another condition: the rest says so.

    Returns
    -------
    dict
        ``centre_wait_s``, ``countdown_restarts`` (the live gate's), ``wall_s`` (the time
        it took), ``opened`` (False: ended by a pause).
    """
    import time

    base = {"trial": spec.index, "visual": 2 if spec.human_noisy else 1, "target_deg": math.nan}
    gate = LiveGate(countdown_s)
    t0 = time.perf_counter()
    score_s = min(SCORE_S, rest_s / 2) if score_deg is not None else 0.0
    nxt = t0
    k = 0
    opened = False
    human = robot = torque = math.nan
    # The gate opens on the measured handle: with no sample it never would, so a device that
    # does not answer (or stops) for 5 s ends the session with one line. (A resumed session's
    # first sample took 1.4 s from the simulated server, which resynchronises its inbox.)
    limit = max(float(getattr(device, "timeout_s", 1.0)), 5.0)
    last_seq, last_new = None, t0
    while True:
        device.read()
        device.write(0.0)
        p = device.last_packet
        if p is not None and p.seq != last_seq:
            last_seq, last_new = p.seq, time.perf_counter()
        elif time.perf_counter() - last_new > limit:
            raise InputError(
                f"no answer from the device at {getattr(device, 'url', '?')} within "
                f"{limit:g} s between trials: is it running?"
            )
        if p is not None:  # a stale read keeps the last measured values
            human = p.partner_angle_rad * DEG_PER_RAD
            robot = p.angle_rad * DEG_PER_RAD
            torque = p.interaction_torque_Nm
        t = time.perf_counter() - t0
        if t < score_s:
            fields = {"phase": "score", "score_deg": score_deg}
        elif t < rest_s:
            fields = {"phase": rest_phase(new_condition)}
        else:
            phase, left = gate.update(t - rest_s, human)
            if phase == "go":
                opened = True
                break
            fields = {"phase": phase, "countdown_s": left}
        feed.publish(**base, **fields, human_deg=human, robot_deg=robot, torque_Nm=torque)
        k += 1
        if k % 20 == 0:
            feed.poll()
            if not feed.machine.next_trial():
                break
        nxt += period_s
        left_s = nxt - time.perf_counter()
        if left_s > 0:
            time.sleep(left_s)
    return {
        "centre_wait_s": gate.centre_wait_s,
        "countdown_restarts": gate.restarts,
        "wall_s": time.perf_counter() - t0,
        "opened": opened,
    }


def device_cycle_hook(feed: SessionFeed, device: Any) -> Any:
    """A trial's per-cycle hook on a device: each cycle published on the live channel.

    Parameters
    ----------
    feed : SessionFeed
    device : soie.device.udp.UdpDevice
        The link (its newest packet gives the target and the partner handle).

    Returns
    -------
    callable
        ``hook(t_s, q_rad, tau_Nm, tripped)`` (:data:`soie.session.record.CycleHook`).
    """

    def hook(t_s: float, q_rad: float, tau_Nm: float, tripped: bool) -> None:
        p = device.last_packet
        feed.publish(
            phase="trial",
            trial_time_s=t_s,
            robot_deg=q_rad * DEG_PER_RAD,
            torque_Nm=tau_Nm,
            human_deg=p.partner_angle_rad * DEG_PER_RAD if p is not None else math.nan,
            target_deg=p.target_rad * DEG_PER_RAD if p is not None else math.nan,
        )

    return hook


def recorded_stop_s(store: Any, session_id: str, first: int, default: float) -> float:
    """Where a resumed device session goes on: the recorded ``stop_s`` before trial ``first``.

    Parameters
    ----------
    store : soie.data.store.SessionStore
    session_id : str
    first : int
        The first trial still to run.
    default : float
        The planned time, s, when nothing before it is recorded.

    Returns
    -------
    float
        Session time, s.
    """
    table = store.trial_table(session_id)
    if table.empty or "stop_s" not in table:
        return default
    done = table[table["trial_index"] < first]
    return float(done["stop_s"].max()) if not done.empty else default
