"""The paper's other claims under fitted settings, beside the Table I run (held out).

Settings fitted to the four human-robot stiffnesses (:mod:`soie.experiments.explain`) are
applied, without refitting, to the parts of ``soie claims`` that are cheap to recompute, and
their claims are judged by the same evaluator (:func:`soie.report.claims.part_verdicts` on
the part's summary):

``map``
    The robot-robot SOIE map over own x partner biases 0..7 deg: the claims' model (Table I,
    motor noise :data:`soie.readings.DEFAULT_MOTOR_STD_NM`) with the fitted settings over
    it (the haptic means are not map settings: the map's axes are the biases).
``robot_robot``
    :func:`~soie.experiments.robot_robot.run_robot_robot` with the relaxed hand
    (variant ``hand``) and that map as the SOIE controller's schedule. The simulated plant
    (handles, the 17.2 Nm/rad spring, its motor noise) is not changed: the fitted settings
    are the controller's model. ``quick``: biases 0, 3, 7 deg (27 trials).
``human_human``
    The closed-form prediction (:func:`~soie.experiments.human_model.predict_human_human`),
    one-agent readings only: the fitted R and haptic means as the humans' R and sharp /
    noisy biases (Table I uses the same numbers for both roles), Q, T, rho, H and I on the
    wrist's model; the motor noise is the robot's and is not applied.

The time-domain experiments with simulated humans (``human_robot``'s Wilcoxon tests and
the ``human_human_dyad`` part) are not run: they are minutes each, and their claims are
left out of the held-out score. With no overrides every part is the claims' own run.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from soie import paper
from soie.claims import Verdict
from soie.report.claims import UNMODELLED, part_verdicts
from soie.report.claims_measures import (
    fit_spread,
    human_human_values,
    map_values,
    robot_robot_values,
)
from soie.verdicts import VERDICTS

__all__ = ["HELD_OUT_PARTS", "held_out", "in_sample", "verdict_of"]

#: The parts recomputed under fitted settings, in the order of the paper.
HELD_OUT_PARTS: tuple[str, ...] = ("map", "robot_robot", "human_human")

#: The claims of the fit's own targets (Fig. 4A): judged in sample, never held out.
IN_SAMPLE_CLAIMS: tuple[str, ...] = tuple(
    k
    for k in paper.CLAIMS
    if k.startswith(("human_robot.stiffness.", "human_robot.stiffness_order"))
)


def verdict_of(v: Verdict) -> dict[str, Any]:
    """One verdict as JSON: ``verdict``, ``holds``, ``measured``, the contrast and its SE.

    Parameters
    ----------
    v : Verdict
        What :func:`soie.claims.evaluate` gave.

    Returns
    -------
    dict
        ``verdict`` is one of :data:`soie.verdicts.VERDICTS`; ``holds`` is True for held,
        False for failed and None otherwise; ``contrast`` and ``contrast_se`` are None where
        the evaluator has none (a p value), so that two equal verdicts compare equal.
    """

    def num(x: float) -> float | None:
        return float(x) if math.isfinite(x) else None

    return {
        "verdict": v.verdict,
        "holds": v.holds,
        "measured": num(float(v.measured)),
        "contrast": num(v.contrast),
        "contrast_se": num(v.contrast_se),
        "note": v.note,
    }


def _map_params(overrides: Mapping[str, float]) -> Any:
    """The claims' map model (Table I, the default motor noise) with ``overrides`` over it."""
    from soie.experiments.explain_model import apply_settings
    from soie.params import SOIEParams
    from soie.readings import DEFAULT_MOTOR_STD_NM

    return apply_settings(SOIEParams().with_(motor_std_Nm=DEFAULT_MOTOR_STD_NM), overrides)


