"""Fig. 2: the robot-robot experiment.

Each panel is drawn from the tables of a :class:`~soie.experiments.robot_robot.RobotRobotResult`
(its ``trials``, ``timeseries`` and ``summary``), so a run can be re-plotted from its saved
``trials.parquet`` and ``timeseries.parquet`` without running it again. :func:`figures` gives
all five; ``result.save(out, figures=figures(result))`` writes them beside the tables.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from soie._io import pyplot
from soie.experiments.robot_robot import CONTROLLERS, RobotRobotResult
from soie.model import DEG_PER_RAD

__all__ = [
    "decoded_figure",
    "effort_figure",
    "error_difference_figure",
    "figures",
    "prediction_figure",
]


def figures(result: RobotRobotResult) -> dict[str, Any]:
    """The panels of Fig. 2 as matplotlib figures, keyed by file stem.

    Parameters
    ----------
    result : RobotRobotResult
        A run of :func:`soie.experiments.robot_robot.run_robot_robot`.

    Returns
    -------
    dict of str to matplotlib.figure.Figure
        ``fig2a_impedance_map`` (the SOIE map, :meth:`soie.impedance_map.ImpedanceMap.plot`),
        ``fig2b_effort`` (:func:`effort_figure`), ``fig2c_decoded_target``
        (:func:`decoded_figure` in the result's example condition),
        ``fig2d_error_difference`` (:func:`error_difference_figure`) and
        ``fig2e_prediction`` (:func:`prediction_figure`).
    """
    return {
        "fig2a_impedance_map": result.impedance_map.plot(),
        "fig2b_effort": effort_figure(result.trials),
        "fig2c_decoded_target": decoded_figure(
            result.trials, result.timeseries, result.example_condition
        ),
        "fig2d_error_difference": error_difference_figure(result.trials, result.summary),
        "fig2e_prediction": prediction_figure(result.trials),
    }


_COLOURS = {"soie": "tab:green", "high": "tab:red", "low": "tab:blue"}


def _paired(trials: pd.DataFrame, value: str) -> pd.DataFrame:
    """Per-condition table of one measure, one column per controller."""
    return trials.pivot_table(
        index=["bias_1_deg", "bias_2_deg"], columns="controller", values=value
    )


def effort_figure(trials: pd.DataFrame) -> Any:
    """Fig. 2B: effort of low / high impedance minus that of SOIE, per condition.

    Parameters
    ----------
    trials : pandas.DataFrame
        The trial table (``RobotRobotResult.trials``): ``controller``, the biases and
        ``effort_rms_Nm`` (Nm).

    Returns
    -------
    matplotlib.figure.Figure
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(4.4, 3.8))
    w = _paired(trials, "effort_rms_Nm")
    others = [k for k in ("low", "high") if k in w.columns and "soie" in w.columns]
    data = [(w[k] - w["soie"]).to_numpy(float) for k in others]
    if data:
        ax.boxplot(data, showfliers=False)
        ax.set_xticks(range(1, len(others) + 1), [f"{k} - SOIE" for k in others])
        rng = np.random.default_rng(0)  # jitter of the dots only
        for i, (k, d) in enumerate(zip(others, data, strict=True)):
            ax.scatter(
                1 + i + rng.uniform(-0.12, 0.12, d.size), d, s=9, color=_COLOURS[k], alpha=0.7
            )
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_ylabel("effort difference (Nm, RMS interaction torque)")
    ax.set_title("B: effort relative to SOIE")
    return fig


def decoded_figure(
    trials: pd.DataFrame, timeseries: pd.DataFrame, condition: tuple[float, float]
) -> Any:
    """Fig. 2C: decoded target of robot 1 in one condition, one line per controller.

    Top: the decoded target eta~ + tau / K (e:prediction) against the real target.
    Bottom: the torque term tau / K alone (the variant measure).

    Parameters
    ----------
    trials : pandas.DataFrame
        The trial table (``RobotRobotResult.trials``).
    timeseries : pandas.DataFrame
        The long-format samples (``RobotRobotResult.timeseries``).
    condition : (float, float)
        Biases (b1, b2) of the condition shown, deg.

    Returns
    -------
    matplotlib.figure.Figure
    """
    plt = pyplot()
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7.0, 5.2), sharex=True)
    sel = trials[(trials["bias_1_deg"] == condition[0]) & (trials["bias_2_deg"] == condition[1])]
    drawn_target = False
    for _, row in sel.iterrows():
        ts = timeseries[(timeseries["trial"] == row["trial"]) & (timeseries["robot"] == 1)]
        t = ts["time_s"].to_numpy(float)
        if not drawn_target:
            ax.plot(t, ts["target_deg"], color="k", lw=1.6, label="real target")
            drawn_target = True
        kind = str(row["controller"])
        ax.plot(t, ts["decoded_target_deg"], color=_COLOURS[kind], lw=1.0, label=kind)
        term = ts["interaction_torque_Nm"].to_numpy(float) / row["stiffness_Nm_per_rad_1"]
        ax2.plot(t, term * DEG_PER_RAD, color=_COLOURS[kind], lw=1.0, label=kind)
    ax.set_ylabel("target (deg)")
    ax.set_title(f"C: decoded target of robot 1, biases {condition[0]:g} / {condition[1]:g} deg")
    ax.legend(fontsize=8, ncol=4)
    ax2.set_ylabel("torque term tau/K (deg)")
    ax2.set_xlabel("time (s)")
    return fig


