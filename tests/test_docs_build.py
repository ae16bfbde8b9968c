"""The documentation builds with warnings as errors, and its API pages cover soie.

``test_docs_build`` (slow) runs ``sphinx-build -W --keep-going -b html docs OUT`` with the
results page made from a small ``soie reproduce`` run (the map only). The build is
nitpicky (docs/conf.py), so a cross-reference to a soie object that does not resolve, a
malformed docstring or a page left out of the toctree fails it.
``test_api_pages_cover_public_modules`` (fast, no Sphinx needed) checks that every public
module with ``__all__`` has an ``automodule`` in ``docs/api/`` and that the top-level page
lists the whole curated API of ``soie.__all__``.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import pkgutil
import re
import subprocess
import sys
from pathlib import Path

import pytest

import soie

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _public_modules_with_all() -> list[str]:
    """The modules the API reference must cover (as tests/test_docstrings.py checks)."""
    names = ["soie"]
    for info in pkgutil.walk_packages(soie.__path__, "soie.", onerror=lambda _name: None):
        parts = info.name.split(".")
        if any(p.startswith("_") for p in parts[1:]):
            continue
        if parts[1] == "cli" and len(parts) > 2:
            continue
        names.append(info.name)
    out = []
    for name in sorted(names):
        try:
            module = importlib.import_module(name)
        except Exception:
            out.append(name)  # it must be documented all the same
            continue
        if hasattr(module, "__all__"):
            out.append(name)
    return out


def _automodules() -> set[str]:
    text = "\n".join(p.read_text(encoding="utf-8") for p in sorted((DOCS / "api").glob("*.rst")))
    return set(re.findall(r"^\.\. automodule:: (\S+)", text, flags=re.M))


def test_api_pages_cover_public_modules() -> None:
    documented = _automodules()
    missing = [m for m in _public_modules_with_all() if m not in documented]
    assert not missing, "add an automodule for each of these to a page of docs/api/: " + ", ".join(
        missing
    )


def test_top_level_page_lists_the_curated_api() -> None:
    text = (DOCS / "api" / "soie.rst").read_text(encoding="utf-8")
    listed = {line.strip().lstrip("~").rsplit(".", 1)[-1] for line in text.splitlines()}
    listed |= set(re.findall(r"^\.\. (?:autoexception|py:data):: soie\.(\w+)", text, re.M))
    missing = sorted(set(soie.__all__) - listed)
    assert not missing, f"list these in docs/api/soie.rst: {', '.join(missing)}"


@pytest.mark.slow
def test_docs_build(tmp_path: Path) -> None:
    for module in ("sphinx", "numpydoc", "myst_parser"):
        if importlib.util.find_spec(module) is None:
            pytest.skip(
                f"{module} is not installed: pip install sphinx numpydoc myst-parser "
                "(the docs extra) to build the documentation"
            )
    from soie.report.reproduce import reproduce

    run = tmp_path / "run"
    reproduce(run, quick=True, parts=("map",), progress=False)
    env = {**os.environ, "SOIE_RESULTS_MD": str(run / "results.md"), "MPLBACKEND": "Agg"}
    out = tmp_path / "html"
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "sphinx",
            "-W",
            "--keep-going",
            "-b",
            "html",
            "-d",
            str(tmp_path / "doctrees"),
            str(DOCS),
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
    )
    problems = [ln for ln in p.stderr.splitlines() if "WARNING" in ln or "ERROR" in ln]
    assert p.returncode == 0, "sphinx-build failed:\n" + "\n".join(problems or [p.stderr[-3000:]])
    assert (out / "index.html").is_file()
    results = (out / "results.html").read_text(encoding="utf-8")
    assert "stiffness falls with own noise" in results, (
        "the results page lacks the reproduce tables"
    )


# ------------------------------------------------------------- the how-tos' commands

_BLOCK = re.compile(r"^```(bash|python)\n(.*?)^```", re.M | re.S)
_SKIP = "<!-- not run:"


def _blocks(page: Path) -> list[tuple[str, str]]:
    """(language, code) of each bash and python block of a page, in order; a block
    preceded by a ``<!-- not run: reason -->`` line (a long run) is left out."""
    text = page.read_text(encoding="utf-8")
    out = []
    for m in _BLOCK.finditer(text):
        before = text[: m.start()].rstrip().splitlines()
        if before and before[-1].lstrip().startswith(_SKIP):
            continue
        out.append((m.group(1), m.group(2)))
    return out


HOWTOS = [*sorted((DOCS / "howto").glob("*.md")), DOCS / "getting_started.md"]


@pytest.mark.slow
@pytest.mark.parametrize("page", HOWTOS, ids=[p.stem for p in HOWTOS])
def test_howto_commands_run(page: Path, tmp_path: Path) -> None:
    """Every bash and python block of the page runs, in order, in one temp folder."""
    blocks = _blocks(page)
    bindir = str(Path(sys.executable).parent)  # the environment's `soie` script
    env = {**os.environ, "PATH": bindir + os.pathsep + os.environ["PATH"], "MPLBACKEND": "Agg"}
    for i, (lang, code) in enumerate(blocks):
        cmd = ["bash", "-euo", "pipefail", "-c", code] if lang == "bash" else [sys.executable]
        p = subprocess.run(
            cmd,
            input=None if lang == "bash" else code,
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=600,
            env=env,
        )
        assert p.returncode == 0, (
            f"{page.name}, block {i + 1} ({lang}) failed:\n{code}\n--- stderr:\n{p.stderr[-3000:]}"
        )
