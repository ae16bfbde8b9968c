"""The paper's experiments, simulated: robot-robot (Fig. 2)."""

from __future__ import annotations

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
