"""The report's first screen: a verdict per reading, the claims matrix, the figures' thumbnails.

Everything here is computed from what the run produced: the verdict paragraphs count the
claims table's verdicts (:mod:`soie.claims` made them; nothing here judges), and each
thumbnail's caption quotes the paper's printed values beside soie's from its section's
comparisons.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["Summary", "Thumbnail", "reading_verdicts", "summary_of"]

#: The verdicts in the order a paragraph names them, and their words.
_WORDS: dict[str, str] = {
    "held": "held",
    "failed": "failed",
    "unresolved": "unresolved (the measurement cannot tell)",
    "by_design": "follow from the design",
    "not_testable": "not testable with this design",
    "not_modelled": "not modelled",
}
#: A claims table written before the six verdicts has only ``holds``.
_FROM_HOLDS = {True: "held", False: "failed", None: "not_modelled"}

#: The experiments in the order of the paper, with their names in a sentence.
_EXPERIMENTS: dict[str, str] = {
    "map": "the impedance map",
    "robot_robot": "robot-robot",
    "human_human": "human-human (closed form)",
    "human_human_dyad": "human-human (time domain)",
    "human_robot": "human-robot",
}


@dataclass(frozen=True)
class Thumbnail:
    """A figure of a part, shrunk, linking to its section.

    Attributes
    ----------
    label : str
        "Fig. 2", …
    figure : Path
        The PNG.
    anchor : str
        The ``id`` of the part's section.
    caption : str
        The paper's printed values beside soie's (plain text).
    """

    label: str
    figure: Path
    anchor: str
    caption: str


@dataclass(frozen=True)
class Summary:
    """What the report shows before its sections.

    Attributes
    ----------
    verdicts : dict
        Reading -> its one-paragraph verdict (plain text).
    matrix : Path or None
        The claims matrix figure, when the claims part ran.
    thumbnails : list of Thumbnail
    """

    verdicts: dict[str, str] = field(default_factory=dict)
    matrix: Path | None = None
    thumbnails: list[Thumbnail] = field(default_factory=list)


def _verdict(row: Mapping[str, Any]) -> str:
    """A row's verdict, a held claim that is not robust counted apart (as summarise does)."""
    v = row.get("verdict")
    if not (isinstance(v, str) and v in _WORDS):
        holds = row.get("holds")
        v = _FROM_HOLDS[None if holds is None or holds != holds else bool(holds)]
    robust = row.get("robust", True)
    if v == "held" and robust is not None and robust == robust and not bool(robust):
        return "held_not_robust"
    return v


def reading_verdicts(rows: Sequence[Mapping[str, Any]]) -> dict[str, str]:
    """One paragraph per reading, counted from the claims table.

    The counts are :func:`soie.claims.summarise`'s: each claim once per reading, held only
    when robust (a held claim whose verdict depends on a modelling choice is counted
    apart); the reading-independent claims have their own entry.

    Parameters
    ----------
    rows : sequence of mapping
        The claims table's records (the ``table`` of :func:`soie.report.claims.run_claims`):
        ``claim``, ``reading``, ``experiment``, ``verdict`` and ``robust`` (or, in an
        older table, ``holds``).

    Returns
    -------
    dict
        Reading (``"any"`` for the reading-independent claims) -> paragraph, in the
        table's order of readings.
    """
    from soie.claims import summarise

    counts = summarise(rows)
    out: dict[str, str] = {}
    for reading, c in counts.items():
        parts = [f"{c[v]} {w}" for v, w in _WORDS.items() if c.get(v)]
        if c.get("held_not_robust"):
            parts.insert(1, f"{c['held_not_robust']} held but not robust")
        text = f"{', '.join(parts)} (of {c['claims']} claims)."
        per_exp = []
        mine = [r for r in rows if str(r.get("reading")) == reading]
        for exp, name in _EXPERIMENTS.items():
            e = [_verdict(r) for r in mine if r.get("experiment") == exp]
            held = sum(v == "held" for v in e)
            decided = sum(v in ("held", "held_not_robust", "failed") for v in e)
            if decided:
                per_exp.append(f"{name} {held} of {decided}")
        if per_exp:
            text += f" Robust held of those decided, by experiment: {'; '.join(per_exp)}."
        out[reading] = text
    return out


_NUMBER = re.compile(r"\d")


def _caption(comparisons: Sequence[Any], n: int = 3) -> str:
    """The first ``n`` comparisons whose paper value is a printed number (not a p bound)."""
    picked = [
        c
        for c in comparisons
        if _NUMBER.search(str(c.paper)) and str(c.soie) and not str(c.paper).startswith("p")
    ][:n]
    return "; ".join(f"{c.quantity}: paper {c.paper}, soie {c.soie}" for c in picked)


#: Part name -> the paper figure its first figure stands for.
_FIGURES = {"robot_robot": "Fig. 2", "human_human": "Fig. 3", "human_robot": "Fig. 4"}


def summary_of(
    sections: Mapping[str, Any], claims_rows: Sequence[Mapping[str, Any]] | None
) -> Summary:
    """The report's summary from its parts.

    Parameters
    ----------
    sections : mapping
        Part name -> :class:`soie.report.html.ReportSection`, as the run made them.
    claims_rows : sequence of mapping or None
        The claims table's records, when the claims part ran.

    Returns
    -------
    Summary
    """
    thumbs = [
        Thumbnail(label, Path(s.figures[0]), f"part-{name}", _caption(s.comparisons))
        for name, label in _FIGURES.items()
        if (s := sections.get(name)) is not None and s.figures
    ]
    matrix = None
    claims = sections.get("claims")
    if claims is not None and claims.figures:
        matrix = Path(claims.figures[0])
    return Summary(
        verdicts=reading_verdicts(claims_rows) if claims_rows else {},
        matrix=matrix,
        thumbnails=thumbs,
    )
