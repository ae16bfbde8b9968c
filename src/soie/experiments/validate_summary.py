"""The summary of ``soie validate``: each model's gaps and regrets, the tolerances, the
sampled reading's aims and its consistency check (:func:`summarise`).

The model table holds the readings (:data:`~soie.experiments.validate_models.MODELS`); ``dyad_1khz``
(:data:`~soie.experiments.validate_models.CHECK`) is not a row of it but the sampled
reading's consistency check: the same model written independently, which the plant must
match within 3 standard errors. Its entry in ``models`` is kept for the tools that read it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from soie.experiments.validate_models import CHECK, MODELS

__all__ = ["SAMPLED_AIMS", "TOLERANCES", "summarise"]

#: The issue's tolerances: dyad_1khz within 3 standard errors; where a bias is >= 1 deg the
#: dyad reading within 0.005 deg in mean error and 0.5 % in cost.
TOLERANCES: dict[str, float] = {
    "dyad_1khz_se": 3.0,
    "dyad_bias_at_least_deg": 1.0,
    "dyad_mean_error_deg": 0.005,
    "dyad_cost_rel": 0.005,
}


def _finite(x: Any) -> float | None:
    v = float(x)
    return v if math.isfinite(v) else None


def summarise(table: pd.DataFrame, regrets: pd.DataFrame) -> dict[str, Any]:
    """The gaps, tolerances and regrets of a validate run.

    Parameters
    ----------
    table, regrets : pandas.DataFrame
        The ``table`` and ``regrets`` of a
        :class:`~soie.experiments.validate.ValidateResult`.

    Returns
    -------
    dict
        - ``models``: per model, ``worst_mean_error_gap_deg`` (largest |model - plant| over
          the rows; ``_with_feedback``: over the rows where some robot's lambda is > 0),
          ``worst_cost_rel_gap`` and ``median_cost_rel_gap`` (of |model - plant| / plant),
          ``median_variance_ratio`` (model / plant),
          ``worst_regret_rel`` (largest Monte Carlo regret of that model's lambda, None
          where its controllers did not run), ``median_regret_rel``.
        - ``tolerances``: the checks of :data:`TOLERANCES` with their counts.
        - ``regret``: per reading, worst and median regret (Monte Carlo and exact), the
          worst condition, and how many conditions the Monte Carlo confirms.
    """
    models: dict[str, Any] = {}
    for m in (*MODELS, CHECK):
        gap = table[f"{m}_mean_gap_deg"].abs()
        rel = table[f"{m}_cost_rel_gap"].abs()
        reg = regrets.loc[regrets["reading"] == m, "regret_mc"]
        # rows where some robot feeds back: a pair with both lambdas 0 (the sampled
        # reading's constant low) is a free mass whose measured mean the noise moves by
        # tens of degrees, with a standard error as large
        fed = (table["lambda_own"] > 0) | (table["lambda_partner"] > 0)
        models[m] = {
            "worst_mean_error_gap_deg": _finite(gap.max()),
            "worst_mean_error_gap_deg_with_feedback": _finite(gap[fed].max())
            if fed.any()
            else None,
            "worst_cost_rel_gap": _finite(rel.max()),
            "median_cost_rel_gap": _finite(rel.median()),
            "median_variance_ratio": _finite(table[f"{m}_variance_ratio"].median()),
            "worst_regret_rel": _finite(reg.max()) if len(reg) else None,
            "median_regret_rel": _finite(reg.median()) if len(reg) else None,
        }
    k = TOLERANCES["dyad_1khz_se"]
    within = {
        q: int((table[f"dyad_1khz_{q}_z"].abs() <= k).sum()) for q in ("mean", "variance", "cost")
    }
    n = len(table)
    biased = table[
        np.maximum(table["bias_1_deg"], table["bias_2_deg"]) >= TOLERANCES["dyad_bias_at_least_deg"]
    ]
    mean_ok = biased["dyad_mean_gap_deg"].abs() <= TOLERANCES["dyad_mean_error_deg"]
    cost_ok = biased["dyad_cost_rel_gap"].abs() <= TOLERANCES["dyad_cost_rel"]
    own = (biased["controller"] == "soie") & (biased["reading"] == "dyad")
    tolerances = {
        "dyad_1khz": {
            "standard_errors": k,
            "rows": n,
            "within": within,
            "worst_abs_z": {
                q: _finite(table[f"dyad_1khz_{q}_z"].abs().max())
                for q in ("mean", "variance", "cost")
            },
            "expected_outside_if_gaussian": float(n * math.erfc(k / math.sqrt(2.0))),
            "z_mean": {
                q: _finite(table[f"dyad_1khz_{q}_z"].mean()) for q in ("mean", "variance", "cost")
            },
            "z_std": {
                q: _finite(table[f"dyad_1khz_{q}_z"].std()) for q in ("mean", "variance", "cost")
            },
        },
        "dyad": {
            "rows_with_a_bias_at_least_1_deg": len(biased),
            "mean_within_0.005_deg": int(mean_ok.sum()),
            "cost_within_0.5_percent": int(cost_ok.sum()),
            "holds": bool(mean_ok.all() and cost_ok.all()) if len(biased) else None,
            "at_its_own_lambda": {
                "rows": int(own.sum()),
                "mean_within_0.005_deg": int((mean_ok & own).sum()),
                "cost_within_0.5_percent": int((cost_ok & own).sum()),
                "worst_mean_gap_deg": _finite(biased.loc[own, "dyad_mean_gap_deg"].abs().max())
                if own.any()
                else None,
                "worst_cost_rel_gap": _finite(biased.loc[own, "dyad_cost_rel_gap"].abs().max())
                if own.any()
                else None,
            },
            "worst_mean_gap_deg": _finite(biased["dyad_mean_gap_deg"].abs().max())
            if len(biased)
            else None,
            "worst_cost_rel_gap": _finite(biased["dyad_cost_rel_gap"].abs().max())
            if len(biased)
            else None,
        },
    }
    regret: dict[str, Any] = {}
    for r, g in regrets.groupby("reading", sort=False):
        w = g.iloc[int(np.argmax(g["regret_mc"].to_numpy()))]
        regret[str(r)] = {
            "worst_mc": _finite(g["regret_mc"].max()),
            "worst_condition_deg": [float(w["bias_1_deg"]), float(w["bias_2_deg"])],
            "median_mc": _finite(g["regret_mc"].median()),
            "worst_exact": _finite(g["regret_exact"].max()),
            "confirmed": int(g["confirmed"].sum()),
            "conditions": len(g),
        }
    return {
        "models": models,
        "tolerances": tolerances,
        "regret": regret,
        "sampled_aims": _sampled_aims(table, regrets),
        "consistency_check": _consistency(table, tolerances[CHECK]),  # type: ignore[arg-type]
    }


#: The sampled reading's aims over the 8 x 8 conditions at 100 paths (issue 21).
SAMPLED_AIMS: dict[str, float] = {
    "worst_regret": 0.01,
    "median_regret": 0.002,
    "worst_mean_error_gap_se": 3.0,
}


def _sampled_aims(table: pd.DataFrame, regrets: pd.DataFrame) -> dict[str, Any] | None:
    """The aims of :data:`SAMPLED_AIMS`, each with its measured value and whether it is met."""
    reg = regrets.loc[regrets["reading"] == "sampled", "regret_mc"]
    if not len(reg) or "sampled_mean_z" not in table:
        return None
    z = table["sampled_mean_z"].abs()
    z = z[np.isfinite(z)]
    worst_z = _finite(z.max()) if len(z) else None
    out: dict[str, Any] = {
        "worst_regret": _finite(reg.max()),
        "median_regret": _finite(reg.median()),
        "worst_mean_error_gap_se": worst_z,
        "rows_mean_error_within_3_se": int((z <= 3.0).sum()),
        "rows": len(z),
        "expected_outside_3_se_if_gaussian": float(len(z) * math.erfc(3.0 / math.sqrt(2.0))),
        "aims": dict(SAMPLED_AIMS),
    }
    out["met"] = {k: (out[k] is not None and out[k] <= v) for k, v in SAMPLED_AIMS.items()}
    return out


def _consistency(table: pd.DataFrame, check: dict[str, Any]) -> dict[str, Any]:
    """dyad_1khz as the sampled model's consistency check: the two models' largest relative
    difference on the table's rows, and dyad_1khz against the plant within 3 SE."""
    diff: dict[str, float | None] = {}
    for q in ("mean_error_deg", "variance_deg2", "cost"):
        x = table[f"sampled_{q}"].to_numpy(float)
        y = table[f"{CHECK}_{q}"].to_numpy(float)
        # relative to each value, with a floor of 1e-12 of the column's largest (the zero
        # error and variance of the degenerate case's limp pairs)
        top = float(np.max(np.abs(y))) if len(y) else 0.0
        scale = np.maximum(np.abs(y), max(1e-12 * top, 1e-300))
        diff[q] = _finite(np.max(np.abs(x - y) / scale)) if len(x) else None
    return {
        "model": CHECK,
        "of": "sampled",
        "what": "the sampled reading's model written independently (closed-form Stein sums "
        "of soie.experiments.validate_models.dyad_1khz); the plant must match it within 3 SE",
        "max_rel_diff_sampled_vs_dyad_1khz": diff,
        "plant_within_3_se": check["within"],
        "rows": check["rows"],
    }
