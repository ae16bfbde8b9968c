"""The statistics of the human-robot experiment (Methods, "Statistical analysis"), on a trial table.

Steps, in the paper's order:

1. **Last four trials.** A linear mixed-effects model per controller x condition,
   ``dv ~ 1 + trial_index`` with a random intercept per participant, fitted to the last
   four trials of each block (:func:`soie.analysis.stats.last_trials_slope`); a
   non-significant slope (p > 0.05) says that performance has settled. Every later step
   uses, per participant, controller and condition, the **mean of the last 4 trials**.
2. **Normalisation** (eq. eq_normalisation) of the tracking error and the effort within
   each participant, over that participant's 8 condition means (the "means of all trials
   of the specific participant", read as the 8 controller x condition means).
3. **Human cost** ``J_h = 0.70 e_n + 0.30 tau_n``.
4. **Shapiro-Wilk** per controller x condition cell, **Friedman** across the 8 cells.
5. **3-way repeated-measures ART ANOVA** (human noise x robot noise x controller, all
   within, subject = participant) with ``strata="separate"``: each effect is tested
   against its own subject x effect error term, the classical repeated-measures ANOVA
   (R's ``Error(participant/(human*robot*controller))``). The pooled-error version
   (ARTool's ``Error(participant)``) is reported beside it.
6. **Paired Wilcoxon** SOIE vs HIC in each condition, Holm-Bonferroni corrected over the
   four conditions of a measure.

Measures: ``human_error_deg`` (eq. e:error of the human's handle), ``effort_Nm``
(eq. e:humaneffort from the calibrated EMG), ``J_h`` and ``robot_error_deg``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from soie._errors import InputError
from soie.analysis.art import art_anova
from soie.analysis.normalise import human_cost, minmax_normalise
from soie.analysis.stats import friedman, last_trials_slope, paired_wilcoxon, shapiro_by

__all__ = [
    "FACTORS",
    "MEASURES",
    "HumanRobotAnalysis",
    "analyse",
    "condition_means",
    "last_trials",
    "learning_check",
]

#: The within-participant factors of the ART ANOVA.
FACTORS: tuple[str, ...] = ("human_noise", "robot_noise", "controller")
#: The measures analysed.
MEASURES: tuple[str, ...] = ("human_error_deg", "effort_Nm", "J_h", "robot_error_deg")
_KEYS = ["participant", "controller", "condition"]
_REQUIRED = [*_KEYS, "phase", "trial_in_block", "human_error_deg", "effort_Nm", "robot_error_deg"]


def _check(trials: pd.DataFrame) -> pd.DataFrame:
    if not isinstance(trials, pd.DataFrame):
        raise InputError("trials must be a pandas DataFrame")
    missing = [c for c in _REQUIRED if c not in trials.columns]
    if missing:
        raise InputError(f"the trial table lacks column(s) {missing}")
    out = trials[trials["phase"] == "interaction"]
    if out.empty:
        raise InputError("the trial table has no interaction trials")
    return out


def last_trials(trials: pd.DataFrame, last: int = 4) -> pd.DataFrame:
    """The last ``last`` interaction trials of each participant x controller x condition.

    Parameters
    ----------
    trials : pandas.DataFrame
        The trial table (see :func:`analyse`).
    last : int
        Trials kept per block.
    """
    it = _check(trials)
    if isinstance(last, bool) or not isinstance(last, int) or last < 1:
        raise InputError(f"last must be an integer >= 1, got {last!r}")
    rank = it.groupby(_KEYS, observed=True)["trial_in_block"].rank(method="first", ascending=False)
    return it[rank <= last].copy()


def learning_check(
    trials: pd.DataFrame,
    *,
    last: int = 4,
    measures: tuple[str, ...] = ("human_error_deg", "effort_Nm"),
    alpha: float = 0.05,
) -> pd.DataFrame:
    """LME slope over the last trials, per measure, controller and condition.

    Parameters
    ----------
    trials : pandas.DataFrame
        The trial table (see :func:`analyse`).
    last : int
        Trials per block in the model.
    measures : tuple of str
        Measures tested.
    alpha : float
        Level of the slope test.

    Returns
    -------
    pandas.DataFrame
        ``measure`` plus the columns of :func:`soie.analysis.stats.last_trials_slope`
        (``controller``, ``condition``, ``slope``, ``se``, ``p_val``, ``flat``, ...).
    """
    it = _check(trials)
    frames = []
    for dv in measures:
        res = last_trials_slope(
            it,
            dv,
            trial="trial_in_block",
            subject="participant",
            group=["controller", "condition"],
            last=last,
            alpha=alpha,
        )
        frames.append(res.assign(measure=dv))
    out = pd.concat(frames, ignore_index=True)
    return out[["measure", *[c for c in out.columns if c != "measure"]]]


def condition_means(trials: pd.DataFrame, *, last: int = 4) -> pd.DataFrame:
    """Per participant, controller and condition: the mean of the last trials, normalised.

    Parameters
    ----------
    trials : pandas.DataFrame
        The trial table (see :func:`analyse`).
    last : int
        Trials averaged per block.

    Returns
    -------
    pandas.DataFrame
        ``participant``, ``controller``, ``condition``, ``human_noise`` ("S"/"N"),
        ``robot_noise``, the means of ``human_error_deg``, ``effort_Nm``,
        ``robot_error_deg`` (and of ``prediction_error_deg`` when present), then
        ``human_error_deg_n``, ``effort_Nm_n`` (eq. eq_normalisation within participant)
        and ``J_h``.
    """
    lt = last_trials(trials, last)
    cols = ["human_error_deg", "effort_Nm", "robot_error_deg"]
    cols += [
        c for c in ("prediction_error_deg", "cocontraction_Nm", "effort_true_Nm") if c in lt.columns
    ]
    m = lt.groupby(_KEYS, observed=True, sort=True)[cols].mean().reset_index()
    m.insert(3, "robot_noise", m["condition"].str[0])
    m.insert(3, "human_noise", m["condition"].str[1])
    m["human_error_deg_n"] = minmax_normalise(
        m, "human_error_deg", "participant", on_constant="zero"
    )
    m["effort_Nm_n"] = minmax_normalise(m, "effort_Nm", "participant", on_constant="zero")
    m["J_h"] = human_cost(m["human_error_deg_n"], m["effort_Nm_n"])
    return m


def _art_rows(table: pd.DataFrame) -> list[dict[str, Any]]:
    return [
        {
            "term": str(r["term"]),
            "F": float(r["F"]),
            "df1": float(r["df1"]),
            "df2": float(r["df2"]),
            "p_val": float(r["p_val"]),
        }
        for r in table.to_dict(orient="records")
    ]


@dataclass(frozen=True, eq=False)
class HumanRobotAnalysis:
    """All the statistics of :func:`analyse`.

    Attributes
    ----------
    means : pandas.DataFrame
        :func:`condition_means`.
    learning : pandas.DataFrame
        :func:`learning_check`.
    shapiro : pandas.DataFrame
        Shapiro-Wilk per measure and cell (``measure`` column added).
    friedman : dict
        measure -> Friedman result.
    art_separate, art_pooled : dict
        measure -> ART ANOVA table (7 terms) with the separate (classical RM) and the
        pooled error strata.
    wilcoxon : pandas.DataFrame
        SOIE vs HIC per measure and condition, Holm-corrected within a measure.
    """

    means: pd.DataFrame
    learning: pd.DataFrame
    shapiro: pd.DataFrame
    friedman: dict[str, dict[str, float]]
    art_separate: dict[str, pd.DataFrame]
    art_pooled: dict[str, pd.DataFrame]
    wilcoxon: pd.DataFrame

    def difference(self, measure: str, a: str = "SOIE", b: str = "HIC") -> pd.DataFrame:
        """Per participant and condition, ``measure`` of controller a minus b.

        Parameters
        ----------
        measure : str
            A column of ``means``.
        a, b : str
            Controllers.
        """
        wide = self.means.pivot_table(
            index=["participant", "condition"], columns="controller", values=measure
        )
        return (wide[a] - wide[b]).rename(f"{measure}_{a}_minus_{b}").reset_index()

    def mean_difference(self, measure: str, a: str = "SOIE", b: str = "HIC") -> dict[str, float]:
        """condition -> mean over participants of ``measure`` (a - b).

        Parameters
        ----------
        measure : str
            A column of ``means``.
        a, b : str
            Controllers.
        """
        d = self.difference(measure, a, b)
        col = d.columns[-1]
        return {str(k): float(v) for k, v in d.groupby("condition")[col].mean().items()}

    def wilcoxon_p(self, measure: str) -> dict[str, float]:
        """condition -> Holm-corrected p of SOIE vs HIC for ``measure``.

        Parameters
        ----------
        measure : str
            One of the analysed measures.
        """
        w = self.wilcoxon[self.wilcoxon["measure"] == measure]
        return {str(c): float(p) for c, p in zip(w["condition"], w["p_corr"], strict=True)}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready statistics."""
        flat = self.learning.groupby("measure")["flat"].mean()
        return {
            "learning_check": {
                "fraction_flat": {str(k): float(v) for k, v in flat.items()},
                "slopes": [
                    {k: (v if isinstance(v, str | bool) else float(v)) for k, v in r.items()}
                    for r in self.learning[
                        ["measure", "controller", "condition", "slope", "p_val", "flat"]
                    ].to_dict(orient="records")
                ],
            },
            "shapiro_non_normal_cells": {
                str(m): int((~g["normal"].astype(bool)).sum())
                for m, g in self.shapiro.groupby("measure")
            },
            "friedman": self.friedman,
            "art_anova": {m: _art_rows(t) for m, t in self.art_separate.items()},
            "art_anova_pooled": {m: _art_rows(t) for m, t in self.art_pooled.items()},
            "wilcoxon": {
                m: {
                    str(r["condition"]): {
                        "p_holm": float(r["p_corr"]),
                        "p_unc": float(r["p_unc"]),
                        "W": float(r["W"]),
                        "median_diff": float(r["median_diff"]),
                    }
                    for r in self.wilcoxon[self.wilcoxon["measure"] == m].to_dict(orient="records")
                }
                for m in self.wilcoxon["measure"].unique()
            },
        }


