"""Measures of the robot-robot experiment: per trial, and the statistics across trials.

The per-trial measures of a simulated batch (:func:`trial_measures`) and the across-trial
statistics of a trial table (:func:`summarise`); :mod:`soie.experiments.robot_robot` runs the
experiment and re-exports both. Every definition is in ``docs/measures.md``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy import stats

from soie.analysis.metrics import pearson_r, rms, rms_error, snr_db, xcorr_delay
from soie.model import DEG_PER_RAD
from soie.sim.dyad import DyadResult

__all__ = ["CONTROLLERS", "MAX_LAG_S", "summarise", "trial_measures"]

FloatArray = NDArray[np.float64]

#: The controllers, in the order of the trial table.
CONTROLLERS: tuple[str, ...] = ("soie", "high", "low")
#: Search window of the cross-correlation delay, s.
MAX_LAG_S = 2.0

_MEASURES = ("pearson_r", "snr_db", "delay_s", "effort_rms_Nm", "error_rms_deg")


def trial_measures(result: DyadResult, *, max_lag_s: float = MAX_LAG_S) -> pd.DataFrame:
    """The per-trial measures of a simulated batch, one row per trial.

    All use the recorded samples (100 Hz) over the whole trial, ``t in [0, T)``, 1000
    samples for T = 10 s; means are plain means of the samples.

    Columns (robot i = 1, 2; a column without suffix combines the two robots):

    - ``error_rms_deg_i``: tracking error (e:error), ``sqrt(mean((q* - q_i)^2))``, deg, the
      handle angle against the true target. ``error_rms_deg`` = error_1 + error_2, the
      paper's tracking performance.
    - ``effort_rms_Nm_i``: effort (e:effort), ``sqrt(mean(tau_i^2))`` of the interaction
      torque measured by robot i's torque sensor, Nm. ``effort_rms_Nm`` is the mean of the
      two (they are equal up to sensor noise: tau_2 = -tau_1).
    - ``pearson_r_i``: Pearson r between the decoded target eta_hat_i = eta~_i + tau_i / K_i
      (e:prediction; eta~ the robot's sensed target, tau its measured interaction torque,
      K its control stiffness, Nm/rad) and the true target q*.
    - ``snr_db_i``: ``10 log10(mean(q*^2) / mean((eta_hat_i - q*)^2))``: signal = the true
      target, noise = everything in the decoded target that is not the target (bias
      included, means not removed).
    - ``delay_s_i``: lag of eta_hat_i behind q* at the peak of their cross-correlation (the
      Pearson r of the overlapping segments at each lag, lags within +-``max_lag_s``),
      positive when the prediction lags.
    - ``prediction_rms_deg_i``: ``sqrt(mean((eta_hat_i - q*)^2))``, deg (Fig. 2E).
    - ``torque_r_i`` (variant, not the paper's): Pearson r between the torque term alone,
      tau_i / K_i, and q*: the target information the torque carries beyond one's own
      sensing. tau_2 = -tau_1, so ``torque_r_2 = -torque_r_1`` up to sensor noise; the
      combined ``torque_abs_r`` is the mean of |torque_r_i|.
    - ``motor_rms_Nm_i``: RMS motor command, Nm.

    ``pearson_r``, ``snr_db``, ``delay_s``, ``prediction_rms_deg`` are the means of the two
    robots. ``saturated_steps`` and ``watchdog_trips`` are the sums over the two robots.

    Parameters
    ----------
    result : DyadResult
        A simulated batch of n_trials trials (:func:`soie.sim.dyad.simulate_dyad`).
    max_lag_s : float
        Search window of the cross-correlation delay, s (lags within +-max_lag_s).

    Returns
    -------
    pandas.DataFrame
        n_trials rows, in the batch's trial order, with the columns above.
    """
    tgt = (result.target_rad * DEG_PER_RAD).T  # (n, T)
    ang = np.moveaxis(result.angle_rad, 0, -1) * DEG_PER_RAD  # (n, 2, T)
    dec = np.moveaxis(result.decoded_target_rad, 0, -1) * DEG_PER_RAD
    tau = np.moveaxis(result.sensed_torque_Nm, 0, -1)
    u = np.moveaxis(result.motor_torque_Nm, 0, -1)
    K = result.stiffness_Nm_per_rad  # (n, 2)
    dt = float(result.time_s[1] - result.time_s[0]) if result.time_s.size > 1 else 0.01
    t2 = np.broadcast_to(tgt[:, None, :], dec.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        torque_term = np.where(K[..., None] > 0, tau / K[..., None], np.nan) * DEG_PER_RAD
    cols: dict[str, Any] = {}
    per_robot = {
        "error_rms_deg": np.asarray(rms_error(t2, ang)),
        "effort_rms_Nm": np.asarray(rms(tau)),
        "pearson_r": np.asarray(pearson_r(t2, dec)),
        "snr_db": np.asarray(snr_db(t2, dec)),
        "delay_s": np.asarray(xcorr_delay(t2, dec, dt, max_lag_s=max_lag_s)),
        "prediction_rms_deg": np.asarray(rms_error(t2, dec)),
        "torque_r": np.asarray(pearson_r(t2, torque_term)),
        "motor_rms_Nm": np.asarray(rms(u)),
    }
    for name, v in per_robot.items():
        cols[f"{name}_1"] = v[:, 0]
        cols[f"{name}_2"] = v[:, 1]
    combined = {
        "error_rms_deg": per_robot["error_rms_deg"].sum(axis=1),
        "effort_rms_Nm": per_robot["effort_rms_Nm"].mean(axis=1),
    }
    for name in ("pearson_r", "snr_db", "delay_s", "prediction_rms_deg"):
        combined[name] = per_robot[name].mean(axis=1)
    combined["torque_abs_r"] = np.abs(per_robot["torque_r"]).mean(axis=1)
    cols.update(combined)
    cols["saturated_steps"] = result.saturated_steps.sum(axis=1)
    cols["watchdog_trips"] = result.watchdog_trips.sum(axis=1)
    return pd.DataFrame(cols)


def _ttest(a: FloatArray, b: FloatArray) -> dict[str, float]:
    """Paired t-test of a against b (scipy.stats.ttest_rel(a, b)); mean_diff = mean(a - b)."""
    d = a - b
    if d.size < 2 or np.all(d == d[0]):
        t, p = math.nan, math.nan
    else:
        res = stats.ttest_rel(a, b)
        t, p = float(res.statistic), float(res.pvalue)
    return {
        "t": t,
        "p": p,
        "n": int(d.size),
        "mean_diff": float(np.mean(d)) if d.size else math.nan,
    }


def _line(x: FloatArray, y: FloatArray) -> tuple[float, float, float]:
    """Pearson r, slope and intercept of y on x (NaN when undefined)."""
    if x.size < 2 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return math.nan, math.nan, math.nan
    fit = stats.linregress(x, y)
    return float(fit.rvalue), float(fit.slope), float(fit.intercept)


def summarise(trials: pd.DataFrame) -> dict[str, Any]:
    """Across-trial statistics of a trial table.

    Parameters
    ----------
    trials : pandas.DataFrame
        One row per trial with ``controller``, ``bias_1_deg``, ``bias_2_deg`` and the
        columns of :func:`trial_measures` (the ``trials`` of
        :class:`~soie.experiments.robot_robot.RobotRobotResult`).

    Returns
    -------
    dict
        - ``trials``: number of trials.
        - ``pearson_r``, ``snr_db``, ``delay_s``, ``effort_rms_Nm``, ``error_rms_deg``,
          ``prediction_rms_deg``, ``torque_abs_r``: ``{controller: mean over its trials}``
          of the trial columns (see :func:`trial_measures`; ``error_rms_deg`` is the sum
          over the two robots).
        - ``ttest``: for ``effort_rms_Nm`` and ``error_rms_deg``, ``soie_vs_low`` and
          ``soie_vs_high``: ``scipy.stats.ttest_rel(other, soie)`` paired by noise
          condition, ``{t, p, n, mean_diff}`` with mean_diff = mean(other - soie).
        - ``error_diff_vs_noise_diff_r`` / ``_slope`` / ``_intercept``: for ``low`` and
          ``high``, the least-squares line of error(other) - error(soie) (deg, per
          condition) on the noise difference |b1 - b2| (deg): Pearson r, slope (deg/deg),
          intercept (deg).
    """
    out: dict[str, Any] = {"trials": len(trials)}
    kinds = [k for k in CONTROLLERS if k in set(trials["controller"])]
    for name in (*_MEASURES, "prediction_rms_deg", "torque_abs_r"):
        out[name] = {k: float(trials.loc[trials["controller"] == k, name].mean()) for k in kinds}
    keys = ["bias_1_deg", "bias_2_deg"]
    wide = trials.pivot_table(
        index=keys, columns="controller", values=["effort_rms_Nm", "error_rms_deg"]
    )
    out["ttest"] = {}
    for name in ("effort_rms_Nm", "error_rms_deg"):
        out["ttest"][name] = {}
        for other in ("low", "high"):
            if "soie" in kinds and other in kinds:
                a = wide[(name, other)].to_numpy(float)
                b = wide[(name, "soie")].to_numpy(float)
                out["ttest"][name][f"soie_vs_{other}"] = _ttest(a, b)
    nd = np.abs(
        wide.index.get_level_values(0).to_numpy(float)
        - wide.index.get_level_values(1).to_numpy(float)
    )
    r_out: dict[str, float] = {}
    s_out: dict[str, float] = {}
    i_out: dict[str, float] = {}
    for other in ("low", "high"):
        if "soie" in kinds and other in kinds:
            diff = (wide[("error_rms_deg", other)] - wide[("error_rms_deg", "soie")]).to_numpy(
                float
            )
            r_out[other], s_out[other], i_out[other] = _line(nd, diff)
    out["error_diff_vs_noise_diff_r"] = r_out
    out["error_diff_vs_noise_diff_slope"] = s_out
    out["error_diff_vs_noise_diff_intercept"] = i_out
    return out
