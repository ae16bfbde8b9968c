"""soie: stochastic-optimal-information-and-effort (SOIE) impedance control.

The curated public API. Everything else may move between releases. The names are
imported on first use (PEP 562).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from soie._lazy import attach

if TYPE_CHECKING:
    from soie._errors import InputError
    from soie.cost import exact_cost
    from soie.impedance_map import ImpedanceMap, impedance_map
    from soie.methods import Exact, MonteCarlo
    from soie.model import LinearAgent, NoiseModel, lambda_to_stiffness, stiffness_to_lambda
    from soie.moments import propagate, steady_state
    from soie.montecarlo import monte_carlo
    from soie.optimize import OptimalImpedance, optimal_impedance
    from soie.params import (
        HUMAN_ROBOT_CONDITIONS,
        AgentParams,
        CostParams,
        NoiseParams,
        SOIEParams,
        paper_defaults,
    )

__version__ = "0.1.0"

__all__ = [
    "HUMAN_ROBOT_CONDITIONS",
    "AgentParams",
    "CostParams",
    "Exact",
    "ImpedanceMap",
    "InputError",
    "LinearAgent",
    "MonteCarlo",
    "NoiseModel",
    "NoiseParams",
    "OptimalImpedance",
    "SOIEParams",
    "__version__",
    "exact_cost",
    "impedance_map",
    "lambda_to_stiffness",
    "monte_carlo",
    "optimal_impedance",
    "paper_defaults",
    "propagate",
    "steady_state",
    "stiffness_to_lambda",
]

if not TYPE_CHECKING:  # at run time, the imports above are made on first use
    __getattr__, __dir__ = attach(__name__)

del attach, TYPE_CHECKING
