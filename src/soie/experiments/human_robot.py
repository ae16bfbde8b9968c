"""The human-robot experiment (Fig. 4, Fig. S1) with simulated participants.

A Hi5 handle under SOIE or high-impedance control (HIC) is joined by the virtual spring
(17.2 Nm/rad) to a handle held by a participant; both track the target
``18.5 sin(3.04 t*) sin(2.51 t*)`` deg for 20 s. The protocol (calibration, 10 solo trials,
8 blocks of 10 interaction trials, SOIE and HIC by halves, conditions in random order, start
gate) is :mod:`soie.experiments.protocol`; the participants are the simulated wrists of
:mod:`soie.sim.human`, with the visual feedback of :mod:`soie.sim.visual`.

Robot
    Noise condition robot-human: robot own bias 0 (S) or 7.01 deg (N), std 0.05 deg per
    1 kHz sample; the robot's SOIE assumes a human partner bias of 2.56 (S) or 3.67 deg (N)
    (Table I). **SOIE** uses lambda* of that condition (paper defaults, one-agent model);
    **HIC** a constant high impedance: SN's SOIE stiffness (``hic="sn"``, default: the
    paper's HIC equals SN's 40.93 Nm/rad) or the largest stiffness of the 0-7 x 0-7 deg
    impedance map (``hic="map_max"``). Under the ``dyad`` reading the robot's lambda is
    that of its fixed point with the modelled human
    (:class:`~soie.experiments.human_partner.HumanPartner`: the participant's relaxed
    wrist, effort weight and motor noise), not with a copy of itself.

The run
    :func:`run_human_robot` draws the cohort, schedules it, calibrates every participant
    through the protocol (:class:`~soie.experiments.participant.SimulatedParticipant`),
    simulates the trials in batches (:mod:`soie.experiments.human_robot_sim`: the
    simulation and the measures per trial), analyses them
    (:mod:`soie.experiments.human_analysis`) and summarises
    (:mod:`soie.experiments.human_robot_summary`). The figures are
    :mod:`soie.figures.fig4_human_robot`. The set-up,
    :class:`~soie.experiments.human_robot_sim.HumanRobotSettings`, is importable from here.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from soie._errors import InputError
from soie._io import atomic_write_json, write_figure, write_frame
from soie.experiments.human_analysis import HumanRobotAnalysis, analyse
from soie.experiments.human_partner import (
    partner_fixed_point,
    sampled_model,
    sampled_partner_point,
)
from soie.experiments.human_robot_sim import HumanRobotSettings, TrialBatch, simulate_trials
from soie.experiments.human_robot_summary import summarise
from soie.experiments.participant import SimulatedParticipant
from soie.experiments.protocol import (
    CONDITIONS,
    CalibrationResult,
    ProtocolSpec,
    TrialSpec,
    cohort_schedule,
    run_session,
    trial_specs,
)
from soie.model import DEG_PER_RAD
from soie.optimize import optimal_impedance
from soie.parallel import check_executor, parallel_map
from soie.params import HUMAN_ROBOT_CONDITIONS
from soie.sim.population import SimulatedHuman, draw_humans

__all__ = [
    "PARTICIPANTS_PER_TASK",
    "HumanRobotResult",
    "gains_dict",
    "robot_gains",
    "run_human_robot",
]


def robot_gains(settings: HumanRobotSettings | None = None) -> pd.DataFrame:
    """The robot's impedance for each controller and condition.

    Parameters
    ----------
    settings : HumanRobotSettings, optional
        The robot's SOIE model and the HIC rule.

    Returns
    -------
    pandas.DataFrame
        ``controller``, ``condition``, ``own_bias_deg``, ``partner_bias_deg``, ``lambda``,
        ``stiffness_Nm_per_rad``, ``damping_Nms_per_rad``, ``at_bound``, and under the
        ``dyad`` reading the modelled human's ``partner_lambda`` at the fixed point and
        whether it is ``degenerate``
        (:func:`~soie.experiments.human_partner.partner_fixed_point`; NaN and False under
        the one-agent readings, which model no partner lambda).
    """
    s = HumanRobotSettings() if settings is None else settings
    rows = []
    soie: dict[str, Any] = {}
    partner: dict[str, Any] = {}
    lo, hi = s.soie.cost.lambda_min, s.soie.cost.lambda_max
    for cond in CONDITIONS:
        own, mu = HUMAN_ROBOT_CONDITIONS[cond]
        if s.reading == "dyad":
            point = partner_fixed_point(cond, robot=s.soie)
            partner[cond] = point
            bound = point.robot_lambda <= lo or point.robot_lambda >= hi
            soie[cond] = (own, mu, point.robot_lambda, bound)
        elif s.reading == "sampled":
            point = sampled_partner_point(cond, s)
            partner[cond] = point
            bound = point.robot_lambda <= lo or point.robot_lambda >= hi
            soie[cond] = (own, mu, point.robot_lambda, bound)
        else:
            r = optimal_impedance(
                s.soie.with_(own_bias_deg=own, partner_bias_deg=mu), reading=s.reading
            )
            soie[cond] = (own, mu, r.lambda_, r.at_bound)
    if s.hic == "sn":
        hic_lambda = soie["SN"][2]
    else:
        from soie.impedance_map import impedance_map

        grid = np.arange(8.0)
        sampled = sampled_model(s) if s.reading == "sampled" else None
        hic_lambda = impedance_map(
            grid, grid, s.soie, reading=s.reading, sampled=sampled
        ).lambda_max
    rho = s.soie.agent.rho_s
    for cond in CONDITIONS:
        own, mu, lam_soie, at_bound = soie[cond]
        fp = partner.get(cond)
        for ctrl, lam, bound in (("SOIE", lam_soie, at_bound), ("HIC", hic_lambda, False)):
            k = lam * DEG_PER_RAD
            rows.append(
                {
                    "controller": ctrl,
                    "condition": cond,
                    "own_bias_deg": own,
                    "partner_bias_deg": mu,
                    "lambda": lam,
                    "stiffness_Nm_per_rad": k,
                    "damping_Nms_per_rad": rho * k,
                    "at_bound": bool(bound),
                    "partner_lambda": math.nan if fp is None else fp.partner_lambda,
                    "degenerate": False if fp is None else fp.degenerate,
                }
            )
    return pd.DataFrame(rows)


def gains_dict(gains: pd.DataFrame) -> dict[tuple[str, str], tuple[float, float]]:
    """The robot's gains by (controller, condition), as the protocol's trial specs take them.

    Parameters
    ----------
    gains : pandas.DataFrame
        :func:`robot_gains`: one row per controller and condition.

    Returns
    -------
    dict
        ``(controller, condition) -> (stiffness Nm/rad, damping Nms/rad)``, for
        :func:`soie.experiments.protocol.trial_specs`.
    """
    return {
        (str(r["controller"]), str(r["condition"])): (
            float(r["stiffness_Nm_per_rad"]),
            float(r["damping_Nms_per_rad"]),
        )
        for r in gains.to_dict(orient="records")
    }


@dataclass(frozen=True, eq=False)
class HumanRobotResult:
    """The simulated human-robot experiment.

    Attributes
    ----------
    trials : pandas.DataFrame
        One row per trial of every participant (schedule, timeline, measures).
    samples : pandas.DataFrame
        100 Hz samples of the kept trials (see
        :class:`~soie.experiments.human_robot_sim.TrialBatch`).
    gains : pandas.DataFrame
        :func:`robot_gains`.
    calibration : pandas.DataFrame
        True and fitted a, b of each participant's muscles.
    analysis : HumanRobotAnalysis
        :func:`~soie.experiments.human_analysis.analyse` of ``trials``.
    summary : dict
        The content of ``summary.json``.
    """

    trials: pd.DataFrame
    samples: pd.DataFrame
    gains: pd.DataFrame
    calibration: pd.DataFrame
    analysis: HumanRobotAnalysis
    summary: dict[str, Any]

    def save(
        self, out_dir: str | Path, *, figures: Mapping[str, Any] | None = None
    ) -> dict[str, Path]:
        """Write ``trials.parquet``, ``samples.parquet``, tables, figures, ``summary.json``.

        Parameters
        ----------
        out_dir : str or Path
            Output folder (made if missing).
        figures : mapping of str to matplotlib.figure.Figure, optional
            Figures to write as ``<stem>.png``, by stem: Fig. 4 A-D and S1 are
            :func:`soie.figures.fig4_human_robot.figures` of this result. None by default.

        Returns
        -------
        dict of str to pathlib.Path
            The written files: ``trials``, ``condition_means``, ``gains``, ``calibration``,
            ``learning_check``, ``samples`` (when samples were kept), the figure stems and
            ``summary`` (written last).
        """
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = {
            "trials": write_frame(self.trials, out / "trials.parquet"),
            "condition_means": write_frame(self.analysis.means, out / "condition_means.csv"),
            "gains": write_frame(self.gains, out / "robot_gains.csv"),
            "calibration": write_frame(self.calibration, out / "calibration.csv"),
            "learning_check": write_frame(self.analysis.learning, out / "learning_check.csv"),
        }
        if not self.samples.empty:
            paths["samples"] = write_frame(self.samples, out / "samples.parquet")
        for stem, fig in (figures or {}).items():
            paths[stem] = write_figure(fig, out / f"{stem}.png")
        paths["summary"] = atomic_write_json(out / "summary.json", self.summary)
        return paths


#: Participants simulated together in one task of the participant loop (fixed, so the
#: batching, and with it every bit of the result, does not depend on the executor).
PARTICIPANTS_PER_TASK = 4


def _simulate_group(
    task: tuple[
        Sequence[SimulatedHuman], list[TrialSpec], dict[int, CalibrationResult], HumanRobotSettings
    ],
) -> TrialBatch:
    humans, specs, cals, settings = task
    return simulate_trials(humans, specs, cals, settings=settings)


def run_human_robot(
    *,
    participants: int = 12,
    seed: int = 0,
    quick: bool = False,
    settings: HumanRobotSettings | None = None,
    protocol: ProtocolSpec | None = None,
    workers: int = 1,
    scheduler: str | None = None,
) -> HumanRobotResult:
    """Run the human-robot protocol for a cohort of simulated participants.

    Parameters
    ----------
    participants : int
        Cohort size (12 in the paper).
    seed : int
        Root seed (participants, randomisation, trials).
    quick : bool
        At most 4 participants; otherwise the same protocol and code path.
    settings : HumanRobotSettings, optional
    protocol : ProtocolSpec, optional
    workers : int
        Local processes for the participant loop (joblib).
    scheduler : str, optional
        Address of a dask.distributed scheduler for the participant loop instead.
        Participants are simulated in fixed groups of :data:`PARTICIPANTS_PER_TASK`
        whatever the executor, so the tables are the same bits with any of them.

    Returns
    -------
    HumanRobotResult
    """
    check_executor(workers, scheduler)
    if (
        isinstance(participants, bool)
        or not isinstance(participants, int | np.integer)
        or participants < 2
    ):
        raise InputError(
            f"participants must be an integer >= 2 (paired tests), got {participants!r}"
        )
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")
    tic = time.perf_counter()
    s = HumanRobotSettings() if settings is None else settings
    p = ProtocolSpec(trial_s=s.target.duration_s) if protocol is None else protocol
    if abs(p.trial_s - s.target.duration_s) > 1e-9:
        raise InputError(
            f"the protocol's trials last {p.trial_s:g} s but the target's "
            f"{s.target.duration_s:g} s: make them equal"
        )
    n = min(int(participants), 4) if quick else int(participants)
    gains = robot_gains(s)
    humans = draw_humans(n, seed=int(seed))
    schedule = cohort_schedule(n, seed=int(seed), spec=p)
    gd = gains_dict(gains)
    sessions = []
    all_specs: list[TrialSpec] = []
    for h in humans:
        specs = trial_specs(schedule, gd, participant=h.participant)
        sessions.append(run_session(SimulatedParticipant(h, s), specs, spec=p, execute=False))
        all_specs.extend(specs)
    cals = {h.participant: ses.calibration for h, ses in zip(humans, sessions, strict=True)}
    tasks = []
    for g0 in range(0, n, PARTICIPANTS_PER_TASK):
        group = humans[g0 : g0 + PARTICIPANTS_PER_TASK]
        ids = {h.participant for h in group}
        tasks.append(
            (
                group,
                [t for t in all_specs if t.participant in ids],
                {i: cals[i] for i in ids},
                s,
            )
        )
    parts = parallel_map(_simulate_group, tasks, workers=workers, scheduler=scheduler)
    batch = TrialBatch(
        trials=pd.concat([b.trials for b in parts], ignore_index=True)
        .sort_values(["participant", "index"])
        .reset_index(drop=True),
        samples=pd.concat([b.samples for b in parts], ignore_index=True),
    )
    timeline = pd.concat(
        [
            ses.timeline.assign(participant=h.participant)
            for h, ses in zip(humans, sessions, strict=True)
        ],
        ignore_index=True,
    )
    first = schedule[["participant", "index", "first_controller"]]
    trials = batch.trials.merge(timeline, on=["participant", "index"]).merge(
        first, on=["participant", "index"]
    )
    calib = pd.DataFrame(
        [
            {
                "participant": h.participant,
                "flexor_a_true": h.flexor.a,
                "flexor_b_true": h.flexor.b,
                "flexor_a_fit": cals[h.participant].flexor.a,
                "flexor_b_fit": cals[h.participant].flexor.b,
                "extensor_a_true": h.extensor.a,
                "extensor_b_true": h.extensor.b,
                "extensor_a_fit": cals[h.participant].extensor.a,
                "extensor_b_fit": cals[h.participant].extensor.b,
            }
            for h in humans
        ]
    )
    analysis = analyse(trials)
    summary = summarise(
        trials, gains, analysis, calib, participants=n, seed=int(seed), quick=quick, settings=s
    )
    summary["wall_time_s"] = time.perf_counter() - tic
    return HumanRobotResult(
        trials=trials,
        samples=batch.samples,
        gains=gains,
        calibration=calib,
        analysis=analysis,
        summary=summary,
    )
