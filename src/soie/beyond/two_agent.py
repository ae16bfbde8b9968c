"""Two-agent SOIE (moved to the core: :mod:`soie.equilibrium`; kept here by name).

The best responses and their fixed point are the ``dyad`` reading of :mod:`soie.readings`,
so they live in the core now. This module re-exports them for code that imports
``soie.beyond.two_agent``.
"""

from __future__ import annotations

from soie.equilibrium import (
    FixedPoint,
    FixedPointBatch,
    FixedPointMap,
    best_response,
    fixed_point,
    fixed_point_map,
    fixed_points,
)

__all__ = [
    "FixedPoint",
    "FixedPointBatch",
    "FixedPointMap",
    "best_response",
    "fixed_point",
    "fixed_point_map",
    "fixed_points",
]
