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

from soie.analysis.emg import CalibrationProtocol
from soie.experiments.protocol import TrialSpec
from soie.model import DEG_PER_RAD
from soie.session.feed import CENTRE_TOLERANCE_DEG, LiveGate, SessionFeed

__all__ = [
    "SCORE_S",
    "before_trial",
    "replay_trial",
    "show_calibration",
    "show_score",
    "sim_handle_path",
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
    rest = "condition_change" if new_condition else "rest"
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
