"""Fig. 4 and Fig. S1: the human-robot experiment, simulated or your own.

:func:`figures` draws them from a :class:`~soie.experiments.human_robot.HumanRobotResult`
(its trials, samples, analysis and summary), so a result can be re-plotted without running
it again: ``result.save(out, figures=figures(result))`` writes them beside the tables.
:func:`trial_figures` draws the panels that need only a trial table and its analysis from
your own data (``soie analyse``); the panels of :data:`NOT_FROM_TRIALS` need the
simulation's samples and are not drawn there.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from soie._io import pyplot
from soie.experiments.human_analysis import HumanRobotAnalysis
from soie.experiments.human_robot import HumanRobotResult
from soie.experiments.protocol import CONDITIONS

__all__ = ["NOT_FROM_TRIALS", "figures", "trial_figures"]

_COLOURS = {"SOIE": "C0", "HIC": "C1"}
_SIMULATED = "SIMULATED participants"

#: Panels of :func:`figures` that :func:`trial_figures` does not draw, stem -> why.
NOT_FROM_TRIALS: dict[str, str] = {
    "fig4D_prediction": (
        "the robot's predicted target over a trial is in the 100 Hz samples of a "
        "simulated run, not in a trial table"
    ),
}


def _p_text(p: float) -> str:
    return "p = n/a" if not math.isfinite(p) else (f"p = {p:.3f}" if p >= 0.001 else "p < 0.001")


def figures(result: HumanRobotResult) -> dict[str, Any]:
    """Fig. 4 A-D and Fig. S1 of a human-robot run, by file stem.

    Parameters
    ----------
    result : HumanRobotResult
        A run of :func:`soie.experiments.human_robot.run_human_robot`.

    Returns
    -------
    dict of str to matplotlib.figure.Figure
        ``fig4A_error_effort`` (error and effort of each participant, per condition),
        ``fig4B_human_cost`` (J_h, SOIE minus HIC), ``fig4C_robot_error`` (robot error,
        HIC minus SOIE), ``fig4D_prediction`` (the robot's predicted target in NS) and
        ``figS1_learning`` (error and cocontraction over the trials of a block).
    """
    r = result
    panels = _panels(r.trials, r.analysis, f"{r.summary['participants']} {_SIMULATED}", _SIMULATED)
    return {
        "fig4A_error_effort": panels["fig4A_error_effort"],
        "fig4B_human_cost": panels["fig4B_human_cost"],
        "fig4C_robot_error": panels["fig4C_robot_error"],
        "fig4D_prediction": _fig_prediction(r),
        "figS1_learning": panels["figS1_learning"],
    }


def trial_figures(trials: pd.DataFrame, analysis: HumanRobotAnalysis) -> dict[str, Any]:
    """Fig. 4 A-C and Fig. S1 from a trial table of your own and its analysis, by stem.

    The panels of :func:`figures` but ``fig4D_prediction`` (see :data:`NOT_FROM_TRIALS`),
    titled with the number of participants and not as simulated.

    Parameters
    ----------
    trials : pandas.DataFrame
        One row per trial (:func:`soie.experiments.user_analysis.check_trials`); Fig. S1
        shows ``emg_cocontraction_Nm`` (Nm) in its lower row when the column is there.
    analysis : HumanRobotAnalysis
        :func:`soie.experiments.human_analysis.analyse` of ``trials``.

    Returns
    -------
    dict of str to matplotlib.figure.Figure
        ``fig4A_error_effort``, ``fig4B_human_cost``, ``fig4C_robot_error`` and
        ``figS1_learning``, as in :func:`figures`.
    """
    n = int(analysis.means["participant"].nunique())
    who = f"{n} participants"
    return _panels(trials, analysis, who, who)


def _panels(
    trials: pd.DataFrame, analysis: HumanRobotAnalysis, who_n: str, who: str
) -> dict[str, Any]:
    """The panels drawn from trials and analysis; ``who_n``/``who`` go into the titles."""
    return {
        "fig4A_error_effort": _fig_error_effort(analysis.means, who_n),
        "fig4B_human_cost": _fig_difference(
            analysis,
            "J_h",
            "SOIE",
            "HIC",
            "B  human cost J_h: SOIE minus HIC",
            "J_h difference",
            who,
        ),
        "fig4C_robot_error": _fig_difference(
            analysis,
            "robot_error_deg",
            "HIC",
            "SOIE",
            "C  robot tracking error: HIC minus SOIE",
            "error reduction (deg)",
            who,
        ),
        "figS1_learning": _fig_learning(trials, who),
    }


def _fig_error_effort(m: pd.DataFrame, who_n: str) -> Any:
    plt = pyplot()
    fig, axes = plt.subplots(1, 4, figsize=(13, 3.4), sharex=True, sharey=True)
    for ax, cond in zip(axes, CONDITIONS, strict=True):
        sub = m[m["condition"] == cond]
        wide = sub.pivot_table(
            index="participant", columns="controller", values=["human_error_deg", "effort_Nm"]
        )
        for pid in wide.index:
            ax.plot(
                [
                    wide.loc[pid, ("human_error_deg", "SOIE")],
                    wide.loc[pid, ("human_error_deg", "HIC")],
                ],
                [wide.loc[pid, ("effort_Nm", "SOIE")], wide.loc[pid, ("effort_Nm", "HIC")]],
                color="0.8",
                lw=0.8,
                zorder=1,
            )
        for ctrl in ("SOIE", "HIC"):
            c = sub[sub["controller"] == ctrl]
            ax.scatter(
                c["human_error_deg"],
                c["effort_Nm"],
                color=_COLOURS[ctrl],
                label=ctrl,
                s=22,
                zorder=2,
            )
        ax.set_title(f"{cond} (robot-human)")
        ax.set_xlabel("human tracking error (deg)")
    axes[0].set_ylabel("human effort (Nm)")
    axes[0].legend(fontsize=8)
    fig.suptitle(
        f"A  last 4 trials per condition, {who_n}",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def _fig_difference(
    analysis: HumanRobotAnalysis, measure: str, a: str, b: str, title: str, ylabel: str, who: str
) -> Any:
    plt = pyplot()
    d = analysis.difference(measure, a, b)
    col = d.columns[-1]
    ps = analysis.wilcoxon_p(measure)
    fig, ax = plt.subplots(figsize=(4.2, 3.4))
    values = []
    for k, cond in enumerate(("NS", "NN")):
        v = d.loc[d["condition"] == cond, col].to_numpy(dtype=float)
        values.append(v)
        se = float(np.std(v, ddof=1) / math.sqrt(v.size)) if v.size > 1 else 0.0
        ax.bar(k, float(np.mean(v)), yerr=se, color="0.75", capsize=4)
        ax.scatter(
            np.full(v.size, k) + np.linspace(-0.15, 0.15, v.size), v, s=12, color="k", zorder=3
        )
    allv = np.concatenate([*values, [0.0]])
    lo, hi = float(np.min(allv)), float(np.max(allv))
    pad = 0.25 * (hi - lo if hi > lo else 1.0)
    ax.set_ylim(lo - 0.05 * pad, hi + pad)
    for k, cond in enumerate(("NS", "NN")):
        text = _p_text(ps.get(cond, math.nan)) + " (Holm)"
        ax.text(k, hi + 0.6 * pad, text, ha="center", va="center", fontsize=8)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xticks([0, 1], ["NS", "NN"])
    ax.set_ylabel(ylabel)
    ax.set_title(f"{title}\n({who})", fontsize=9)
    fig.tight_layout()
    return fig


def _fig_prediction(r: HumanRobotResult) -> Any:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 3.4))
    smp = r.samples
    tr = r.trials
    if smp.empty:
        ax.text(0.5, 0.5, "no samples kept (samples='none')", ha="center", transform=ax.transAxes)
        return fig
    last = tr[(tr["condition"] == "NS") & (tr["phase"] == "interaction")]
    last = last[last["trial_in_block"] == last["trial_in_block"].max()]
    ref = None
    for ctrl in ("HIC", "SOIE"):
        keys = last[last["controller"] == ctrl][["participant", "index"]]
        sub = smp.merge(keys, on=["participant", "index"])
        if sub.empty:
            continue
        wide_err = sub.assign(e=sub["prediction_deg"] - sub["target_deg"]).pivot_table(
            index="time_s", columns="participant", values="e"
        )
        if ref is None:
            first = sub[sub["participant"] == sub["participant"].min()]
            ref = first.set_index("time_s")["target_deg"]
            ax.plot(ref.index, ref.to_numpy(), color="k", lw=1.2, label="target (one trial)")
        mu = wide_err.mean(axis=1).to_numpy()
        sd = wide_err.std(axis=1, ddof=0).to_numpy()
        t = wide_err.index.to_numpy()
        base = ref.reindex(wide_err.index).to_numpy()
        ax.fill_between(
            t,
            base + mu - sd,
            base + mu + sd,
            color=_COLOURS[ctrl],
            alpha=0.35,
            lw=0,
            label=f"{ctrl} prediction: mean ± sd over participants",
        )
    ax.set_xlabel("time (s)")
    ax.set_ylabel("angle (deg)")
    ax.set_title(
        "D  robot's predicted target eta~ + tau / L, NS, last trial (SIMULATED participants)",
        fontsize=9,
    )
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return fig


def _fig_learning(trials: pd.DataFrame, who: str) -> Any:
    plt = pyplot()
    it = trials[trials["phase"] == "interaction"].copy()
    rows = [("human_error_deg", "tracking error (deg)")]
    if "emg_cocontraction_Nm" in it and it["emg_cocontraction_Nm"].notna().any():
        grp = it.groupby("participant")["emg_cocontraction_Nm"]
        lo, hi = grp.transform("min"), grp.transform("max")
        it["cocontraction_n"] = (
            (it["emg_cocontraction_Nm"] - lo) / (hi - lo).where(hi > lo, 1.0)
        ).astype(float)
        rows.append(("cocontraction_n", "normalised cocontraction"))
    size = (10, 6) if len(rows) == 2 else (10, 3.4)
    fig, axes = plt.subplots(len(rows), 2, figsize=size, sharex=True, sharey="row", squeeze=False)
    for col, ctrl in enumerate(("SOIE", "HIC")):
        for row, (measure, label) in enumerate(rows):
            ax = axes[row, col]
            sub = it[it["controller"] == ctrl]
            for k, cond in enumerate(CONDITIONS):
                g = sub[sub["condition"] == cond].groupby("trial_in_block")[measure]
                mu = g.mean()
                se: pd.Series = g.std(ddof=1) / np.sqrt(g.count().to_numpy(dtype=float))
                ax.errorbar(
                    mu.index + 1 + 0.06 * (k - 1.5),
                    mu,
                    yerr=se,
                    marker="o",
                    ms=3,
                    capsize=2,
                    label=cond,
                    color=f"C{k + 2}",
                )
            ax.set_title(f"{'AB'[row]}  {ctrl}", loc="left", fontsize=9)
            if col == 0:
                ax.set_ylabel(label)
            if row == len(rows) - 1:
                ax.set_xlabel("trial in block")
    axes[0, 0].legend(fontsize=7, title="robot-human", title_fontsize=7)
    what = "error and cocontraction" if len(rows) == 2 else "error"
    fig.suptitle(f"Fig. S1  {what} over trials, mean ± SE ({who})", fontsize=10)
    fig.tight_layout()
    return fig
