"""The claims matrix: every claim of the paper against every model reading.

Drawn from the claims table of :func:`soie.report.claims.run_claims` (or its saved
``claims.csv``), so a run can be re-plotted without measuring again.
"""

from __future__ import annotations

import math
from typing import Any

import pandas as pd

from soie._io import pyplot

__all__ = ["cell_label", "matrix_figure"]

_HOLDS = "#4caf50"
_FAILS = "#e57373"
_NONE = "#d0d0d0"
_VARIANT_LABEL = {"hand": "hand", "no_hand": "no hand"}


def cell_label(kind: str, measured: float) -> str:
    """The text of one cell: the number the verdict rests on.

    Parameters
    ----------
    kind : str
        The criterion's kind (``"sign"``, ``"value"``, ``"ordering"``, ``"lowest"``,
        ``"p-bound"``).
    measured : float
        The verdict's number: the value, the smallest gap of an order, or the p value.

    Returns
    -------
    str
        ``"0.141"``, ``"gap 0.116"``, ``"p 0.002"`` (``"nan"`` when not finite).
    """
    if not math.isfinite(measured):
        return "nan"
    text = f"{measured:.4g}"
    if kind in ("ordering", "lowest"):
        return f"gap {text}"
    if kind == "p-bound":
        return f"p {text}"
    return text


def matrix_figure(table: pd.DataFrame, *, title: str | None = None) -> Any:
    """Claims (rows) x readings (columns), each cell coloured holds / fails.

    A robot-robot claim has one row per variant (``[hand]``, ``[no hand]``). Each cell
    shows :func:`cell_label` of its measured value; green holds, red fails, grey where the
    reading does not model the experiment.

    Parameters
    ----------
    table : pandas.DataFrame
        The claims table (columns ``claim``, ``title``, ``reading``, ``variant``,
        ``measured``, ``kind``, ``holds``).
    title : str, optional
        Figure title (default: the held counts per reading).

    Returns
    -------
    matplotlib.figure.Figure
    """
    plt = pyplot()
    from matplotlib.patches import Rectangle

    readings = list(dict.fromkeys(table["reading"]))
    rows = list(dict.fromkeys(zip(table["claim"], table["variant"], strict=True)))
    titles = dict(zip(table["claim"], table["title"], strict=False))
    cells = {
        (str(r["claim"]), str(r["variant"]), str(r["reading"])): r
        for r in table.to_dict(orient="records")
    }
    n_r, n_c = len(rows), len(readings)
    fig, ax = plt.subplots(figsize=(4.8 + 1.5 * n_c, 0.9 + 0.24 * n_r))
    for i, (claim, variant) in enumerate(rows):
        for j, reading in enumerate(readings):
            cell = cells.get((claim, variant, reading))
            if cell is None:
                continue
            holds = cell["holds"]
            colour = _NONE if holds is None else _HOLDS if bool(holds) else _FAILS
            ax.add_patch(Rectangle((j, i), 1, 1, facecolor=colour, edgecolor="white"))
            label = (
                "not modelled"
                if holds is None
                else cell_label(str(cell["kind"]), float(cell["measured"]))
            )
            ax.text(j + 0.5, i + 0.5, label, ha="center", va="center", fontsize=7)
    ax.set_xlim(0, n_c)
    ax.set_ylim(n_r, 0)
    ax.set_xticks([j + 0.5 for j in range(n_c)], readings)
    ax.xaxis.tick_top()
    labels = [f"{titles[c]} [{_VARIANT_LABEL.get(v, v)}]" if v else str(titles[c]) for c, v in rows]
    ax.set_yticks([i + 0.5 for i in range(n_r)], labels, fontsize=7)
    ax.tick_params(length=0)
    for side in ax.spines.values():
        side.set_visible(False)
    if title is None:
        parts = []
        for r, g in table.groupby("reading", sort=False):
            judged = [bool(h) for h in g["holds"] if h is not None]
            parts.append(f"{r} {sum(judged)}/{len(judged)}")
        title = "claims held / judged: " + ", ".join(parts)
    ax.set_title(title, fontsize=9, pad=18)
    fig.tight_layout()
    return fig
