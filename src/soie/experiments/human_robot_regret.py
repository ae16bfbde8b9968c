"""The sampled reading's regret with simulated participants: is its lambda* the plant's best?

In the robot-robot check (``soie validate``) the sampled model is the plant's exact law, so
its lambda* is the plant's best by construction, up to the search. In the human-robot
experiment the robot's partner is a simulated person (:mod:`soie.sim.population`, the
sensing human of :mod:`soie.sim.senses`, who learns its cocontraction over a block), and
the sampled reading models that person only as the human partner model of
:class:`soie.experiments.human_partner.HumanPartner`. That is the honest test:

- the robot runs the SOIE trials of the interaction phase (4 conditions x 10 trials per
  participant) at the sampled reading's lambda* of each condition
  (:func:`soie.experiments.human_robot.robot_gains` under ``reading="sampled"``), and again at
  each constant lambda of a grid, the same participants, trials and seeds (common random
  numbers: the trial's noise depends on the participant and the trial's index only);
- the robot's cost of a trial is its SOIE cost on the record's 100 Hz samples, as the
  plant's measured cost of ``soie validate``: ``sum_s (Q_q e_s^2 + Q_v v_s^2) + N R lambda^2``
  with the error ``e = q_robot - q*`` in deg and its velocity v by the central difference
  of the samples (deg/s; the first and last sample one-sided);
- per condition, the best constant lambda is the grid's lambda of least mean cost over the
  trials (the plant's Monte Carlo); the regret is ``(J(lambda*) - J(best)) / J(lambda*)``
  with a delta-method standard error over the paired trials. It is negative where lambda*
  does better than every grid point.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np
import pandas as pd

from soie._errors import InputError
from soie.experiments.human_robot import robot_gains
from soie.experiments.human_robot_sim import HumanRobotSettings, simulate_trials
from soie.experiments.participant import SimulatedParticipant
from soie.experiments.protocol import (
    ProtocolSpec,
    TrialSpec,
    cohort_schedule,
    run_session,
    trial_specs,
)
from soie.model import DEG_PER_RAD
from soie.sim.population import draw_humans

__all__ = ["DEFAULT_GRID", "robot_trial_costs", "run_sampled_regret"]

#: The constant lambdas tried, dimensionless (0 .. 0.6 by 0.05: the range of the maps).
DEFAULT_GRID: tuple[float, ...] = tuple(float(x) for x in np.round(np.arange(0.0, 0.61, 0.05), 10))


def robot_trial_costs(samples: pd.DataFrame, lam: pd.Series, settings: HumanRobotSettings) -> Any:
    """The robot's SOIE cost of each trial on its 100 Hz samples.

    Parameters
    ----------
    samples : pandas.DataFrame
        ``samples`` of a :class:`~soie.experiments.human_robot_sim.TrialBatch` (every trial kept):
        ``participant``, ``index``, ``time_s``, ``target_deg``, ``robot_deg``.
    lam : pandas.Series
        The robot's lambda by (participant, index), dimensionless.
    settings : HumanRobotSettings
        Its ``soie.cost`` gives Q_q, Q_v and R.

    Returns
    -------
    pandas.Series
        The cost by (participant, index), dimensionless (deg^2-weighted).
    """
    c = settings.soie.cost
    lams = lam.to_dict()
    out = {}
    for key, g in samples.groupby(["participant", "index"], sort=True):
        t = g["time_s"].to_numpy(float)
        e = g["robot_deg"].to_numpy(float) - g["target_deg"].to_numpy(float)
        v = np.gradient(e, t)
        a = float(lams[key])
        out[key] = float(
            np.sum(c.q_position * e * e + c.q_velocity * v * v) + e.size * c.effort_weight * a * a
        )
    return pd.Series(out)


def _with_lambda(specs: Sequence[TrialSpec], lam: dict[str, float], rho: float) -> list[TrialSpec]:
    return [
        replace(
            t,
            robot_stiffness_Nm_per_rad=lam[t.condition] * DEG_PER_RAD,
            robot_damping_Nms_per_rad=rho * lam[t.condition] * DEG_PER_RAD,
        )
        for t in specs
    ]


def run_sampled_regret(
    *,
    participants: int = 4,
    seed: int = 0,
    grid: Sequence[float] = DEFAULT_GRID,
    settings: HumanRobotSettings | None = None,
) -> dict[str, Any]:
    """The sampled reading's regret against the best constant lambda, per condition.

    Parameters
    ----------
    participants : int
        Simulated participants (>= 1).
    seed : int
        Root seed of the cohort and its trials (as
        :func:`soie.experiments.human_robot.run_human_robot`).
    grid : sequence of float
        The constant lambdas tried, dimensionless.
    settings : HumanRobotSettings, optional
        The run (its reading is set to ``sampled``, and every trial keeps its samples).

    Returns
    -------
    dict
        ``conditions``: per condition the sampled ``lambda_star``, its mean cost and SE, the
        ``best_lambda`` of the grid and its cost, ``regret`` and ``regret_se``, ``trials``;
        ``worst_regret``, ``median_regret``; the settings (``participants``, ``seed``,
        ``grid``, ``cost``).
    """
    if isinstance(participants, bool) or not isinstance(participants, int) or participants < 1:
        raise InputError(f"participants must be an integer >= 1, got {participants!r}")
    g = sorted({float(x) for x in grid})
    if not g or not all(math.isfinite(x) and 0 <= x for x in g):
        raise InputError("the grid must be finite lambdas >= 0")
    base = HumanRobotSettings() if settings is None else settings
    s = replace(base, reading="sampled", samples="all")
    gains = robot_gains(s)
    soie = gains[gains["controller"] == "SOIE"].set_index("condition")["lambda"]
    star = {str(k): float(v) for k, v in soie.items()}
    humans = draw_humans(int(participants), seed=int(seed))
    p = ProtocolSpec(trial_s=s.target.duration_s)
    schedule = cohort_schedule(int(participants), seed=int(seed), spec=p)
    specs: list[TrialSpec] = []
    cals = {}
    for h in humans:
        mine = trial_specs(schedule, None, participant=h.participant)
        cals[h.participant] = run_session(
            SimulatedParticipant(h, s), mine, spec=p, execute=False
        ).calibration
        specs.extend(t for t in mine if t.phase != "solo" and t.controller == "SOIE")
    rho = s.soie.agent.rho_s
    runs = {"star": star, **{f"{x:g}": dict.fromkeys(star, x) for x in g}}
    costs: dict[str, pd.Series] = {}
    cond: pd.Series | None = None
    for name, lam in runs.items():
        batch = simulate_trials(humans, _with_lambda(specs, lam, rho), cals, settings=s)
        tr = batch.trials.set_index(["participant", "index"]).sort_index()
        lam_t = tr["condition"].map(lam)
        costs[name] = robot_trial_costs(batch.samples, lam_t, s)
        cond = tr["condition"]
    assert cond is not None
    out: dict[str, Any] = {}
    for c in sorted(star):
        rows = cond.index[cond == c]
        js = costs["star"].loc[rows].to_numpy(float)
        grid_means = {x: float(costs[f"{x:g}"].loc[rows].mean()) for x in g}
        best = min(grid_means, key=grid_means.__getitem__)
        jb = costs[f"{best:g}"].loc[rows].to_numpy(float)
        m = js.size
        reg = (js.mean() - jb.mean()) / js.mean()
        infl = (js - jb) - reg * js
        se = float(infl.std(ddof=1) / math.sqrt(m) / js.mean()) if m > 1 else math.nan
        out[c] = {
            "lambda_star": star[c],
            "cost_star": float(js.mean()),
            "cost_star_se": float(js.std(ddof=1) / math.sqrt(m)) if m > 1 else math.nan,
            "best_lambda": best,
            "cost_best": grid_means[best],
            "regret": float(reg),
            "regret_se": se,
            "trials": int(m),
            "grid_cost": grid_means,
        }
    regrets = [v["regret"] for v in out.values()]
    return {
        "conditions": out,
        "worst_regret": float(max(regrets)),
        "median_regret": float(np.median(regrets)),
        "participants": int(participants),
        "seed": int(seed),
        "grid": g,
        "cost": "the robot's SOIE cost on the 100 Hz samples of each 20 s trial (Q_q e^2 + "
        "Q_v v^2 per sample, v by central differences, + R lambda^2 per sample)",
        "trials": "the SOIE trials of the interaction phase, the same participants, trials "
        "and seeds at every lambda",
    }
