"""The claims matrix: every claim of the paper against every model reading.

Drawn from the claims table of :func:`soie.report.claims.run_claims` (or its saved
``claims.csv``), so a run can be re-plotted without measuring again.
"""

from __future__ import annotations

import math
from typing import Any

import pandas as pd

from soie._io import pyplot

__all__ = ["COLOURS", "cell_label", "matrix_figure"]

#: Colour of each verdict's cells (the mark, :func:`soie.claims.verdict_mark`, tells them
#: apart without colour).
COLOURS: dict[str, str] = {
    "held": "#4caf50",
    "failed": "#e57373",
    "unresolved": "#ffd54f",
    "by_design": "#90caf9",
    "not_testable": "#ce93d8",
    "not_modelled": "#d0d0d0",
}


def cell_label(kind: str, measured: float, contrast: float = math.nan, se: float = math.nan) -> str:
    """The text of one cell: the number the verdict rests on, and the contrast ± SE.

    Parameters
    ----------
    kind : str
        The criterion's kind (``"sign"``, ``"value"``, ``"ordering"``, ``"lowest"``,
        ``"p-bound"``).
    measured : float
        The verdict's number, in the unit of the claim's measured keys: the value, the
        smallest gap of an order, or the p value.
    contrast, se : float
        The contrast in the claim's direction and its SE, in the same unit as ``measured``
        (left out when NaN).

    Returns
    -------
    str
        ``"0.141"``, ``"gap 0.116"``, ``"p 0.002"`` (``"nan"`` when not finite), then
        ``" (0.12 ± 0.03)"``.
    """
    if not math.isfinite(measured):
        text = "nan"
    else:
        text = f"{measured:.4g}"
        if kind in ("ordering", "lowest"):
            text = f"gap {text}"
        elif kind == "p-bound":
            text = f"p {text}"
    if math.isfinite(contrast) and math.isfinite(se) and kind != "p-bound":
        text += f" ({contrast:.3g} ± {se:.2g})"
    return text


def matrix_figure(table: pd.DataFrame, *, title: str | None = None) -> Any:
    """Claims (rows) x readings (columns), each cell marked and coloured by its verdict.

    Each cell shows the verdict's mark, :func:`cell_label` of its numbers, and a ``*``
    where the verdict is not robust; a legend names the six verdicts. The
    reading-independent claims have one column of their own.

    Parameters
    ----------
    table : pandas.DataFrame
        The claims table (columns ``claim``, ``title``, ``reading``, ``verdict``,
        ``measured``, ``contrast``, ``contrast_se``, ``robust``, ``kind``).
    title : str, optional
        Figure title (default: the robust held counts per reading).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.patches import Patch, Rectangle

    from soie.claims import INDEPENDENT, VERDICTS, summarise, verdict_mark, verdict_word

    plt = pyplot()
    readings = list(dict.fromkeys(table["reading"]))
    rows = list(dict.fromkeys(table["claim"]))
    titles = dict(zip(table["claim"], table["title"], strict=False))
    cells = {(str(r["claim"]), str(r["reading"])): r for r in table.to_dict(orient="records")}
    n_r, n_c = len(rows), len(readings)
    fig, ax = plt.subplots(figsize=(5.0 + 2.0 * n_c, 1.6 + 0.24 * n_r))
    for i, claim in enumerate(rows):
        for j, reading in enumerate(readings):
            cell = cells.get((claim, reading))
            if cell is None:
                continue
            word = str(cell["verdict"])
            ax.add_patch(Rectangle((j, i), 1, 1, facecolor=COLOURS[word], edgecolor="white"))
            if word == "not_modelled":
                label = "not modelled"
            else:
                label = cell_label(
                    str(cell["kind"]),
                    float(cell["measured"]),
                    float(cell.get("contrast", math.nan)),
                    float(cell.get("contrast_se", math.nan)),
                )
            star = "" if bool(cell.get("robust", True)) else " *"
            ax.text(
                j + 0.5,
                i + 0.5,
                f"{verdict_mark(word)} {label}{star}",
                ha="center",
                va="center",
                fontsize=6,
            )
    ax.set_xlim(0, n_c)
    ax.set_ylim(n_r, 0)
    names = ["reading-independent" if r == INDEPENDENT else r for r in readings]
    ax.set_xticks([j + 0.5 for j in range(n_c)], names)
    ax.xaxis.tick_top()
    ax.set_yticks([i + 0.5 for i in range(n_r)], [str(titles[c]) for c in rows], fontsize=7)
    ax.tick_params(length=0)
    for side in ax.spines.values():
        side.set_visible(False)
    handles = [
        Patch(facecolor=COLOURS[v], label=f"{verdict_mark(v)} {verdict_word(v)}") for v in VERDICTS
    ]
    handles.append(Patch(facecolor="white", edgecolor="grey", label="* not robust"))
    ax.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.01),
        ncol=4,
        fontsize=7,
        frameon=False,
    )
    if title is None:
        summary = summarise(table.to_dict(orient="records"))
        parts = [
            f"{'independent' if r == INDEPENDENT else r} {c['held']}" for r, c in summary.items()
        ]
        title = "robust held claims (contrast ± SE in brackets): " + ", ".join(parts)
    ax.set_title(title, fontsize=9, pad=18)
    fig.tight_layout()
    return fig
