"""Fig. 4 and Fig. S1: the human-robot experiment with simulated participants.

Drawn from a :class:`~soie.experiments.human_robot.HumanRobotResult` (its trials, samples,
analysis and summary), so a result can be re-plotted without running it again:
``result.save(out, figures=figures(result))`` writes them beside the tables.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from soie._io import pyplot
from soie.experiments.human_robot import HumanRobotResult
from soie.experiments.protocol import CONDITIONS

__all__ = ["figures"]

_COLOURS = {"SOIE": "C0", "HIC": "C1"}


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
    return {
        "fig4A_error_effort": _fig_error_effort(r),
        "fig4B_human_cost": _fig_difference(
            r, "J_h", "SOIE", "HIC", "B  human cost J_h: SOIE minus HIC", "J_h difference"
        ),
        "fig4C_robot_error": _fig_difference(
            r,
            "robot_error_deg",
            "HIC",
            "SOIE",
            "C  robot tracking error: HIC minus SOIE",
            "error reduction (deg)",
        ),
        "fig4D_prediction": _fig_prediction(r),
        "figS1_learning": _fig_learning(r),
    }


def _fig_error_effort(r: HumanRobotResult) -> Any:
    plt = pyplot()
    m = r.analysis.means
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
        f"A  last 4 trials per condition, {r.summary['participants']} SIMULATED participants",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def _fig_difference(
    r: HumanRobotResult, measure: str, a: str, b: str, title: str, ylabel: str
) -> Any:
    plt = pyplot()
    d = r.analysis.difference(measure, a, b)
    col = d.columns[-1]
    ps = r.analysis.wilcoxon_p(measure)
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
    ax.set_title(f"{title}\n(SIMULATED participants)", fontsize=9)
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


def _fig_learning(r: HumanRobotResult) -> Any:
    plt = pyplot()
    it = r.trials[r.trials["phase"] == "interaction"].copy()
    grp = it.groupby("participant")["emg_cocontraction_Nm"]
    lo, hi = grp.transform("min"), grp.transform("max")
    it["cocontraction_n"] = (
        (it["emg_cocontraction_Nm"] - lo) / (hi - lo).where(hi > lo, 1.0)
    ).astype(float)
    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True, sharey="row")
    for col, ctrl in enumerate(("SOIE", "HIC")):
        for row, (measure, label) in enumerate(
            (
                ("human_error_deg", "tracking error (deg)"),
                ("cocontraction_n", "normalised cocontraction"),
            )
        ):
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
            if row == 1:
                ax.set_xlabel("trial in block")
    axes[0, 0].legend(fontsize=7, title="robot-human", title_fontsize=7)
    fig.suptitle(
        "Fig. S1  error and cocontraction over trials, mean ± SE (SIMULATED participants)",
        fontsize=10,
    )
    fig.tight_layout()
    return fig
