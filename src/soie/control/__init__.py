"""Real-time impedance control: the controller, its gain schedule, safety layer and adaptation."""

from __future__ import annotations

from typing import TYPE_CHECKING

from soie._lazy import attach

if TYPE_CHECKING:
    from soie.control.adaptive import (
        AdaptationSettings,
        AdaptiveController,
        ImpedanceAdapter,
        NoiseEstimate,
        NoiseEstimator,
    )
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
    "AdaptationSettings",
    "AdaptiveController",
    "BatchWatchdog",
    "ControllerKind",
    "GainSchedule",
    "Gains",
    "ImpedanceAdapter",
    "ImpedanceController",
    "NoiseEstimate",
    "NoiseEstimator",
    "PlantModel",
    "SafetyLimits",
    "Sensors",
    "Watchdog",
    "decoded_target",
    "impedance_torque",
    "saturate",
]

if not TYPE_CHECKING:  # at run time, the imports above are made on first use
    __getattr__, __dir__ = attach(__name__)

del attach, TYPE_CHECKING
