"""Fig. 3: human-human interaction, SOIE's tracking error and cocontraction against data.

Drawn from the tables of a :class:`~soie.experiments.human_human.HumanHumanResult` (the
validated data, the prediction at the fitted hyper-parameters and the one at Table I's), so
a saved run (``fit_prediction.csv``, ``prediction.csv`` and the data CSV) can be re-plotted
without fitting again. :meth:`~soie.experiments.human_human.HumanHumanResult.save` writes it
as ``fig3_synthetic.png`` (or ``fig3.png`` for data not labelled synthetic).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from soie._io import pyplot
from soie.experiments.human_data import CONDITIONS

__all__ = ["figure", "profile_figure", "result_figure"]


def figure(
    data: pd.DataFrame,
    fitted: pd.DataFrame,
    prediction: pd.DataFrame,
    *,
    synthetic: bool = False,
    fit_label: str = "SOIE, fitted",
) -> Any:
    """Fig. 3: tracking error (A) and cocontraction (B) per condition, model vs data.

    Parameters
    ----------
    data : pandas.DataFrame
        A validated data table (:func:`soie.fit.human_data.validate_human_data`):
        per condition the mean and sd of the cocontraction (Nm) and of the error (deg),
        drawn as bars of mean ± sd.
    fitted : pandas.DataFrame
        :func:`soie.experiments.human_human.predict_human_human` at the fitted
        hyper-parameters (``cocontraction_Nm``, ``error_deg`` per condition), drawn as crosses.
    prediction : pandas.DataFrame
        The same at Table I's hyper-parameters, drawn as circles.
    synthetic : bool
        Label the data (and the title) as synthetic.
    fit_label : str
        Legend of the crosses (say whether they are the swarm's or the polished fit).

    Returns
    -------
    matplotlib.figure.Figure
        Two panels side by side, the conditions of ``data`` in the order SN, SS, NS, NN.
    """
    plt = pyplot()
    data = data.set_index("condition")
    fitted = fitted.set_index("condition")
    pred = prediction.set_index("condition")
    conds = [c for c in CONDITIONS if c in data.index]
    x = np.arange(len(conds))
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    label = "SYNTHETIC data (made by the model)" if synthetic else "data"
    for ax, (mean, sd, model, unit, title) in zip(
        axes,
        (
            ("error_mean_deg", "error_sd_deg", "error_deg", "deg", "A  tracking error"),
            (
                "cocontraction_mean_Nm",
                "cocontraction_sd_Nm",
                "cocontraction_Nm",
                "Nm",
                "B  cocontraction",
            ),
        ),
        strict=True,
    ):
        ax.errorbar(
            x,
            data.loc[conds, mean],
            yerr=data.loc[conds, sd],
            fmt="none",
            ecolor="0.4",
            elinewidth=6,
            alpha=0.5,
            label=f"{label}: mean ± sd",
        )
        ax.plot(x, fitted.loc[conds, model], "x", color="C3", ms=9, mew=2, label=fit_label)
        ax.plot(
            x,
            pred.loc[conds, model],
            "o",
            mfc="none",
            color="C0",
            ms=7,
            label="SOIE, Table I hyper-parameters",
        )
        ax.set_xticks(x, conds)
        ax.set_xlabel("condition (self-partner)")
        ax.set_ylabel(f"{model.split('_')[0]} ({unit})")
        ax.set_title(title, loc="left")
    axes[1].legend(fontsize=7, loc="best")
    suffix = " — fitted to SYNTHETIC data" if synthetic else ""
    fig.suptitle(f"Human-human interaction (Fig. 3){suffix}", fontsize=10)
    fig.tight_layout()
    return fig


def result_figure(result: Any) -> Any:
    """Fig. 3 of a :class:`~soie.experiments.human_human.HumanHumanResult`.

    Parameters
    ----------
    result : HumanHumanResult
        A human-human run (its data, fitted prediction and prediction).

    Returns
    -------
    matplotlib.figure.Figure
        :func:`figure` of the result's tables, to pass to its ``save(..., figure=)``.
    """
    po = result.fit.polished
    how = "swarm + least-squares polish" if po.improved else "swarm alone"
    return figure(
        result.fit.data,
        result.fit.prediction,
        result.prediction,
        synthetic=result.synthetic,
        fit_label=f"SOIE, fitted ({how})",
    )


def profile_figure(identifiability: dict[str, Any]) -> Any:
    """The objective's profiles over R and kappa (``identifiability["profiles"]``).

    Parameters
    ----------
    identifiability : dict
        The ``identifiability`` of a fit's summary
        (:func:`soie.fit.identifiability.report`).

    Returns
    -------
    matplotlib.figure.Figure
        One panel per profiled parameter: the objective (dimensionless, log scale) over the
        parameter (log scale), the fit marked; titled profile (others re-optimised) or
        slice (others held).
    """
    plt = pyplot()
    profiles = identifiability.get("profiles", {})
    n = max(len(profiles), 1)
    fig, axes = plt.subplots(1, n, figsize=(4.5 * n, 3.4), squeeze=False)
    for ax, (name, pr) in zip(axes[0], profiles.items(), strict=False):
        obj = np.maximum(np.asarray(pr["objective"], dtype=float), 1e-16)  # log axis
        ax.loglog(pr["grid"], obj, "o-", ms=3, color="C0")
        ax.axvline(pr["fit"], color="C3", lw=1, label=f"fit {pr['fit']:.4g}")
        held = ", ".join(f"{k} = {v:.3g}" for k, v in pr["held"].items())
        how = (
            f"{', '.join(pr['reoptimised'])} re-optimised"
            if pr["reoptimised"]
            else "others held at the fit"
        )
        ax.set_title(f"{pr['kind']}: {held} held;\n{how}", fontsize=7, loc="left")
        ax.set_xlabel(name)
        ax.set_ylabel("objective (mean squared scaled residual)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig
