"""Gain schedules: the impedance a controller uses in a given noise condition.

The control gain is ``L = lambda [1 Nm/deg, rho Nm s/deg]`` (Methods), i.e. in SI a
stiffness ``lambda 180/pi`` Nm/rad and a damping ``rho`` times that, Nm s/rad. A schedule
maps a noise condition (own bias, partner bias, deg) to lambda:

- ``SOIE``: ``impedance_map.lookup(own, partner)`` (bilinear, clipped to the map's grid);
- ``HIGH``: the largest lambda of the map, whatever the condition (the robot-robot
  "constant high impedance");
- ``LOW``: the smallest lambda of the map ("constant low impedance").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie.impedance_map import ImpedanceMap
from soie.model import DEG_PER_RAD

__all__ = ["ControllerKind", "GainSchedule", "Gains"]


class ControllerKind(StrEnum):
    """How a controller picks its impedance: ``soie``, constant ``high``, constant ``low``."""

    SOIE = "soie"
    HIGH = "high"
    LOW = "low"

    @classmethod
    def parse(cls, value: str | ControllerKind) -> ControllerKind:
        """The kind named by ``value`` (case-insensitive).

        Parameters
        ----------
        value : str or ControllerKind
            ``"soie"``, ``"high"`` or ``"low"``, or a kind (returned as is).

        Returns
        -------
        ControllerKind

        Raises
        ------
        InputError
            If ``value`` names no kind.
        """
        if isinstance(value, ControllerKind):
            return value
        try:
            return cls(str(value).lower())
        except ValueError:
            names = ", ".join(k.value for k in cls)
            raise InputError(f"unknown controller kind {value!r}: use one of {names}") from None


@dataclass(frozen=True)
class Gains:
    """One impedance setting.

    Attributes
    ----------
    lambda_ : float
        Impedance parameter lambda (L = lambda Nm/deg), >= 0.
    rho_s : float
        Viscosity / stiffness ratio, s.
    """

    lambda_: float
    rho_s: float = 0.01

    def __post_init__(self) -> None:
        lam, rho = float(self.lambda_), float(self.rho_s)
        if not (math.isfinite(lam) and lam >= 0):
            raise InputError(f"lambda must be finite and >= 0, got {self.lambda_!r}")
        if not (math.isfinite(rho) and rho >= 0):
            raise InputError(f"rho must be finite and >= 0, got {self.rho_s!r}")
        object.__setattr__(self, "lambda_", lam)
        object.__setattr__(self, "rho_s", rho)

    @property
    def stiffness_Nm_per_rad(self) -> float:
        """Control stiffness lambda 180/pi, Nm/rad."""
        return self.lambda_ * DEG_PER_RAD

    @property
    def damping_Nms_per_rad(self) -> float:
        """Control damping rho lambda 180/pi, Nm s/rad."""
        return self.rho_s * self.lambda_ * DEG_PER_RAD


@dataclass(frozen=True, eq=False)
class GainSchedule:
    """lambda as a function of the noise condition, from an impedance map.

    Attributes
    ----------
    impedance_map : ImpedanceMap
        The SOIE map (its ``rho_s`` sets the damping ratio).
    kind : ControllerKind or str
        ``soie``, ``high`` or ``low``; a str is parsed into a :class:`ControllerKind`.
    """

    impedance_map: ImpedanceMap
    kind: ControllerKind | str = ControllerKind.SOIE

    def __post_init__(self) -> None:
        if not isinstance(self.impedance_map, ImpedanceMap):
            raise InputError(
                "a gain schedule needs an ImpedanceMap: build one with impedance_map()"
            )
        object.__setattr__(self, "kind", ControllerKind.parse(self.kind))

    @property
    def rho_s(self) -> float:
        """Viscosity / stiffness ratio of the map, s."""
        return float(self.impedance_map.rho_s)

    def lambdas(self, own_bias_deg: ArrayLike, partner_bias_deg: ArrayLike) -> NDArray[np.float64]:
        """lambda for each noise condition.

        Parameters
        ----------
        own_bias_deg, partner_bias_deg : array_like
            Own and partner sensing biases, deg; broadcast together, e.g. shape
            ``(n_trials,)``.

        Returns
        -------
        ndarray
            lambda (Nm/deg), of the broadcast shape of the two biases.
        """
        own = np.asarray(own_bias_deg, dtype=float)
        partner = np.asarray(partner_bias_deg, dtype=float)
        shape = np.broadcast_shapes(own.shape, partner.shape)
        if self.kind is ControllerKind.SOIE:
            return np.asarray(self.impedance_map.lookup(own, partner), dtype=float)
        value = (
            self.impedance_map.lambda_max
            if self.kind is ControllerKind.HIGH
            else self.impedance_map.lambda_min
        )
        return np.full(shape, value)

    def gains(self, own_bias_deg: float, partner_bias_deg: float) -> Gains:
        """The :class:`Gains` of one noise condition.

        Parameters
        ----------
        own_bias_deg, partner_bias_deg : float
            Own and partner sensing biases, deg.

        Returns
        -------
        Gains
            lambda of the condition, with the map's ``rho_s``.
        """
        lam = float(self.lambdas(own_bias_deg, partner_bias_deg))
        return Gains(lambda_=lam, rho_s=self.rho_s)
