"""The closed-loop tracking-error model of one agent (eqs. e:state, e:vis, eq_closedsys).

The state is the tracking error z = [xi; xi_dot] of n joints, in **degrees** and deg/s
(SPEC §1). The agent's plant and connection are given per radian, as in Table I, and
converted here once:

- ``A = [[0, 1], [-I^-1 K, -I^-1 D]]`` (unit-free ratios, the same in deg or rad),
- ``B = [0; I_deg^-1]`` with ``I_deg = I pi/180`` Nm s^2/deg,
- ``H = [H_k, H_d] pi/180`` Nm/deg, Nm s/deg,
- ``L' = diag(lambda) [1_n, rho 1_n]`` Nm/deg (Methods: L = lambda [1 Nm/deg, rho Nm s/deg]),
- ``Abar = A - B H - B L'``.

Batches: ``lam`` has shape ``(*batch, n)``; for n = 1 a shape ``(*batch,)`` is accepted
and read as one joint. Every matrix returned carries the batch dimensions in front.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie.params import AgentParams, NoiseParams

__all__ = ["DEG_PER_RAD", "LinearAgent", "NoiseModel", "lambda_to_stiffness", "stiffness_to_lambda"]

#: Degrees per radian.
DEG_PER_RAD = 180.0 / math.pi


def lambda_to_stiffness(lam: ArrayLike) -> NDArray[np.float64]:
    """Control stiffness in Nm/rad for an impedance parameter lambda (L = lambda Nm/deg).

    Parameters
    ----------
    lam : array_like
        Impedance parameter lambda, dimensionless (any shape).

    Returns
    -------
    ndarray
        Stiffness ``lam * 180/pi``, Nm/rad, same shape as ``lam``.
    """
    return np.asarray(lam, dtype=float) * DEG_PER_RAD


def stiffness_to_lambda(stiffness_Nm_per_rad: ArrayLike) -> NDArray[np.float64]:
    """Impedance parameter lambda for a control stiffness in Nm/rad.

    Parameters
    ----------
    stiffness_Nm_per_rad : array_like
        Control stiffness, Nm/rad (any shape).

    Returns
    -------
    ndarray
        Lambda ``stiffness * pi/180``, dimensionless, same shape as the input.
    """
    return np.asarray(stiffness_Nm_per_rad, dtype=float) / DEG_PER_RAD


def _square(name: str, x: ArrayLike, n: int) -> NDArray[np.float64]:
    a = np.asarray(x, dtype=float)
    if a.ndim == 0:
        a = a * np.eye(n)
    if a.shape != (n, n):
        raise InputError(f"{name} must be a scalar or an {n}x{n} matrix, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} must be finite")
    return a


@dataclass(frozen=True, eq=False)
class LinearAgent:
    """Closed-loop matrices of one agent with n joints, state in degrees.

    Attributes
    ----------
    A : ndarray, shape (2n, 2n)
        Open-loop error dynamics, 1/s and 1/s^2.
    B : ndarray, shape (2n, n)
        Torque input, deg/s^2 per Nm.
    H : ndarray, shape (n, 2n)
        Connection viscoelasticity, Nm/deg and Nm s/deg.
    rho_s : float
        Viscosity/stiffness ratio of the control gain, s.
    """

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    H: NDArray[np.float64]
    rho_s: float

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.B.shape[1])

    @classmethod
    def from_params(cls, agent: AgentParams) -> LinearAgent:
        """The one-joint agent of :class:`~soie.params.AgentParams`.

        Parameters
        ----------
        agent : AgentParams
            Plant and connection, per radian (Table I units).

        Returns
        -------
        LinearAgent
            The agent with n = 1, state in degrees.
        """
        if cls is LinearAgent:
            return _one_joint_agent(agent)
        return cls.from_matrices(
            inertia_kgm2=agent.inertia_kgm2,
            stiffness_Nm_per_rad=agent.stiffness_Nm_per_rad,
            damping_Nms_per_rad=agent.damping_Nms_per_rad,
            coupling_stiffness_Nm_per_rad=agent.coupling_stiffness_Nm_per_rad,
            coupling_damping_Nms_per_rad=agent.coupling_damping_Nms_per_rad,
            rho_s=agent.rho_s,
            n=1,
        )

    @classmethod
    def from_matrices(
        cls,
        *,
        inertia_kgm2: ArrayLike,
        stiffness_Nm_per_rad: ArrayLike = 0.0,
        damping_Nms_per_rad: ArrayLike = 0.0,
        coupling_stiffness_Nm_per_rad: ArrayLike = 17.32,
        coupling_damping_Nms_per_rad: ArrayLike = 0.0,
        rho_s: float = 0.01,
        n: int | None = None,
    ) -> LinearAgent:
        """Build the agent from per-radian plant matrices (n x n each, or scalars).

        Parameters
        ----------
        inertia_kgm2 : float or ndarray, shape (n, n)
            Inertia matrix I, kg m^2; symmetric positive definite (coupled joints allowed).
        stiffness_Nm_per_rad, damping_Nms_per_rad : float or ndarray, shape (n, n)
            Intrinsic K, Nm/rad, and D, Nm s/rad.
        coupling_stiffness_Nm_per_rad, coupling_damping_Nms_per_rad : float or ndarray
            Connection H = [H_k, H_d], Nm/rad and Nm s/rad, each a scalar or (n, n).
        rho_s : float
            Control viscosity/stiffness ratio, s.
        n : int, optional
            Number of joints; inferred from ``inertia_kgm2`` when it is a matrix.

        Returns
        -------
        LinearAgent
            The agent, its matrices converted to a state in degrees.
        """
        inertia = np.asarray(inertia_kgm2, dtype=float)
        if n is None:
            n = 1 if inertia.ndim == 0 else int(inertia.shape[0])
        inertia = _square("inertia", inertia, n)
        if not np.allclose(inertia, inertia.T) or np.any(np.linalg.eigvalsh(inertia) <= 0):
            raise InputError("inertia must be symmetric positive definite (every inertia > 0)")
        K = _square("stiffness", stiffness_Nm_per_rad, n)
        D = _square("damping", damping_Nms_per_rad, n)
        Hk = _square("coupling stiffness", coupling_stiffness_Nm_per_rad, n)
        Hd = _square("coupling damping", coupling_damping_Nms_per_rad, n)
        if not math.isfinite(rho_s) or rho_s < 0:
            raise InputError(f"rho must be finite and >= 0, got {rho_s!r}")
        inv_i = np.linalg.inv(inertia)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-inv_i @ K, -inv_i @ D]])
        # Torque in Nm on an angle in degrees: I_deg = I pi/180, so I_deg^-1 = I^-1 * 180/pi.
        B = np.vstack([np.zeros((n, n)), inv_i * DEG_PER_RAD])
        H = np.hstack([Hk, Hd]) / DEG_PER_RAD
        return cls(A=A, B=B, H=H, rho_s=float(rho_s))

    def as_lambda(self, lam: ArrayLike) -> NDArray[np.float64]:
        """Return ``lam`` as an array of shape ``(*batch, n)``.

        Parameters
        ----------
        lam : array_like, shape (*batch, n), or (*batch,) for n = 1
            Impedance parameters lambda, dimensionless.

        Returns
        -------
        ndarray, shape (*batch, n)
            ``lam`` as floats, checked finite; a wrong last dimension raises
            :class:`~soie.InputError`.
        """
        a = np.asarray(lam, dtype=float)
        if self.n == 1 and (a.ndim == 0 or a.shape[-1] != 1):
            a = a[..., None]
        if a.shape[-1] != self.n:
            raise InputError(
                f"lambda must have {self.n} entries per condition, got shape {a.shape}"
            )
        if not np.all(np.isfinite(a)):
            raise InputError("lambda must be finite")
        return a

    def gain(self, lam: ArrayLike) -> NDArray[np.float64]:
        """The control gain L' = diag(lambda) [1_n, rho 1_n], Nm/deg; shape (*batch, n, 2n).

        Parameters
        ----------
        lam : array_like, shape (*batch, n), or (*batch,) for n = 1
            Impedance parameters lambda, dimensionless.

        Returns
        -------
        ndarray, shape (*batch, n, 2n)
            L', Nm/deg (position block) and Nm s/deg (velocity block).
        """
        a = self.as_lambda(lam)
        n = self.n
        basis = np.hstack([np.eye(n), self.rho_s * np.eye(n)])  # (n, 2n)
        return a[..., :, None] * basis

    def closed_loop(self, lam: ArrayLike) -> NDArray[np.float64]:
        """Abar = A - B H - B L' (eq_closedsys); shape (*batch, 2n, 2n).

        Parameters
        ----------
        lam : array_like, shape (*batch, n), or (*batch,) for n = 1
            Impedance parameters lambda, dimensionless.

        Returns
        -------
        ndarray, shape (*batch, 2n, 2n)
            The closed-loop matrix Abar, 1/s and 1/s^2.
        """
        Lt = self.gain(lam)
        return self.A - self.B @ self.H - self.B @ Lt


@functools.lru_cache(maxsize=64)
def _one_joint_agent(agent: AgentParams) -> LinearAgent:
    """:meth:`LinearAgent.from_params`, built once per parameter set (matrices read-only)."""
    made = LinearAgent.from_matrices(
        inertia_kgm2=agent.inertia_kgm2,
        stiffness_Nm_per_rad=agent.stiffness_Nm_per_rad,
        damping_Nms_per_rad=agent.damping_Nms_per_rad,
        coupling_stiffness_Nm_per_rad=agent.coupling_stiffness_Nm_per_rad,
        coupling_damping_Nms_per_rad=agent.coupling_damping_Nms_per_rad,
        rho_s=agent.rho_s,
        n=1,
    )
    for m in (made.A, made.B, made.H):
        m.setflags(write=False)
    return made


@dataclass(frozen=True, eq=False)
class NoiseModel:
    """Noise of one or a batch of conditions, per joint, position components in degrees.

    Each array has shape ``(*batch, n)`` (or broadcasts to it). Velocity components of
    nu and mu are zero-mean and noiseless (SPEC §2).

    Attributes
    ----------
    own_bias_deg, own_std_deg : ndarray
        delta_nu, sigma_nu (position), deg.
    partner_bias_deg, partner_std_deg : ndarray
        delta_mu, sigma_mu (position), deg.
    motor_std_Nm : ndarray
        sigma_zeta, Nm.
    """

    own_bias_deg: NDArray[np.float64]
    own_std_deg: NDArray[np.float64]
    partner_bias_deg: NDArray[np.float64]
    partner_std_deg: NDArray[np.float64]
    motor_std_Nm: NDArray[np.float64]

    @classmethod
    def from_params(cls, noise: NoiseParams) -> NoiseModel:
        """The one-joint noise of :class:`~soie.params.NoiseParams`.

        Parameters
        ----------
        noise : NoiseParams
            One noise condition (biases and standard deviations in deg, motor noise in Nm).

        Returns
        -------
        NoiseModel
            The noise with each array of shape (1,).
        """
        return cls.create(
            own_bias_deg=noise.own_bias_deg,
            own_std_deg=noise.own_std_deg,
            partner_bias_deg=noise.partner_bias_deg,
            partner_std_deg=noise.partner_std_deg,
            motor_std_Nm=noise.motor_std_Nm,
        )

    @classmethod
    def create(
        cls,
        *,
        own_bias_deg: ArrayLike = 0.0,
        own_std_deg: ArrayLike = 0.05,
        partner_bias_deg: ArrayLike = 0.0,
        partner_std_deg: ArrayLike = 0.05,
        motor_std_Nm: ArrayLike = 0.0,
    ) -> NoiseModel:
        """Validated construction; scalars are read as one joint.

        Parameters
        ----------
        own_bias_deg, own_std_deg : array_like, shape (*batch, n)
            delta_nu and sigma_nu of the own position sensing noise, deg.
        partner_bias_deg, partner_std_deg : array_like, shape (*batch, n)
            delta_mu and sigma_mu of the haptic noise (the partner's error), deg.
        motor_std_Nm : array_like, shape (*batch, n)
            sigma_zeta of the motor noise, Nm.

        Returns
        -------
        NoiseModel
            The noise; each scalar becomes shape (1,). A non-finite value or a negative
            standard deviation raises :class:`~soie.InputError`.
        """
        vals = {}
        for name, v in (
            ("own_bias_deg", own_bias_deg),
            ("own_std_deg", own_std_deg),
            ("partner_bias_deg", partner_bias_deg),
            ("partner_std_deg", partner_std_deg),
            ("motor_std_Nm", motor_std_Nm),
        ):
            a = np.asarray(v, dtype=float)
            if a.ndim == 0:
                a = a[None]
            if not np.all(np.isfinite(a)):
                raise InputError(f"{name} must be finite")
            if name.endswith("std_deg") or name.endswith("std_Nm"):
                if np.any(a < 0):
                    raise InputError(f"{name} must be >= 0: a standard deviation is never negative")
            vals[name] = a
        return cls(**vals)

    def torque_moments(
        self, agent: LinearAgent, lam: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Mean and covariance of the held torque noise s = -L' nu + H mu + zeta.

        Parameters
        ----------
        agent : LinearAgent
            The agent whose gain L' and connection H map the sensing noise to torque.
        lam : array_like, shape (*batch, n), or (*batch,) for n = 1
            Impedance parameters lambda, dimensionless; broadcast with the noise arrays.

        Returns
        -------
        mean : ndarray, shape (*batch, n)
            E[s] = -L' delta_nu + H delta_mu, Nm (eq_mean's input).
        cov : ndarray, shape (*batch, n, n)
            Var(s) = L' Sigma_nu L'^T + H Sigma_mu H^T + Sigma_zeta, Nm^2.
        """
        n = agent.n
        Lt = agent.gain(lam)  # (*b, n, 2n)
        Lp = Lt[..., :, :n]  # position block of L'
        Hp = agent.H[:, :n]
        mean = -np.einsum("...ij,...j->...i", Lp, self.own_bias_deg) + np.einsum(
            "ij,...j->...i", Hp, self.partner_bias_deg
        )
        s_nu = Lp * self.own_std_deg[..., None, :]
        s_mu = Hp * self.partner_std_deg[..., None, :]
        cov = (
            s_nu @ np.swapaxes(s_nu, -1, -2)
            + s_mu @ np.swapaxes(s_mu, -1, -2)
            + (self.motor_std_Nm**2)[..., :, None] * np.eye(n)
        )
        return mean, cov
