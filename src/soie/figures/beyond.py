"""Figures of the beyond-the-paper results: fixed-point map, lambda(t), adapted lambda.

Each function returns a matplotlib Figure (Agg backend); write it with
``soie._io.write_figure`` (atomic). Rendering is kept apart from the computations.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from soie._io import pyplot
from soie.beyond.adapt import AdaptationResult
from soie.beyond.schedule import Schedule
from soie.equilibrium import FixedPointMap
from soie.model import DEG_PER_RAD

__all__ = ["adaptation_figure", "fixed_point_map_figure", "schedule_figure"]


def _edges(c: NDArray[np.float64]) -> NDArray[np.float64]:
    if c.size == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    mid = 0.5 * (c[1:] + c[:-1])
    return np.concatenate([[c[0] - (mid[0] - c[0])], mid, [c[-1] + (c[-1] - mid[-1])]])


def fixed_point_map_figure(fm: FixedPointMap) -> Any:
    """Two-agent fixed-point stiffness beside the one-agent optimum, own x partner biases.

    Conditions where the iteration did not converge are marked with a cross.

    Parameters
    ----------
    fm : FixedPointMap
        From :func:`~soie.equilibrium.fixed_point_map`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10.0, 4.2), sharey=True)
    k2 = fm.lambda_self * DEG_PER_RAD
    k1 = fm.lambda_one_agent * DEG_PER_RAD
    vmax = float(max(np.max(k1), np.max(k2)))
    xe, ye = _edges(fm.partner_bias_deg), _edges(fm.own_bias_deg)
    for ax, k, title in (
        (axes[0], k2, "two-agent fixed point (own agent)"),
        (axes[1], k1, "one-agent SOIE (partner bias as haptic bias)"),
    ):
        mesh = ax.pcolormesh(xe, ye, k, cmap="viridis", vmin=0.0, vmax=vmax)
        ax.set_title(title, fontsize=10)
        if k.size <= 144:
            for i, a in enumerate(fm.own_bias_deg):
                for j, p in enumerate(fm.partner_bias_deg):
                    shade = "white" if k[i, j] < 0.6 * vmax else "black"
                    ax.text(
                        p, a, f"{k[i, j]:.1f}", ha="center", va="center", fontsize=6, color=shade
                    )
        ax.set_xlabel("partner bias (deg)")
    axes[0].set_ylabel("own sensing bias δν (deg)")
    bad = ~fm.converged
    if np.any(bad):
        P, A = np.meshgrid(fm.partner_bias_deg, fm.own_bias_deg)
        axes[0].plot(
            P[bad], A[bad], "x", color="C3", ms=9, mew=0.8, alpha=0.6, label="not converged"
        )
        axes[0].legend(loc="upper right", fontsize=8)
    fig.colorbar(mesh, ax=axes, label="stiffness (Nm/rad)")
    fig.suptitle(
        f"SOIE stiffness, bias sides: {fm.dyad.bias_sides}, haptic std "
        f"{fm.dyad.haptic_std_deg:g} deg",
        fontsize=10,
    )
    return fig


def schedule_figure(s: Schedule) -> Any:
    """lambda(t) against the constant optimum, and where the cost is saved.

    Parameters
    ----------
    s : Schedule
        From :func:`~soie.beyond.schedule.optimal_schedule`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    plt = pyplot()
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.0, 5.6), sharex=True)
    t = s.time_s
    ax1.plot(t, s.lambda_steps * DEG_PER_RAD, color="C0", label="time-varying λ(t)")
    ax1.plot(s.knots_s, s.lambda_ * DEG_PER_RAD, "o", color="C0", ms=3)
    ax1.axhline(s.lambda_constant * DEG_PER_RAD, color="C1", ls="--", label="constant optimum")
    ax1.set_ylabel("stiffness (Nm/rad)")
    ax1.set_xscale("symlog", linthresh=0.1)
    ax1.legend(fontsize=8)
    pct = 100 * s.reduction / s.cost_constant if s.cost_constant else 0.0
    ax1.set_title(
        f"Jbar constant {s.cost_constant:.5g} → time-varying {s.cost_time_varying:.5g} "
        f"(−{pct:.2g} %{'' if s.improved else ', constant returned'}), "
        f"initial error {s.initial_error_deg:g} deg",
        fontsize=9,
    )
    saved_err = np.cumsum(s.error_constant - s.error_time_varying)
    saved_eff = np.cumsum(s.effort_constant - s.effort_time_varying)
    ax2.plot(t, saved_err, label="error saved (cumulative)")
    ax2.plot(t, saved_eff, label="effort saved (cumulative)")
    ax2.plot(t, saved_err + saved_eff, color="k", lw=1, label="total")
    ax2.axhline(0.0, color="0.6", lw=0.8)
    ax2.set_xlabel("time (s, log beyond 0.1 s)")
    ax2.set_ylabel("constant − time-varying")
    ax2.legend(fontsize=8)
    return fig


def adaptation_figure(r: AdaptationResult) -> Any:
    """Adapted lambda over a trial against the offline optimum, and the bias estimates.

    Parameters
    ----------
    r : AdaptationResult
        From :func:`~soie.beyond.adapt.simulate_adaptation`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    plt = pyplot()
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.0, 5.6), sharex=True)
    t = r.time_s
    k_off = r.lambda_offline * DEG_PER_RAD
    ax1.fill_between(t, 0.9 * k_off, 1.1 * k_off, color="C1", alpha=0.2, label="offline ± 10 %")
    ax1.plot(t, k_off, color="C1", ls="--", label="offline SOIE (condition known)")
    ax1.plot(t, r.lambda_adaptive * DEG_PER_RAD, color="C0", label="adaptive")
    for ts, name in ((r.settling_s, "settled"), (r.settling_after_change_s, "settled again")):
        if ts is not None and ts == ts:
            t_abs = ts + (r.change_s if name == "settled again" and r.change_s else 0.0)
            ax1.axvline(t_abs, color="0.5", lw=0.8, ls=":")
    ax1.set_ylabel("stiffness (Nm/rad)")
    ax1.legend(fontsize=8)
    ax1.set_title(f"online adaptation (reference: {r.reference}, seed {r.seed})", fontsize=9)
    ax2.plot(t, r.own_bias_true_deg, color="C2", ls="--", label="own bias (true)")
    ax2.plot(t, r.own_bias_estimate_deg, color="C2", label="own bias (estimate)")
    ax2.plot(t, r.partner_bias_true_deg, color="C3", ls="--", label="partner bias (true)")
    ax2.plot(t, r.partner_bias_estimate_deg, color="C3", label="partner bias (estimate)")
    ax2.set_xlabel("time (s)")
    ax2.set_ylabel("bias (deg)")
    ax2.legend(fontsize=8, ncol=2)
    return fig
