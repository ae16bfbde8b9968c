"""One self-contained HTML page: every figure embedded, paper and soie side by side.

The page has no external resources (images are base64 data URIs, the style is inline),
so it can be mailed or archived as one file. A small inline script counts the images
that decoded and writes the count into ``<body data-images-loaded>`` and the title, which
is what the headless-browser test reads.
"""

from __future__ import annotations

import base64
import html
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from soie.report.summary import Summary

__all__ = ["Comparison", "ReportSection", "render_report"]


@dataclass(frozen=True)
class Comparison:
    """One result: the paper's value and soie's, with a note (the evaluator's verdict).

    Attributes
    ----------
    quantity : str
        What is compared, with its unit.
    paper : str
        The paper's value as printed (text, so "p < 0.001" or "SN > SS > NN > NS" fit).
    soie : str
        soie's value.
    note : str
        For a claim, :func:`soie.claims.verdict_word` of its evaluation; else a remark.
    """

    quantity: str
    paper: str
    soie: str
    note: str = ""


@dataclass(frozen=True)
class ReportSection:
    """A part of the report (the map, one experiment).

    Attributes
    ----------
    title : str
        Heading of the part.
    comparisons : sequence of Comparison
        The paper-versus-soie results of the part.
    figures : sequence of Path
        PNG files to embed, in order.
    params : dict
        The parameters used (printed as a table).
    seconds : float
        How long the part took, s.
    text : str
        A paragraph of explanation (plain text; escaped).
    anchor : str
        The ``id`` of the section's heading (the summary's links point at it).
    """

    title: str
    comparisons: Sequence[Comparison] = ()
    figures: Sequence[Path] = ()
    params: dict[str, Any] = field(default_factory=dict)
    seconds: float = math.nan
    text: str = ""
    anchor: str = ""


