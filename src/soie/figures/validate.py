"""Figures of the model-plant check (``soie validate``).

Drawn from the tables of a :class:`~soie.experiments.validate.ValidateResult` (``table`` and
``regrets``), so a run can be re-plotted from its saved ``validate.parquet`` and
``regret.parquet``. :func:`figures` gives them all.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from soie._errors import InputError
from soie._io import pyplot
from soie.experiments.validate import ValidateResult
from soie.experiments.validate_models import MODELS

__all__ = ["figures", "predicted_vs_measured", "regret_map"]

#: One colour per model.
COLOURS: dict[str, str] = {
    "paper": "tab:red",
    "plant": "tab:orange",
    "dyad": "tab:blue",
    "sampled": "tab:green",
    "dyad_1khz": "tab:olive",
}

_QUANTITIES = {
    "mean_error": ("mean_error_deg", "mean error e = q - q*, deg", False),
    "cost": ("cost", "SOIE cost Jbar on the 100 Hz samples", True),
    "variance": ("variance_deg2", "error variance, deg^2", True),
}


def figures(result: ValidateResult) -> dict[str, Any]:
    """All the figures of a validate run, keyed by file stem.

    Parameters
    ----------
    result : ValidateResult
        A run of :func:`soie.experiments.validate.run_validate`.

    Returns
    -------
    dict of str to matplotlib.figure.Figure
        ``validate_mean_error``, ``validate_cost``, ``validate_variance``
        (:func:`predicted_vs_measured`) and ``regret_map_<reading>`` for every reading in
        the regrets (:func:`regret_map`).
    """
    out = {
        f"validate_{q}": predicted_vs_measured(result.table, q)
        for q in ("mean_error", "cost", "variance")
    }
    for r in pd.unique(result.regrets["reading"]):
        out[f"regret_map_{r}"] = regret_map(result.regrets, str(r))
    return out


def predicted_vs_measured(table: pd.DataFrame, quantity: str = "mean_error") -> Any:
    """Each model's prediction against the plant's measurement, one colour per model.

    Parameters
    ----------
    table : pandas.DataFrame
        The ``table`` of a :class:`~soie.experiments.validate.ValidateResult`.
    quantity : {"mean_error", "cost", "variance"}
        Mean error (deg, linear axes) or the SOIE cost / the variance (log axes).

    Returns
    -------
    matplotlib.figure.Figure
        Scatter of every row (condition x controller x robot), identity line dashed.
    """
    if quantity not in _QUANTITIES:
        raise InputError(f"quantity must be one of {', '.join(_QUANTITIES)}, got {quantity!r}")
    col, label, log = _QUANTITIES[quantity]
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 5.0))
    x = table[f"measured_{col}"].to_numpy(float)
    lo, hi = np.inf, -np.inf
    for m in MODELS:
        y = table[f"{m}_{col}"].to_numpy(float)
        ok = np.isfinite(x) & np.isfinite(y) & ((x > 0) & (y > 0) if log else True)
        ax.scatter(x[ok], y[ok], s=9, alpha=0.6, color=COLOURS[m], label=m, linewidths=0)
        if ok.any():
            lo = min(lo, x[ok].min(), y[ok].min())
            hi = max(hi, x[ok].max(), y[ok].max())
    if np.isfinite(lo):
        ax.plot([lo, hi], [lo, hi], "k--", lw=0.8, label="prediction = plant")
    if log:
        ax.set_xscale("log")
        ax.set_yscale("log")
    ax.set_xlabel(f"plant (1 kHz, measured): {label}")
    ax.set_ylabel(f"model: {label}")
    ax.set_title(f"Predicted vs measured: {quantity.replace('_', ' ')}")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig


def regret_map(regrets: pd.DataFrame, reading: str) -> Any:
    """Robot 1's regret (Monte Carlo) of a reading over the 8 x 8 conditions.

    Parameters
    ----------
    regrets : pandas.DataFrame
        The ``regrets`` of a :class:`~soie.experiments.validate.ValidateResult`.
    reading : str
        One of its readings.

    Returns
    -------
    matplotlib.figure.Figure
        Heat map of ``regret_mc`` (percent) with robot 1's bias on the rows and robot 2's
        on the columns, each cell labelled.
    """
    g = regrets[regrets["reading"] == reading]
    if g.empty:
        raise InputError(f"no regrets of reading {reading!r} in the table")
    wide = g.pivot_table(index="bias_1_deg", columns="bias_2_deg", values="regret_mc")
    z = 100.0 * wide.to_numpy(float)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.8, 4.8))
    vmax = max(1.0, float(np.nanmax(np.abs(z)))) if np.isfinite(z).any() else 1.0
    im = ax.imshow(z, origin="lower", cmap="magma_r", vmin=min(0.0, float(np.nanmin(z))), vmax=vmax)
    for i in range(z.shape[0]):
        for j in range(z.shape[1]):
            ax.text(j, i, f"{z[i, j]:.0f}", ha="center", va="center", fontsize=7, color="0.3")
    ax.set_xticks(range(z.shape[1]), [f"{v:g}" for v in wide.columns])
    ax.set_yticks(range(z.shape[0]), [f"{v:g}" for v in wide.index])
    ax.set_xlabel("robot 2 bias, deg")
    ax.set_ylabel("robot 1 bias, deg")
    ax.set_title(f"Regret of robot 1 at lambda* of '{reading}', %")
    fig.colorbar(im, ax=ax, label="(J(lambda*) - J(best)) / J(lambda*), %")
    fig.tight_layout()
    return fig