def _human_human(
    overrides: Mapping[str, float], reading: str, quick: bool = False
) -> tuple[dict[str, Any], dict[str, Any]]:
    from soie.experiments.human_data import noise_pattern
    from soie.experiments.human_model import predict_human_human
    from soie.params import CostParams
    from soie.sim.human import HumanHyper, WristParams

    o = dict(overrides)
    hyper = HumanHyper(
        sharp_bias_deg=o.get("haptic_sharp_deg", HumanHyper().sharp_bias_deg),
        noisy_bias_deg=o.get("haptic_noisy_deg", HumanHyper().noisy_bias_deg),
        effort_weight=o.get("effort_weight", HumanHyper().effort_weight),
    )
    wrist_map = {
        "rho_s": "rho_s",
        "coupling_Nm_per_rad": "coupling_stiffness_Nm_per_rad",
        "inertia_kgm2": "inertia_kgm2",
    }
    wrist = dataclasses.replace(WristParams(), **{wrist_map[k]: o[k] for k in wrist_map if k in o})
    cost = CostParams()
    changes: dict[str, float] = {k: o[k] for k in ("q_position", "q_velocity") if k in o}
    if "horizon_s" in o:
        changes["horizon_s"] = round(o["horizon_s"] / cost.dt_s) * cost.dt_s
    cost = dataclasses.replace(cost, **changes)
    pred = predict_human_human(hyper, wrist=wrist, cost=cost, reading=reading)
    summary = {
        "pattern": noise_pattern(pred, "cocontraction_Nm"),
        "error_pattern": noise_pattern(pred, "error_deg"),
    }
    # The SE of the closed form's effects, from Table I's fitted inputs moved about the
    # settings' own (soie claims' rule for a deterministic output).
    vals = human_human_values(
        reading, summary, fit_spread(0, quick), hyper=hyper, wrist=wrist, cost=cost
    )
    return summary, {k: v for k, v in vals.items() if ":" in k}


def _part_summaries(
    overrides: Mapping[str, float], reading: str, seed: int, quick: bool
) -> dict[str, tuple[dict[str, Any], dict[str, Any]] | None]:
    """Each held-out part under ``overrides``: its summary and the units, SEs and
    resolutions its claims are judged with (:mod:`soie.report.claims_measures`; None:
    not modelled)."""
    from soie.experiments.robot_robot import FULL_BIASES_DEG, run_robot_robot
    from soie.impedance_map import impedance_map

    full = np.asarray(FULL_BIASES_DEG)
    model = _map_params(overrides)
    imap = impedance_map(full, full, model, reading=reading)
    msum = {
        **imap.effect_sizes(),
        "map_min_lambda": imap.lambda_min,
        "map_max_lambda": imap.lambda_max,
    }
    _, mvals = map_values(reading, model.noise.motor_std_Nm, fit_spread(0, quick), imap, model)
    rr = run_robot_robot(seed=seed, quick=quick, reading=reading, hand=True, impedance_map=imap)
    hh = None if (reading, "human_human") in UNMODELLED else _human_human(overrides, reading, quick)
    return {
        "map": (msum, {k: v for k, v in mvals.items() if ":" in k}),
        "robot_robot": (dict(rr.summary), robot_robot_values(rr)),
        "human_human": hh,
    }