_STYLE = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;max-width:1340px;
margin:.6em auto;padding:0 1em;color:#222;line-height:1.45}
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;margin:.8em 0;font-size:.92em}
th,td{border:1px solid #ddd;padding:.3em .6em;text-align:left;vertical-align:top}
th{background:#f3f3f3}td.num{font-variant-numeric:tabular-nums}
figure{display:inline-block;margin:.5em;max-width:100%}figure img{max-width:520px;width:100%}
figcaption{font-size:.8em;color:#555}.meta{color:#555;font-size:.9em}
h1.top{font-size:1.35em;margin:.2em 0 .3em}
.summary{display:grid;grid-template-columns:minmax(0,1fr) minmax(0,1.15fr);gap:1em;
align-items:start}
.verdicts p{font-size:.86em;margin:.25em 0 .5em}.verdicts h2{margin-top:0;font-size:1.1em}
#summary-figure{margin:0;display:block}#summary-figure img{max-width:100%;max-height:520px;
width:auto}
.thumbs{display:flex;gap:.8em;margin-top:.4em}.thumbs a{flex:1;text-decoration:none;color:#222;
border:1px solid #ddd;padding:.3em;font-size:.75em}.thumbs img{height:130px;max-width:100%;
display:block;margin:0 auto .2em;object-fit:contain}
nav.toc{font-size:.82em}nav.toc a{margin-right:.8em}
"""

_SCRIPT = """
<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
  document.body.setAttribute('data-images-loaded', ok + '/' + imgs.length);
  document.title = document.title + ' [images ' + ok + '/' + imgs.length + ']';
  var fig = document.getElementById('summary-figure');
  if (fig) {
    var r = fig.getBoundingClientRect();
    document.body.setAttribute('data-summary-figure',
      [r.left, r.top, r.width, r.height].map(Math.round).join(','));
  }
});
</script>
"""


def _src(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(Path(path).read_bytes()).decode("ascii")


def _img(path: Path) -> str:
    name = html.escape(Path(path).name)
    return f'<figure><img alt="{name}" src="{_src(path)}"><figcaption>{name}</figcaption></figure>'


#: How the summary names a reading key (the claims' reading-independent rows are "any").
_READING_NAMES = {"any": "reading-independent"}


def _summary(summary: Summary, sections: Sequence[ReportSection]) -> list[str]:
    """The first screen: verdicts, contents and the claims matrix, then the thumbnails."""
    left = ["<div class='verdicts'><h2>The paper's claims, per reading</h2>"]
    if summary.verdicts:
        left += [
            f"<p><b>{html.escape(_READING_NAMES.get(r, r))}</b>: {html.escape(t)}</p>"
            for r, t in summary.verdicts.items()
        ]
    else:
        left.append("<p>The claims part did not run: no verdicts to count.</p>")
    links = "".join(
        f"<a href='#{html.escape(s.anchor)}'>{html.escape(s.title)}</a>"
        for s in sections
        if s.anchor
    )
    left.append(f"<nav class='toc'><b>Contents</b>: {links}<a href='#run'>this run</a></nav>")
    left.append("</div>")
    right = []
    if summary.matrix is not None:
        right = [
            "<figure id='summary-figure'>",
            f"<img alt='claims matrix' src='{_src(summary.matrix)}'>",
            "<figcaption>claims_matrix.png: every claim under every reading</figcaption>",
            "</figure>",
        ]
    out = ["<div class='summary' id='summary'>", *left, *right, "</div>"]
    if summary.thumbnails:
        out.append("<div class='thumbs'>")
        for t in summary.thumbnails:
            out.append(
                f"<a href='#{html.escape(t.anchor)}'><img alt='{html.escape(t.label)}' "
                f"src='{_src(t.figure)}'><b>{html.escape(t.label)}</b> "
                f"{html.escape(t.caption)}</a>"
            )
        out.append("</div>")
    return out


def _table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>" for row in rows
    )
    return f"<table><tr>{head}</tr>{body}</table>"


def render_report(
    sections: Sequence[ReportSection],
    *,
    title: str,
    meta: dict[str, Any],
    summary: Summary | None = None,
) -> str:
    """The HTML page for ``sections``: the summary first, ``meta`` (seed, versions, times) last.

    Parameters
    ----------
    sections : sequence of ReportSection
        The parts of the report, in order; their comparisons are also gathered into
        the summary table.
    title : str
        Title and top heading of the page.
    meta : dict
        Run information, printed as a key-value table at the end.
    summary : Summary, optional
        The first screen (:func:`soie.report.summary.summary_of`): a verdict per reading,
        the claims matrix and the figures' thumbnails; without it the page opens with the
        side-by-side table.

    Returns
    -------
    str
        The self-contained HTML page (figures embedded as base64 PNG).
    """
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head><body>",
        f"<h1 class='top'>{html.escape(title)}</h1>",
        *(_summary(summary, sections) if summary is not None else []),
        "<h2 id='side-by-side'>Summary: paper and soie side by side</h2>",
        _table(
            ["part", "quantity", "paper", "soie", "note"],
            [
                (s.title, c.quantity, c.paper, c.soie, c.note)
                for s in sections
                for c in s.comparisons
            ],
        ),
    ]
    for s in sections:
        anchor = f" id='{html.escape(s.anchor)}'" if s.anchor else ""
        parts.append(f"<h2{anchor}>{html.escape(s.title)}</h2>")
        took = "" if math.isnan(s.seconds) else f"took {s.seconds:.2f} s"
        parts.append(f"<p class='meta'>{took}</p>")
        if s.text:
            parts.append(f"<p>{html.escape(s.text)}</p>")
        if s.comparisons:
            parts.append(
                _table(
                    ["quantity", "paper", "soie", "note"],
                    [(c.quantity, c.paper, c.soie, c.note) for c in s.comparisons],
                )
            )
        parts.extend(_img(f) for f in s.figures)
        if s.params:
            parts.append("<details><summary>parameters</summary>")
            parts.append(_table(["parameter", "value"], list(s.params.items())))
            parts.append("</details>")
    parts.append("<h2 id='run'>This run</h2>")
    parts.append(_table(["", ""], [(k, v) for k, v in meta.items()]))
    parts.append(_SCRIPT)
    parts.append("</body></html>")
    return "\n".join(parts)
