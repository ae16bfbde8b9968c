"""The summary of the human-robot experiment, beside the paper's values.

:func:`summarise` turns the trial table, the robot's gains, the analysis
(:mod:`soie.experiments.human_analysis`) and the calibration fits into the JSON-ready
``summary.json`` of :func:`soie.experiments.human_robot.run_human_robot`, with
:data:`PAPER`, the paper's human-robot values (from :mod:`soie.paper`), under ``"paper"``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from soie import paper
from soie.experiments.human_analysis import HumanRobotAnalysis
from soie.experiments.human_robot_sim import HumanRobotSettings
from soie.experiments.protocol import CONDITIONS

__all__ = ["PAPER", "summarise"]

#: The paper's human-robot values, as ``summary.json`` carries them (from :mod:`soie.paper`).
PAPER: dict[str, Any] = {
    "stiffness_Nm_per_rad": paper.values("human_robot.soie_stiffness_Nm_per_rad"),
    "hic_stiffness_Nm_per_rad": paper.value("human_robot.hic_stiffness_Nm_per_rad"),
    "robot_error_reduction_deg": paper.values("human_robot.robot_error_reduction_deg"),
    "robot_error_reduction_p": paper.statement("human_robot.robot_error_reduction_p"),
    "human_cost_p": paper.values("human_robot.human_cost_p"),
    "human_cost": paper.statement("human_robot.human_cost"),
    "sharp_robot": paper.statement("human_robot.sharp_robot"),
    "NS_effort": paper.statement("human_robot.NS_effort"),
    "participants": paper.value("human_robot.participants"),
}


def summarise(
    trials: pd.DataFrame,
    gains: pd.DataFrame,
    analysis: HumanRobotAnalysis,
    calibration: pd.DataFrame,
    *,
    participants: int,
    seed: int,
    quick: bool,
    settings: HumanRobotSettings,
) -> dict[str, Any]:
    """The content of ``summary.json`` (``wall_time_s`` is added by the run).

    Parameters
    ----------
    trials : pandas.DataFrame
        One row per trial of every participant (the ``trials`` of
        :class:`~soie.experiments.human_robot.HumanRobotResult`).
    gains : pandas.DataFrame
        :func:`~soie.experiments.human_robot.robot_gains`.
    analysis : HumanRobotAnalysis
        :func:`~soie.experiments.human_analysis.analyse` of ``trials``.
    calibration : pandas.DataFrame
        True and fitted ``a``, ``b`` of each participant's muscles: columns
        ``{flexor,extensor}_{a,b}_{true,fit}``.
    participants : int
        Cohort size.
    seed : int
        Root seed of the run.
    quick : bool
        Whether it was a ``quick`` run.
    settings : HumanRobotSettings
        The set-up (its ``hic`` rule is recorded).

    Returns
    -------
    dict
        JSON-ready: the robot's stiffness per condition (Nm/rad), the paired differences
        SOIE vs HIC of the robot error (deg, HIC - SOIE), of J_h, of the human error (deg)
        and of the effort (Nm, SOIE - HIC), the statistics of
        :meth:`~soie.experiments.human_analysis.HumanRobotAnalysis.to_dict`,
        the condition means, the calibration's mean absolute relative error, counts, and
        :data:`PAPER` under ``"paper"``.
    """
    stiff_of = {
        (str(r["controller"]), str(r["condition"])): float(r["stiffness_Nm_per_rad"])
        for r in gains.to_dict(orient="records")
    }
    stiff = {c: stiff_of[("SOIE", c)] for c in CONDITIONS}
    robot_red = {
        k: -v for k, v in analysis.mean_difference("robot_error_deg").items()
    }  # HIC - SOIE
    jh = analysis.mean_difference("J_h")
    err = analysis.mean_difference("human_error_deg")
    eff = analysis.mean_difference("effort_Nm")
    stats = analysis.to_dict()
    means = analysis.means.groupby(["controller", "condition"])[
        ["human_error_deg", "effort_Nm", "robot_error_deg", "J_h", "cocontraction_Nm"]
    ].mean()
    rel = {}
    for m in ("flexor", "extensor"):
        for c in ("a", "b"):
            rel[f"{m}_{c}"] = float(
                np.mean(np.abs(calibration[f"{m}_{c}_fit"] / calibration[f"{m}_{c}_true"] - 1.0))
            )
    return {
        "simulated_participants": True,
        "participants": participants,
        "seed": seed,
        "quick": quick,
        "hic": settings.hic,
        "reading": settings.reading,
        "human": settings.human,
        "stiffness_Nm_per_rad": stiff,
        "hic_stiffness_Nm_per_rad": stiff_of[("HIC", "SN")],
        "robot_error_reduction_deg": {c: robot_red[c] for c in ("NS", "NN")},
        "robot_error_reduction_all_deg": robot_red,
        "human_cost_difference": {c: jh[c] for c in ("NS", "NN")},
        "human_cost_difference_all": jh,
        "human_error_difference_deg": err,
        "effort_difference_Nm": eff,
        "wilcoxon": {
            m: {c: v["p_holm"] for c, v in d.items()} for m, d in stats["wilcoxon"].items()
        },
        "wilcoxon_detail": stats["wilcoxon"],
        "art_anova": stats["art_anova"].get("J_h", []),
        "art_anova_strata": "separate (classical repeated-measures error terms, subject x effect)",
        "art_anova_by_measure": stats["art_anova"],
        "art_anova_pooled": stats["art_anova_pooled"],
        "friedman": stats["friedman"],
        "shapiro_non_normal_cells": stats["shapiro_non_normal_cells"],
        "learning_check": stats["learning_check"],
        "condition_means": {
            f"{r['controller']}_{r['condition']}": {
                k: float(r[k])
                for k in (
                    "human_error_deg",
                    "effort_Nm",
                    "robot_error_deg",
                    "J_h",
                    "cocontraction_Nm",
                )
            }
            for r in means.reset_index().to_dict(orient="records")
        },
        "calibration_mean_abs_rel_error": rel,
        "trials": len(trials),
        "saturated_trials": int((trials["saturated_steps"] > 0).sum()),
        "watchdog_trips": int(trials["watchdog_trips"].sum()),
        "paper": PAPER,
    }
