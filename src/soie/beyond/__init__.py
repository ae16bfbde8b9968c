"""Beyond the paper: two agents, time-varying impedance, n joints, online adaptation.

- two agents: both agents modelled (the joint system of :mod:`soie.joint`), each agent's
  best response to the other (batched in :mod:`soie.responses`), iterated to a fixed point
  (:mod:`soie.equilibrium`, in the core since the ``dyad`` reading of :mod:`soie.readings`
  needs it; re-exported here and by the old names ``soie.beyond.two_agent`` and
  ``soie.beyond.response``).
- :mod:`soie.beyond.schedule`: lambda(t) on a knot grid, optimised over the exact moment
  equations with a hand-derived adjoint gradient (L-BFGS-B).
- :mod:`soie.beyond.multijoint`: lambda per joint for n joints with coupled inertia.
- :mod:`soie.beyond.adapt`: the online estimation of the noise condition and the
  rate-limited, hysteretic gain schedule of :mod:`soie.control.adaptive`, run in the
  two-handle simulation.

Their figures are in :mod:`soie.figures.beyond`. The joint model, the adaptive controller
and its settings are re-exported here for convenience.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from soie._lazy import attach

if TYPE_CHECKING:
    from soie.beyond.adapt import (
        AdaptationResult,
        adaptation_map,
        settling_time,
        simulate_adaptation,
    )
    from soie.beyond.multijoint import MultiJointOptimum, optimal_impedance_nd, wrist_agent
    from soie.beyond.schedule import (
        Schedule,
        discrete_step_derivative,
        interpolation_matrix,
        knot_grid,
        optimal_schedule,
        stage_costs,
        time_varying_cost,
    )
    from soie.control.adaptive import (
        AdaptationSettings,
        AdaptiveController,
        ImpedanceAdapter,
        NoiseEstimate,
        NoiseEstimator,
    )
    from soie.equilibrium import (
        FixedPoint,
        FixedPointMap,
        best_response,
        fixed_point,
        fixed_point_map,
    )
    from soie.joint import Dyad, DyadMember, joint_system, two_agent_costs, two_agent_moments

__all__ = [
    "AdaptationResult",
    "AdaptationSettings",
    "AdaptiveController",
    "Dyad",
    "DyadMember",
    "FixedPoint",
    "FixedPointMap",
    "ImpedanceAdapter",
    "MultiJointOptimum",
    "NoiseEstimate",
    "NoiseEstimator",
    "Schedule",
    "adaptation_map",
    "best_response",
    "discrete_step_derivative",
    "fixed_point",
    "fixed_point_map",
    "interpolation_matrix",
    "joint_system",
    "knot_grid",
    "optimal_impedance_nd",
    "optimal_schedule",
    "settling_time",
    "simulate_adaptation",
    "stage_costs",
    "time_varying_cost",
    "two_agent_costs",
    "two_agent_moments",
    "wrist_agent",
]

if not TYPE_CHECKING:  # at run time, the imports above are made on first use
    __getattr__, __dir__ = attach(__name__)

del attach, TYPE_CHECKING