def error_difference_figure(trials: pd.DataFrame, summary: dict[str, Any]) -> Any:
    """Fig. 2D: tracking-error difference to SOIE against the noise difference.

    Parameters
    ----------
    trials : pandas.DataFrame
        The trial table (``RobotRobotResult.trials``): ``controller``, the biases and
        ``error_rms_deg`` (deg).
    summary : dict
        :func:`soie.experiments.robot_robot_measures.summarise` of ``trials``: its
        ``error_diff_vs_noise_diff_r``, ``_slope`` and ``_intercept`` give the legend's r
        and the fitted lines.

    Returns
    -------
    matplotlib.figure.Figure
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(4.8, 3.8))
    w = _paired(trials, "error_rms_deg")
    nd = np.abs(
        w.index.get_level_values(0).to_numpy(float) - w.index.get_level_values(1).to_numpy(float)
    )
    xs = np.linspace(0.0, float(nd.max()) if nd.size else 1.0, 2)
    for k in ("low", "high"):
        if k not in w.columns or "soie" not in w.columns:
            continue
        d = (w[k] - w["soie"]).to_numpy(float)
        r = summary["error_diff_vs_noise_diff_r"].get(k, math.nan)
        ax.scatter(nd, d, s=12, color=_COLOURS[k], alpha=0.75, label=f"{k} - SOIE (r = {r:.3f})")
        slope = summary["error_diff_vs_noise_diff_slope"].get(k, math.nan)
        icpt = summary["error_diff_vs_noise_diff_intercept"].get(k, math.nan)
        if math.isfinite(slope):
            ax.plot(xs, icpt + slope * xs, color=_COLOURS[k], lw=1.0)
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_xlabel("noise difference |b1 - b2| (deg)")
    ax.set_ylabel("error difference (deg, sum of both robots)")
    ax.set_title("D: tracking error relative to SOIE")
    ax.legend(fontsize=8)
    return fig


def prediction_figure(trials: pd.DataFrame) -> Any:
    """Fig. 2E: RMS error of the decoded target, robots with unbiased vs biased sensing.

    Bars are the mean (error bars the std) over robots of each controller and group.

    Parameters
    ----------
    trials : pandas.DataFrame
        The trial table (``RobotRobotResult.trials``): ``controller``, ``bias_i_deg`` and
        ``prediction_rms_deg_i`` (deg) of each robot i = 1, 2.

    Returns
    -------
    matplotlib.figure.Figure
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.0, 3.8))
    rows = []
    for i in (1, 2):
        part = trials[["controller", f"bias_{i}_deg", f"prediction_rms_deg_{i}"]]
        rows.append(part.set_axis(["controller", "bias", "pred"], axis=1))
    long = pd.concat(rows, ignore_index=True)
    long["group"] = np.where(long["bias"] == 0, "unbiased (0 deg)", "biased (> 0 deg)")
    groups = ["unbiased (0 deg)", "biased (> 0 deg)"]
    kinds = [k for k in CONTROLLERS if k in set(long["controller"])]
    width = 0.8 / max(len(kinds), 1)
    for j, k in enumerate(kinds):
        means, sds = [], []
        for g in groups:
            v = long.loc[(long["controller"] == k) & (long["group"] == g), "pred"].to_numpy(float)
            means.append(float(np.mean(v)) if v.size else math.nan)
            sds.append(float(np.std(v)) if v.size else math.nan)
        x = np.arange(len(groups)) + (j - (len(kinds) - 1) / 2) * width
        ax.bar(x, means, width, yerr=sds, color=_COLOURS[k], label=k, capsize=3)
    ax.set_xticks(np.arange(len(groups)), groups)
    ax.set_ylabel("prediction error RMS(decoded - target) (deg)")
    ax.set_title("E: target prediction")
    ax.legend(fontsize=8)
    return fig