def held_out(
    fitted: Mapping[str, float], reading: str, *, seed: int = 0, quick: bool = True
) -> dict[str, Any]:
    """Every claim of the held-out parts, at Table I and under the fitted settings.

    Parameters
    ----------
    fitted : mapping of str to float
        The fitted settings by name (:data:`soie.experiments.explain_model.SETTINGS`), each
        in its setting's unit, applied over each part's own model; the rest as the claims'
        run has them.
    reading : str
        The model reading (the fit's).
    seed : int
        Seed of the robot-robot run (the same for both columns).
    quick : bool
        Robot-robot biases 0, 3, 7 deg (27 trials) instead of 0..7 (192).

    Returns
    -------
    dict
        ``claims``: one row per claim (``claim``, ``part``, ``title``, ``paper``,
        ``table_i`` and ``fitted`` verdicts, None where the reading does not model the
        part); ``score``: per column, ``held`` and ``judged``; ``parts``, ``not_run``
        (the time-domain parts left out), ``seed``, ``quick``.
    """
    base = _part_summaries({}, reading, seed, quick)
    fit = _part_summaries(dict(fitted), reading, seed, quick)
    rows = []
    for part in HELD_OUT_PARTS:
        t_sum, f_sum = base[part], fit[part]
        if t_sum is None or f_sum is None:
            for c in (c for c in paper.CLAIMS.values() if c.experiment == part):
                rows.append(_row(c, part, None, None))
            continue
        for (c, tv), (_, fv) in zip(
            part_verdicts(part, t_sum[0], measured=t_sum[1]),
            part_verdicts(part, f_sum[0], measured=f_sum[1]),
            strict=True,
        ):
            rows.append(_row(c, part, verdict_of(tv), verdict_of(fv)))
    score = {
        col: {
            "held": sum(1 for r in rows if r[col] is not None and r[col]["holds"]),
            "judged": sum(1 for r in rows if r[col] is not None),
            **{
                v: sum(1 for r in rows if r[col] is not None and r[col]["verdict"] == v)
                for v in VERDICTS
            },
        }
        for col in ("table_i", "fitted")
    }
    changed = [
        r["claim"]
        for r in rows
        if r["fitted"] and r["table_i"] and r["fitted"]["verdict"] != r["table_i"]["verdict"]
    ]
    return {
        "claims": rows,
        "score": score,
        "changed": changed,
        "parts": list(HELD_OUT_PARTS),
        "not_run": ["human_robot (time-domain, simulated participants)", "human_human_dyad"],
        "seed": int(seed),
        "quick": bool(quick),
    }


def _row(c: Any, part: str, t: dict[str, Any] | None, f: dict[str, Any] | None) -> dict[str, Any]:
    return {
        "claim": c.key,
        "part": part,
        "title": c.title,
        "paper": c.paper,
        "table_i": t,
        "fitted": f,
    }


def in_sample(
    stiffness_Nm_per_rad: Mapping[str, float],
    *,
    table_i: str | None = None,
    quick: bool = False,
) -> list[dict[str, Any]]:
    """The Fig. 4A claims (the fit's targets) judged on a model's four stiffnesses.

    Each stiffness is a deterministic output of its settings. At Table I (``table_i`` names
    the reading) it carries the claims run's uncertainty: Table I's fitted inputs moved by
    soie's swarm spread (:func:`~soie.report.claims_human_robot.stiffness_uncertainty`). At a
    fitted set the settings are the fit's own, so its SE is 0 and only the search's
    resolution (:func:`~soie.report.claims_measures.solver_resolution`) limits it.

    Parameters
    ----------
    stiffness_Nm_per_rad : mapping of str to float
        Stiffness by condition (SN, SS, NS, NN), Nm/rad.
    table_i : str, optional
        The reading, when these are Table I's stiffnesses.
    quick : bool
        The quick swarm for the spread (with ``table_i``).

    Returns
    -------
    list of dict
        ``claim``, ``title``, ``paper`` and the verdict (:func:`verdict_of`).
    """
    from soie.params import paper_defaults
    from soie.report.claims_human_robot import stiffness_uncertainty
    from soie.report.claims_measures import solver_resolution

    claims = [paper.CLAIMS[k] for k in IN_SAMPLE_CLAIMS]
    summary = {"stiffness_Nm_per_rad": dict(stiffness_Nm_per_rad)}
    key = "human_robot.stiffness_Nm_per_rad"
    measured: dict[str, Any]
    if table_i is not None:
        from soie.experiments.human_robot import robot_gains
        from soie.experiments.human_robot_sim import HumanRobotSettings

        gains = robot_gains(HumanRobotSettings(reading=table_i))
        measured = stiffness_uncertainty(gains, table_i, fit_spread(0, quick))
    else:
        res = solver_resolution(paper_defaults().cost)
        measured = {}
        for c in stiffness_Nm_per_rad:
            measured[f"{key}.{c}:se"] = 0.0
            measured[f"{key}.{c}:resolution"] = res
    return [
        {"claim": c.key, "title": c.title, "paper": c.paper, **verdict_of(v)}
        for c, v in part_verdicts("human_robot", summary, claims, measured=measured)
    ]
