"""``soie explain``'s figure: the profiles of the free settings and the ratio sweeps.

Drawn from one reading's entry of ``explain.json``
(:meth:`soie.report.explain.ExplainResult.to_json`, ``["details"][reading]``), so a run can
be re-plotted without fitting again.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from soie._io import pyplot

__all__ = ["explain_figure"]


def explain_figure(detail: Mapping[str, Any], reading: str) -> Any:
    """Profiles (top row) and the SN/SS, NN/NS sweeps (bottom row) of one reading.

    Parameters
    ----------
    detail : mapping
        One reading's details: ``fit`` (with ``profiles``, ``fitted``, ``units``) and
        ``impossibility`` (with ``sweeps``).
    reading : str
        The reading, for the title.

    Returns
    -------
    matplotlib.figure.Figure
        Top: the objective (mean squared relative residual, log scale) over each free
        setting's box, the others re-fitted, the fit marked. Bottom: SN/SS and NN/NS over
        each setting's box (x as a fraction of the box in log coordinates), the printed
        ratios dashed.
    """
    plt = pyplot()
    profiles = detail["fit"]["profiles"]
    sweeps = detail["impossibility"]["sweeps"]
    names = list(profiles) or list(detail["fit"]["free"])
    ncol = max(len(names), 2)
    fig, axes = plt.subplots(2, ncol, figsize=(3.4 * ncol, 6.2), squeeze=False)
    for ax, name in zip(axes[0], names, strict=False):
        p = profiles.get(name)
        if not p:
            ax.set_axis_off()
            continue
        floor = 1e-12
        ax.plot(p["grid"], [max(v, floor) for v in p["objective"]], "o-", ms=3)
        ax.axvline(detail["fit"]["fitted"][name], color="k", lw=0.8, ls=":")
        ax.set_xscale("log")
        ax.set_yscale("log")
        unit = detail["fit"]["units"].get(name, "")
        ax.set_xlabel(f"{name}" + (f" ({unit})" if unit else ""))
        ax.set_ylabel("objective")
        ax.set_title("profile" if p["reoptimised"] else "slice", fontsize=9)
    for ax in axes[0][len(names) :]:
        ax.set_axis_off()
    printed = sweeps["printed"]
    for ax, ratio in zip(axes[1][:2], ("SN/SS", "NN/NS"), strict=True):
        for name, s in sweeps.items():
            if name == "printed":
                continue
            g = s["grid"]
            lo, hi = math.log(g[0]), math.log(g[-1])
            x = [(math.log(v) - lo) / (hi - lo) for v in g]
            ax.plot(x, s[ratio], lw=1, label=name)
        ax.axhline(printed[ratio], color="k", ls="--", lw=1, label="printed")
        ax.set_ylim(0.0, 2.5 * printed[ratio])
        ax.set_xlabel("position in the box (log)")
        ax.set_ylabel(ratio)
    axes[1][0].legend(fontsize=6, ncol=2)
    for ax in axes[1][2:]:
        ax.set_axis_off()
    fig.suptitle(
        f"soie explain, reading {reading}: fitted-paper (settings chosen to match four "
        "printed numbers)",
        fontsize=10,
    )
    fig.tight_layout()
    return fig
