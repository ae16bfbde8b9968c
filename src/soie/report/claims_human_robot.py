"""The measured values of the human-robot experiment's claims, with their uncertainty.

The participants' SOIE - HIC differences as units (paired by participant), the floors of
the Holm-corrected Wilcoxon p values, and the SE of the robot's SOIE stiffness from Table
I's fitted inputs moved by their spread (:mod:`soie.report.claims_measures` has the rules
these follow and the other experiments' values).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from soie.report.claims_measures import (
    FITTED,
    flatten,
    input_moves,
    solver_resolution,
    wilcoxon_floor,
)

__all__ = ["human_robot_values", "stiffness_uncertainty"]


def human_robot_values(result: Any, reading: str, spread: Mapping[str, float]) -> dict[str, Any]:
    """The human-robot values over the participants, with the robot gains' uncertainty.

    Parameters
    ----------
    result : HumanRobotResult
        The run.
    reading : str
        The reading that chose the robot's impedance.
    spread : mapping
        :func:`~soie.report.claims_measures.fit_spread` (the robot's model reads the
        human's fitted biases and R).

    Returns
    -------
    dict
        The flattened summary under ``human_robot``; the paired differences per
        participant (``robot_error_reduction_deg`` = HIC - SOIE, ``human_cost_difference``,
        ``effort_difference_Nm``, ``human_error_difference_deg`` = SOIE - HIC); the floor
        of each Wilcoxon p; the SOIE stiffness's SE, resolution and flags.
    """
    out: dict[str, Any] = flatten(result.summary, "human_robot")
    a = result.analysis
    for measure, key, sign in (
        ("robot_error_deg", "robot_error_reduction_deg", -1.0),
        ("J_h", "human_cost_difference", 1.0),
        ("effort_Nm", "effort_difference_Nm", 1.0),
        ("human_error_deg", "human_error_difference_deg", 1.0),
    ):
        d = a.difference(measure)
        col = d.columns[-1]
        for cond, g in d.groupby("condition"):
            full = f"human_robot.{key}.{cond}"
            if full in out:
                out[full] = sign * g.sort_values("participant")[col].to_numpy(float)
    n = int(result.summary["participants"])
    for measure, per in result.summary["wilcoxon"].items():
        for cond in per:
            out[f"human_robot.wilcoxon.{measure}.{cond}:floor"] = wilcoxon_floor(n, len(per))
    out.update(stiffness_uncertainty(result.gains, reading, spread))
    return out


#: :func:`stiffness_uncertainty` by its inputs, the newest last (at most
#: :data:`_KEPT` of them): the white and markov runs of a reading choose the same robot
#: gains, so their stiffness uncertainty is computed once per process.
_DONE: dict[str, dict[str, Any]] = {}
_KEPT = 8


def stiffness_uncertainty(gains: Any, reading: str, spread: Mapping[str, float]) -> dict[str, Any]:
    """SE (fitted inputs moved), resolution and flags of the SOIE stiffness per condition.

    A deterministic function of its inputs, kept for the last few (keyed by the exact
    digits of the SOIE rows, the reading and the spread): a second run with the same robot
    gains gets a copy of the first's values.

    Parameters
    ----------
    gains : pandas.DataFrame
        :func:`soie.experiments.human_robot.robot_gains` of the run.
    reading : str
        The model reading.
    spread : mapping
        :func:`~soie.report.claims_measures.fit_spread`.

    Returns
    -------
    dict
        Per condition ``human_robot.stiffness_Nm_per_rad.<c>:dirs`` (shape (3,), Nm/rad:
        one entry per input of ``FITTED``, 0 for the bias the condition does not read),
        ``:resolution``, ``:at_bound``, ``:degenerate``, and ``human_robot.partner_lambda.<c>``.
    """
    soie = gains[gains["controller"] == "SOIE"]
    key = repr((reading, sorted(spread.items()), soie.to_dict(orient="records")))
    if key not in _DONE:
        _DONE[key] = _stiffness_uncertainty(soie, reading, spread)
        while len(_DONE) > _KEPT:
            del _DONE[next(iter(_DONE))]
    return {k: v.copy() if isinstance(v, np.ndarray) else v for k, v in _DONE[key].items()}


def _stiffness_uncertainty(soie: Any, reading: str, spread: Mapping[str, float]) -> dict[str, Any]:
    from soie.experiments.human_partner import partner_fixed_point
    from soie.optimize import optimal_impedance
    from soie.params import HUMAN_ROBOT_CONDITIONS, paper_defaults

    params = paper_defaults()
    res = solver_resolution(params.cost)
    out: dict[str, Any] = {}
    for row in soie.to_dict(orient="records"):
        cond = str(row["condition"])
        own, mu = HUMAN_ROBOT_CONDITIONS[cond]
        which = "noisy_bias_deg" if cond in ("SN", "NN") else "sharp_bias_deg"

        def stiffness(x: dict[str, float], cond: str = cond, own: float = own) -> dict[str, float]:
            p = params.with_(effort_weight=x["effort_weight"])
            if reading == "dyad":
                from dataclasses import replace

                from soie.experiments.human_partner import HumanPartner

                h = replace(HumanPartner(), effort_weight=x["effort_weight"])
                fp = partner_fixed_point(cond, robot=p, partner=h, biases_deg=(own, x["mu"]))
                return {"k": fp.robot_stiffness_Nm_per_rad}
            if reading == "sampled":
                from dataclasses import replace

                from soie.experiments.human_partner import HumanPartner
                from soie.model import DEG_PER_RAD
                from soie.sampled_equilibrium import sampled_equilibria

                h = replace(HumanPartner(), effort_weight=x["effort_weight"])
                eq = sampled_equilibria(h.sampled(p), [own], [x["mu"]])
                return {"k": float(eq.lam[0, 0]) * DEG_PER_RAD}
            r = optimal_impedance(
                p.with_(own_bias_deg=own, partner_bias_deg=x["mu"]), reading=reading
            )
            return {"k": r.stiffness_Nm_per_rad}

        base = {"mu": mu, "effort_weight": params.cost.effort_weight}
        sp = {"mu": spread[which], "effort_weight": spread["effort_weight"]}
        key = f"human_robot.stiffness_Nm_per_rad.{cond}"
        move_mu, move_r = input_moves(stiffness, base, sp)["k"]
        # One entry per fitted input of Table I (FITTED), so that two conditions are paired
        # input by input: a condition reads one of the two biases, 0 for the other.
        out[f"{key}:dirs"] = np.array(
            [move_mu if name == which else 0.0 for name in FITTED[:2]] + [move_r]
        )
        out[f"{key}:resolution"] = res
        out[f"{key}:at_bound"] = float(bool(row["at_bound"]))
        out[f"{key}:degenerate"] = float(bool(row.get("degenerate", False)))
        lam = row.get("partner_lambda", math.nan)
        out[f"human_robot.partner_lambda.{cond}"] = float(lam) if lam is not None else math.nan
    return out
