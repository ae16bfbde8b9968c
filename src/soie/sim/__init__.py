"""Simulation of the Hi5 dual wrist interface: target, handles, two-robot dyads."""

from __future__ import annotations

from typing import TYPE_CHECKING

from soie._lazy import attach

if TYPE_CHECKING:
    from soie.sim.dyad import (
        DyadParams,
        DyadPlant,
        DyadResult,
        draw_motor_noise,
        draw_sensing_noise,
        simulate_dyad,
    )
    from soie.sim.hi5 import (
        SPRING_NM_PER_RAD,
        Hi5Params,
        RelaxedHand,
        SimDevice,
        sense_torque,
        zoh_discretise,
    )
    from soie.sim.target import (
        HUMAN_ROBOT_TARGET,
        ROBOT_ROBOT_TARGET,
        MultisineTarget,
        TargetSpec,
        target_zeros,
    )

__all__ = [
    "HUMAN_ROBOT_TARGET",
    "ROBOT_ROBOT_TARGET",
    "SPRING_NM_PER_RAD",
    "DyadParams",
    "DyadPlant",
    "DyadResult",
    "Hi5Params",
    "MultisineTarget",
    "RelaxedHand",
    "SimDevice",
    "TargetSpec",
    "draw_motor_noise",
    "draw_sensing_noise",
    "sense_torque",
    "simulate_dyad",
    "target_zeros",
    "zoh_discretise",
]

if not TYPE_CHECKING:  # at run time, the imports above are made on first use
    __getattr__, __dir__ = attach(__name__)

del attach, TYPE_CHECKING
