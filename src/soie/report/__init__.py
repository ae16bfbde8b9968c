"""The HTML report and ``soie reproduce``."""

from __future__ import annotations

from typing import TYPE_CHECKING

from soie._lazy import attach

if TYPE_CHECKING:
    from soie.report.html import Comparison, ReportSection, render_report

__all__ = ["Comparison", "ReportSection", "render_report"]

if not TYPE_CHECKING:  # at run time, the imports above are made on first use
    __getattr__, __dir__ = attach(__name__)

del attach, TYPE_CHECKING