def analyse(
    trials: pd.DataFrame, *, last: int = 4, measures: tuple[str, ...] = MEASURES
) -> HumanRobotAnalysis:
    """Run every step of the module docstring on a trial table.

    Parameters
    ----------
    trials : pandas.DataFrame
        One row per trial: ``participant``, ``phase``, ``controller``, ``condition``,
        ``trial_in_block``, ``human_error_deg``, ``effort_Nm``, ``robot_error_deg``.
    last : int
        Trials per block kept (4).
    measures : tuple of str
        Among :data:`MEASURES`.

    Returns
    -------
    HumanRobotAnalysis
    """
    learning = learning_check(trials, last=last)
    means = condition_means(trials, last=last)
    unknown = [m for m in measures if m not in means.columns]
    if unknown:
        raise InputError(f"unknown measure(s) {unknown}: use {MEASURES}")
    shap, fried, art_s, art_p, wil = [], {}, {}, {}, []
    for dv in measures:
        y = means[dv].to_numpy(dtype=float)
        if np.ptp(y) == 0:
            continue
        try:
            shap.append(shapiro_by(means, dv, by=["controller", "condition"]).assign(measure=dv))
        except InputError:
            pass
        fried[dv] = friedman(means, dv, within=list(FACTORS), subject="participant")
        art_s[dv] = art_anova(
            means, dv, within=list(FACTORS), subject="participant", strata="separate"
        )
        art_p[dv] = art_anova(
            means, dv, within=list(FACTORS), subject="participant", strata="pooled"
        )
        wil.append(
            paired_wilcoxon(
                means,
                dv,
                factor="controller",
                subject="participant",
                by="condition",
                pairs=[("SOIE", "HIC")],
                correction="holm",
                family="all",
            ).assign(measure=dv)
        )
    shapiro = (
        pd.concat(shap, ignore_index=True) if shap else pd.DataFrame(columns=["measure", "normal"])
    )
    wilcoxon = pd.concat(wil, ignore_index=True) if wil else pd.DataFrame(columns=["measure"])
    return HumanRobotAnalysis(
        means=means,
        learning=learning,
        shapiro=shapiro,
        friedman=fried,
        art_separate=art_s,
        art_pooled=art_p,
        wilcoxon=wilcoxon,
    )
