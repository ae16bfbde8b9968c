"""Fitting model hyper-parameters to data: a bounded particle swarm."""

from __future__ import annotations

from typing import TYPE_CHECKING

from soie._lazy import attach

if TYPE_CHECKING:
    from soie.fit.pso import SwarmResult, particle_swarm

__all__ = ["SwarmResult", "particle_swarm"]

if not TYPE_CHECKING:  # mypy reads the imports above, not a module __getattr__
    __getattr__, __dir__ = attach(
        __name__,
        {
            "soie.fit.pso": ("SwarmResult", "particle_swarm"),
        },
    )

del attach, TYPE_CHECKING
