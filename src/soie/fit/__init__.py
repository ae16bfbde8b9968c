"""Fitting model hyper-parameters to data: a bounded particle swarm."""

from __future__ import annotations

from soie.fit.pso import SwarmResult, particle_swarm

__all__ = ["SwarmResult", "particle_swarm"]
