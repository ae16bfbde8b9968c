"""Sphinx configuration of the soie documentation.

Build: ``sphinx-build -W --keep-going -b html docs docs/_build/html``.

The results page is made at build time from ``soie reproduce`` output: set
``SOIE_RESULTS_MD`` to the ``results.md`` of a run to include that run, otherwise a quick
run (``reproduce(<tmp>, quick=True)``, a few seconds) is made here. Either way the text is
written to ``docs/_generated/results.md`` (and the run's figures beside it), which
``docs/results.md`` includes. The build is nitpicky: every cross-reference to a soie
object must resolve (``SOIE_DOCS_NITPICKY=0`` turns that off).
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from pathlib import Path

import soie

DOCS = Path(__file__).resolve().parent
GENERATED = DOCS / "_generated"

# -- Project -------------------------------------------------------------------------

project = "soie"
author = "the soie authors"
copyright = "the soie authors (BSD-3-Clause)"
release = soie.__version__
version = release

# -- General -------------------------------------------------------------------------

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
# _generated/ holds included fragments, not pages of their own.
exclude_patterns = ["_build", "_generated", "Thumbs.db", ".DS_Store"]
templates_path: list[str] = []

myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3

# -- API reference -------------------------------------------------------------------

autosummary_generate = False  # the API pages are written by hand in api/
autodoc_typehints = "none"  # numpydoc sections carry the types (with units and shapes)
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True}
numpydoc_show_class_members = False  # autodoc's :members: lists methods once
numpydoc_xref_param_type = False
# Citations stay as written: a function may cite the references of its module's docstring
# (soie.fit.pso does), which numpydoc's per-docstring renaming would break.
numpydoc_citation_re = r"(?!)"

# Cross-references to soie objects must resolve (nitpicky by default; SOIE_DOCS_NITPICKY=0
# or an empty value turns it off). External libraries (numpy, pandas, scipy, ...) have no
# inventory here (the build runs offline), so references to them are ignored.
nitpicky = os.environ.get("SOIE_DOCS_NITPICKY", "1") not in ("", "0")
nitpick_ignore_regex = [
    (r"py:.*", r"(numpy|np|scipy|pandas|pd|matplotlib|statsmodels|joblib|dask|pyarrow)\b.*"),
    (r"py:.*", r"(time|pathlib|sqlite3|typing|collections)\..*"),
]

# soie's docstrings are read as plain text first: shapes are written ``(*batch, n)`` and
# absolute values ``|x|``. In reStructuredText the first opens an emphasis and the second
# a substitution, so both are escaped outside literals before the page is parsed.
_STAR_SHAPE = re.compile(r"(?<=\()\*(?=[A-Za-z_.])")
_ABS_VALUE = re.compile(r"(?<![\\|\w`])\|(?=\S)([^|`\n]*?\S)\|(?![\w|`])")
_LITERAL = re.compile(r"(``.*?``|`[^`]*`_?)", re.S)


def _escape_plain_text(text: str) -> str:
    parts = _LITERAL.split(text)
    for i in range(0, len(parts), 2):  # even items lie outside literals and roles
        parts[i] = _ABS_VALUE.sub(r"\\|\1\\|", _STAR_SHAPE.sub(r"\\*", parts[i]))
    return "".join(parts)


def _escape_docstring(app, what, name, obj, options, lines):
    """Escape the plain-text idioms of every docstring, outside literals (Sphinx hook)."""
    prose: list[int] = []  # lines outside literal blocks (``::``) and doctests (``>>>``)
    in_block, block_indent, in_doctest = False, 0, False
    for i, line in enumerate(lines):
        indent = len(line) - len(line.lstrip())
        if in_block and (not line.strip() or indent > block_indent):
            continue
        in_doctest = line.lstrip().startswith(">>>") or (in_doctest and bool(line.strip()))
        if in_doctest:
            continue
        in_block = line.rstrip().endswith("::")
        block_indent = indent
        prose.append(i)
    # Runs of consecutive prose lines are escaped together: a literal may span lines.
    runs: list[list[int]] = []
    for i in prose:
        if runs and runs[-1][-1] == i - 1:
            runs[-1].append(i)
        else:
            runs.append([i])
    for run in runs:
        escaped = _escape_plain_text("\n".join(lines[i] for i in run)).split("\n")
        for i, line in zip(run, escaped, strict=True):
            lines[i] = line


def setup(app):
    # After numpydoc (priority 500) has turned the sections into reStructuredText.
    app.connect("autodoc-process-docstring", _escape_docstring, priority=600)


# -- HTML ----------------------------------------------------------------------------

html_theme = "alabaster"
html_title = f"soie {release}"
html_static_path: list[str] = []
html_theme_options = {
    "description": "SOIE impedance control for physical interaction",
    "page_width": "1100px",
    "sidebar_width": "240px",
}

# -- The results page ----------------------------------------------------------------


def _copy_figures(source_dir: Path, dest: Path) -> list[str]:
    """Copy the PNG figures of a reproduce folder; return their names, sorted."""
    dest.mkdir(parents=True, exist_ok=True)
    names = []
    for png in sorted(source_dir.glob("*/*.png")):
        name = f"{png.parent.name}-{png.name}"
        shutil.copyfile(png, dest / name)
        names.append(name)
    return names


def _figures_markdown(names: list[str]) -> str:
    if not names:
        return "The run that made this page left no figures.\n"
    lines = []
    for name in names:
        part, _, stem = name.partition("-")
        lines += [
            f"```{{figure}} _generated/figures/{name}",
            ":width: 80%",
            "",
            f"{part}: `{stem}`",
            "```",
            "",
        ]
    return "\n".join(lines)


def write_results(generated: Path = GENERATED) -> Path:
    """Write ``results.md`` and ``figures.md`` of a ``soie reproduce`` run into ``generated``.

    Parameters
    ----------
    generated : path
        Output folder (``docs/_generated`` by default); replaced.

    Returns
    -------
    Path
        The results Markdown written.
    """
    if generated.exists():
        shutil.rmtree(generated)
    generated.mkdir(parents=True)
    given = os.environ.get("SOIE_RESULTS_MD")
    if given:
        source = Path(given)
        if not source.is_file():
            raise FileNotFoundError(f"SOIE_RESULTS_MD={given} is not a file")
        text = source.read_text(encoding="utf-8")
        names = _copy_figures(source.parent, generated / "figures")
    else:
        from soie.report.reproduce import reproduce

        with tempfile.TemporaryDirectory(prefix="soie-docs-") as tmp:
            reproduce(tmp, quick=True, progress=False)
            text = (Path(tmp) / "results.md").read_text(encoding="utf-8")
            names = _copy_figures(Path(tmp), generated / "figures")
    out = generated / "results.md"
    out.write_text(text, encoding="utf-8")
    (generated / "figures.md").write_text(_figures_markdown(names), encoding="utf-8")
    return out


write_results()
