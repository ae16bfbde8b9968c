"""Analysis of experiment data: ART ANOVA and the paper's statistical tests."""

from __future__ import annotations

from typing import TYPE_CHECKING

from soie._lazy import attach

if TYPE_CHECKING:
    from soie.analysis.art import art_align_rank, art_anova, factorial_anova
    from soie.analysis.stats import (
        friedman,
        last_trials_slope,
        paired_ttest,
        paired_wilcoxon,
        shapiro_by,
    )

__all__ = [
    "art_align_rank",
    "art_anova",
    "factorial_anova",
    "friedman",
    "last_trials_slope",
    "paired_ttest",
    "paired_wilcoxon",
    "shapiro_by",
]

if not TYPE_CHECKING:  # at run time, the imports above are made on first use
    __getattr__, __dir__ = attach(__name__)

del attach, TYPE_CHECKING
