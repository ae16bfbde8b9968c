"""Safety layer of the impedance controller: torque saturation and a watchdog.

Limits of the Hi5 handle (Methods, "Hi5 dual robotic interface"): the DC motor exerts at
most 15.38 Nm, the torque sensor reads magnitudes in [0, 11.29] Nm, control runs at 1 kHz.

Watchdog rule
-------------
A cycle is **bad** when any of these holds:

- a sensor value is NaN or infinite (``"non-finite sensor"``);
- ``|interaction torque| >= torque_sensor_range_Nm`` (``"torque sensor out of range"``: a
  reading at the end of the range is a saturated sensor, the true torque is unknown);
- ``|angle| > max_angle_rad`` or ``|velocity| > max_velocity_rad_s`` (``"angle out of range"``,
  ``"velocity out of range"``; both limits are off, infinite, by default);
- the measured period is negative, not finite, or longer than ``max_period_s`` (2 ms:
  ``"period overrun"``). A period of 0 (the first cycle) is good.

On a bad cycle the watchdog **trips**: the controller commands 0 Nm and the ``tripped`` flag
is raised, with the reason in ``fault``. It **recovers** on the ``recovery_cycles``-th
consecutive good cycle after the last bad one (default 100, i.e. 0.1 s at 1 kHz): that
cycle commands torque again. A bad cycle during recovery restarts the count. ``fault``
keeps the reason of the latest trip after recovery; ``trips`` counts trips.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from soie._errors import InputError
from soie.params import HI5_MAX_TORQUE_NM, HI5_TORQUE_SENSOR_RANGE_NM, MAX_CONTROL_PERIOD_S

__all__ = [
    "FAULT_ANGLE",
    "FAULT_NONFINITE",
    "FAULT_PERIOD",
    "FAULT_TORQUE_RANGE",
    "FAULT_VELOCITY",
    "BatchWatchdog",
    "SafetyLimits",
    "Watchdog",
    "saturate",
]

FAULT_NONFINITE = "non-finite sensor"
FAULT_TORQUE_RANGE = "torque sensor out of range"
FAULT_ANGLE = "angle out of range"
FAULT_VELOCITY = "velocity out of range"
FAULT_PERIOD = "period overrun"


@dataclass(frozen=True)
class SafetyLimits:
    """Limits enforced by the controller every cycle.

    Attributes
    ----------
    max_torque_Nm : float
        Motor command saturation, Nm. Hi5: 15.38.
    torque_sensor_range_Nm : float
        Torque sensor range (magnitude), Nm. Hi5: 11.29.
    max_period_s : float
        Longest acceptable control period, s. 0.002 (twice the 1 kHz period).
    recovery_cycles : int
        Consecutive good cycles after a trip before torque is commanded again (>= 1).
    max_angle_rad, max_velocity_rad_s : float
        Optional range checks of the encoder, rad and rad/s; infinite (off) by default.
    """

    max_torque_Nm: float = HI5_MAX_TORQUE_NM
    torque_sensor_range_Nm: float = HI5_TORQUE_SENSOR_RANGE_NM
    max_period_s: float = MAX_CONTROL_PERIOD_S
    recovery_cycles: int = 100
    max_angle_rad: float = math.inf
    max_velocity_rad_s: float = math.inf

    def __post_init__(self) -> None:
        for name in (
            "max_torque_Nm",
            "torque_sensor_range_Nm",
            "max_period_s",
            "max_angle_rad",
            "max_velocity_rad_s",
        ):
            v = float(getattr(self, name))
            if math.isnan(v) or v <= 0:
                raise InputError(f"safety limit {name} must be > 0, got {v!r}")
            object.__setattr__(self, name, v)
        if not isinstance(self.recovery_cycles, int | np.integer) or self.recovery_cycles < 1:
            raise InputError(
                f"recovery_cycles must be an integer >= 1, got {self.recovery_cycles!r}"
            )
        object.__setattr__(self, "recovery_cycles", int(self.recovery_cycles))


def saturate(torque_Nm: float, limit_Nm: float) -> float:
    """Clip a torque to ``[-limit_Nm, limit_Nm]`` (plain floats, no allocation).

    Parameters
    ----------
    torque_Nm : float
        Torque to clip, Nm.
    limit_Nm : float
        Saturation limit, Nm (> 0).

    Returns
    -------
    float
        The clipped torque, Nm.
    """
    if torque_Nm > limit_Nm:
        return limit_Nm
    if torque_Nm < -limit_Nm:
        return -limit_Nm
    return torque_Nm


class Watchdog:
    """The per-cycle watchdog of one controller (see the module docstring for the rule).

    Parameters
    ----------
    limits : SafetyLimits
        Torque sensor range, period, angle and velocity limits and recovery cycles.
    """

    __slots__ = (
        "_max_angle",
        "_max_period",
        "_max_vel",
        "_range",
        "_recovery",
        "fault",
        "good_cycles",
        "tripped",
        "trips",
    )

    def __init__(self, limits: SafetyLimits) -> None:
        self._range = limits.torque_sensor_range_Nm
        self._max_period = limits.max_period_s
        self._max_angle = limits.max_angle_rad
        self._max_vel = limits.max_velocity_rad_s
        self._recovery = limits.recovery_cycles
        self.tripped = False
        self.fault: str | None = None
        self.trips = 0
        self.good_cycles = 0

    def reset(self) -> None:
        """Clear the trip, the fault and the counters."""
        self.tripped = False
        self.fault = None
        self.trips = 0
        self.good_cycles = 0

    def diagnose(
        self, period_s: float, angle: float, velocity: float, torque: float, other: float
    ) -> str | None:
        """The fault of one cycle, or None when it is good.

        Parameters
        ----------
        period_s : float
            Measured period since the previous cycle, s; 0 on the first cycle.
        angle : float
            Handle angle, rad.
        velocity : float
            Handle velocity, rad/s.
        torque : float
            Measured interaction torque, Nm.
        other : float
            Sum of the remaining sensor values (the sensed target, rad, and its
            derivatives): only its finiteness is checked.

        Returns
        -------
        str or None
            One of the ``FAULT_*`` strings, or None for a good cycle.
        """
        total = angle + velocity + torque + other
        if total - total != 0.0:  # NaN or +-inf somewhere (inf - inf is NaN)
            return FAULT_NONFINITE
        if not (0.0 <= period_s <= self._max_period):  # also catches a NaN period
            return FAULT_PERIOD
        if torque >= self._range or torque <= -self._range:
            return FAULT_TORQUE_RANGE
        if angle > self._max_angle or angle < -self._max_angle:
            return FAULT_ANGLE
        if velocity > self._max_vel or velocity < -self._max_vel:
            return FAULT_VELOCITY
        return None

    def check(
        self, period_s: float, angle: float, velocity: float, torque: float, other: float
    ) -> bool:
        """Update the state with one cycle.

        Parameters
        ----------
        period_s, angle, velocity, torque, other : float
            As in :meth:`diagnose`: period (s), angle (rad), velocity (rad/s),
            interaction torque (Nm) and the sum of the other sensor values.

        Returns
        -------
        bool
            True when torque may be commanded this cycle; False while tripped.
        """
        fault = self.diagnose(period_s, angle, velocity, torque, other)
        if fault is not None:
            if not self.tripped:
                self.trips += 1
            self.tripped = True
            self.fault = fault
            self.good_cycles = 0
            return False
        if self.tripped:
            self.good_cycles += 1
            if self.good_cycles >= self._recovery:
                self.tripped = False
                self.good_cycles = 0
                return True
            return False
        return True


class BatchWatchdog:
    """The watchdog rule of :class:`Watchdog` for a batch of independent controllers.

    Parameters
    ----------
    limits : SafetyLimits
        Limits shared by every controller of the batch.
    shape : tuple of int
        Batch shape, e.g. ``(n_trials, 2)``.
    """

    def __init__(self, limits: SafetyLimits, shape: tuple[int, ...]) -> None:
        self.limits = limits
        self.tripped: NDArray[np.bool_] = np.zeros(shape, dtype=bool)
        self.good_cycles: NDArray[np.int64] = np.zeros(shape, dtype=np.int64)
        self.trips: NDArray[np.int64] = np.zeros(shape, dtype=np.int64)
        self._all_ok: NDArray[np.bool_] = np.ones(shape, dtype=bool)

    def bad(
        self,
        period_s: float,
        angle: NDArray[np.float64],
        velocity: NDArray[np.float64],
        torque: NDArray[np.float64],
        other: NDArray[np.float64],
    ) -> NDArray[np.bool_]:
        """Which controllers have a bad cycle (the conditions of :meth:`Watchdog.diagnose`).

        Parameters
        ----------
        period_s : float
            Measured period since the previous cycle, shared by the batch, s; 0 on the
            first cycle.
        angle : ndarray, shape ``shape``
            Handle angles, rad.
        velocity : ndarray, shape ``shape``
            Handle velocities, rad/s.
        torque : ndarray, shape ``shape``
            Measured interaction torques, Nm.
        other : ndarray, shape ``shape``
            Sum of the remaining sensor values (sensed target and its derivatives); only
            its finiteness is checked.

        Returns
        -------
        ndarray of bool, shape ``shape``
            True where the cycle is bad.
        """
        lim = self.limits
        total = angle + velocity + torque + other
        bad = ~np.isfinite(total) | (np.abs(torque) >= lim.torque_sensor_range_Nm)
        if math.isfinite(lim.max_angle_rad):
            bad |= np.abs(angle) > lim.max_angle_rad
        if math.isfinite(lim.max_velocity_rad_s):
            bad |= np.abs(velocity) > lim.max_velocity_rad_s
        if not (0.0 <= period_s <= lim.max_period_s):
            bad |= True
        return bad

    def check(self, bad: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """Update the state with one cycle's bad mask.

        Parameters
        ----------
        bad : ndarray of bool, shape ``shape``
            Bad cycles, from :meth:`bad`.

        Returns
        -------
        ndarray of bool, shape ``shape``
            True where torque may be commanded this cycle. It may be an internal array
            shared between calls: do not modify it.
        """
        if not bad.any() and not self.tripped.any():
            return self._all_ok
        self.trips += bad & ~self.tripped
        self.tripped |= bad
        self.good_cycles = np.where(bad, 0, self.good_cycles + self.tripped)
        recovered = self.tripped & (self.good_cycles >= self.limits.recovery_cycles)
        self.tripped &= ~recovered
        self.good_cycles[recovered] = 0
        return ~self.tripped
