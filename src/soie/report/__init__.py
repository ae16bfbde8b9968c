"""The HTML report and ``soie reproduce``."""

from __future__ import annotations

from soie.report.html import Comparison, ReportSection, render_report

__all__ = ["Comparison", "ReportSection", "render_report"]
