"""Fitting model hyper-parameters to data: a bounded particle swarm."""

from __future__ import annotations

from typing import TYPE_CHECKING

from soie._lazy import attach

if TYPE_CHECKING:
    from soie.fit.pso import SwarmResult, particle_swarm

__all__ = ["SwarmResult", "particle_swarm"]

if not TYPE_CHECKING:  # at run time, the imports above are made on first use
    __getattr__, __dir__ = attach(__name__)

del attach, TYPE_CHECKING
