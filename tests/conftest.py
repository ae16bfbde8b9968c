"""Hygiene shared by every test, and the package's bytecode written once per run."""

from __future__ import annotations

import compileall
import os
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest


def pytest_configure(config: pytest.Config) -> None:
    """Where Python may not write bytecode (``PYTHONDONTWRITEBYTECODE``, as in many CI
    images), each of the hundreds of processes the tests start would compile soie's
    sources again: the run writes their bytecode once, where Python itself would have
    (``__pycache__`` beside each module, ignored by git), and every process reads it.
    Only soie's own modules, only in a tree it may write; a worker leaves it to its
    controller.
    """
    if hasattr(config, "workerinput") or not sys.dont_write_bytecode:
        return
    import soie

    package = Path(soie.__file__).parent
    if os.access(package, os.W_OK):
        compileall.compile_dir(package, quiet=2)


@pytest.fixture(autouse=True)
def _close_figures() -> Iterator[None]:
    """Close the figures a test left open in pyplot: a worker runs hundreds of tests, and
    pyplot keeps each figure it made until closed (never imported here if unused)."""
    yield
    plt = sys.modules.get("matplotlib.pyplot")
    if plt is not None:
        plt.close("all")
