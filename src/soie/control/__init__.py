"""Real-time impedance control: the controller, its gain schedule and its safety layer."""

from __future__ import annotations

from soie.control.controller import (
    ImpedanceController,
    PlantModel,
    Sensors,
    decoded_target,
    impedance_torque,
)
from soie.control.safety import BatchWatchdog, SafetyLimits, Watchdog, saturate
from soie.control.schedule import ControllerKind, Gains, GainSchedule

__all__ = [
    "BatchWatchdog",
    "ControllerKind",
    "GainSchedule",
    "Gains",
    "ImpedanceController",
    "PlantModel",
    "SafetyLimits",
    "Sensors",
    "Watchdog",
    "decoded_target",
    "impedance_torque",
    "saturate",
]
