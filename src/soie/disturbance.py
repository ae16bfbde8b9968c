"""A Gauss-Markov (first-order, exponentially correlated) sensing disturbance.

SOIE's sensing noise is a bias plus a white sample per step. A target estimated from a
moving cloud of dots (the centroid of dots that live for hundreds of ms) errs instead by a
zero-mean error correlated over hundreds of ms. It is modelled per joint and per sensing
channel (own vision, haptic partner) as a stationary first-order Gauss-Markov process held
over each step of dt, like the other noise:

``d_{k+1} = a d_k + sqrt(1 - a^2) sigma w_k``, ``a = exp(-dt / tau)``, ``w_k ~ N(0, 1)``,

started stationary, ``d_0 ~ N(0, sigma^2)``: the cloud is already running at t = 0. Its
position component adds to the channel's sensing noise, so it reaches the torque as the
white noise does (:meth:`soie.model.NoiseModel.torque_moments`): ``-L'_pos d_own`` and
``+H_pos d_partner``. The exact moments with it are :func:`soie.moments.augmented_step`
and :func:`soie.cost.exact_cost` (``disturbance=``); docs/disturbance.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError

__all__ = ["GaussMarkov"]


@dataclass(frozen=True, eq=False)
class GaussMarkov:
    """Stationary Gauss-Markov disturbances of the own and the partner sensing channel.

    Each array has shape ``(*batch, n)`` or broadcasts to the noise batch shape. A std of 0
    means no disturbance on that channel (its tau is then irrelevant).

    Attributes
    ----------
    own_std_deg, own_tau_s : ndarray
        Stationary std sigma, deg, and correlation time tau, s, of the disturbance added to
        the own position sensing (the channel of nu).
    partner_std_deg, partner_tau_s : ndarray
        The same for the haptic channel (the channel of mu), deg and s.
    """

    own_std_deg: NDArray[np.float64]
    own_tau_s: NDArray[np.float64]
    partner_std_deg: NDArray[np.float64]
    partner_tau_s: NDArray[np.float64]

    @classmethod
    def create(
        cls,
        *,
        own_std_deg: ArrayLike = 0.0,
        own_tau_s: ArrayLike = 0.4,
        partner_std_deg: ArrayLike = 0.0,
        partner_tau_s: ArrayLike = 0.4,
    ) -> GaussMarkov:
        """Validated construction; scalars are read as one joint.

        Parameters
        ----------
        own_std_deg, partner_std_deg : array_like, shape (*batch, n)
            Stationary std sigma of each channel's disturbance, deg; >= 0.
        own_tau_s, partner_tau_s : array_like, shape (*batch, n)
            Correlation time tau of each channel, s; > 0.

        Returns
        -------
        GaussMarkov
            The disturbance; each scalar becomes shape (1,). A non-finite value, a negative
            std or a tau <= 0 raises :class:`~soie.InputError`.
        """
        vals = {}
        for name, v in (
            ("own_std_deg", own_std_deg),
            ("own_tau_s", own_tau_s),
            ("partner_std_deg", partner_std_deg),
            ("partner_tau_s", partner_tau_s),
        ):
            a = np.asarray(v, dtype=float)
            if a.ndim == 0:
                a = a[None]
            if not np.all(np.isfinite(a)):
                raise InputError(f"{name} must be finite")
            if name.endswith("std_deg") and np.any(a < 0):
                raise InputError(f"{name} must be >= 0: a standard deviation is never negative")
            if name.endswith("tau_s") and np.any(a <= 0):
                raise InputError(f"{name} must be > 0: a correlation time is positive")
            vals[name] = a
        return cls(**vals)

    @property
    def is_zero(self) -> bool:
        """True when both channels have std 0 everywhere (no disturbance at all)."""
        return not (np.any(self.own_std_deg) or np.any(self.partner_std_deg))

    def coefficients(
        self, dt_s: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """The AR(1) coefficients of one step of dt.

        Parameters
        ----------
        dt_s : float
            Step of the hold, s.

        Returns
        -------
        a_own, a_partner : ndarray
            ``exp(-dt / tau)`` of each channel, dimensionless, shape of its tau.
        q_own, q_partner : ndarray
            ``sqrt(1 - a^2) sigma``, the std of the innovation per step, deg, shape of the
            broadcast (std, tau) of each channel.
        """
        if not np.isfinite(dt_s) or dt_s <= 0:
            raise InputError(f"dt must be finite and > 0, got {dt_s!r}")
        a_o = np.exp(-dt_s / self.own_tau_s)
        a_p = np.exp(-dt_s / self.partner_tau_s)
        # -expm1(-2 dt/tau) = 1 - a^2 without the cancellation of 1 - a^2 for tau >> dt.
        q_o = np.sqrt(-np.expm1(-2.0 * dt_s / self.own_tau_s)) * self.own_std_deg
        q_p = np.sqrt(-np.expm1(-2.0 * dt_s / self.partner_tau_s)) * self.partner_std_deg
        return a_o, a_p, q_o, q_p

    def scaled(self, factor: ArrayLike) -> GaussMarkov:
        """The disturbance with both stds multiplied by ``factor`` (taus unchanged).

        Parameters
        ----------
        factor : array_like
            Dimensionless factor, >= 0; broadcast with the std arrays.

        Returns
        -------
        GaussMarkov
            sigma scaled, tau the same.
        """
        f = np.asarray(factor, dtype=float)
        return GaussMarkov.create(
            own_std_deg=self.own_std_deg * f,
            own_tau_s=self.own_tau_s,
            partner_std_deg=self.partner_std_deg * f,
            partner_tau_s=self.partner_tau_s,
        )
