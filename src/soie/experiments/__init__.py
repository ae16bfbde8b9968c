"""The paper's experiments, simulated: robot-robot (Fig. 2)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from soie._lazy import attach

if TYPE_CHECKING:
    from soie.experiments.robot_robot import (
        PAPER_VALUES,
        RobotRobotResult,
        run_robot_robot,
        summarise,
        trial_measures,
    )

__all__ = [
    "PAPER_VALUES",
    "RobotRobotResult",
    "run_robot_robot",
    "summarise",
    "trial_measures",
]

if not TYPE_CHECKING:  # at run time, the imports above are made on first use
    __getattr__, __dir__ = attach(__name__)

del attach, TYPE_CHECKING
