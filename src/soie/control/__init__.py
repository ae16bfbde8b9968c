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

if not TYPE_CHECKING:  # mypy reads the imports above, not a module __getattr__
    __getattr__, __dir__ = attach(
        __name__,
        {
            "soie.control.adaptive": (
                "AdaptationSettings",
                "AdaptiveController",
                "ImpedanceAdapter",
                "NoiseEstimate",
                "NoiseEstimator",
            ),
            "soie.control.controller": (
                "ImpedanceController",
                "PlantModel",
                "Sensors",
                "decoded_target",
                "impedance_torque",
            ),
            "soie.control.safety": ("BatchWatchdog", "SafetyLimits", "Watchdog", "saturate"),
            "soie.control.schedule": ("ControllerKind", "Gains", "GainSchedule"),
        },
    )

del attach, TYPE_CHECKING
