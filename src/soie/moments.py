"""Exact propagation of the mean and covariance of the tracking error (SPEC §2).

The noise is one Gaussian sample per step of dt, held over the step (zero-order hold),
so the discrete model is exact, not an approximation of eq_mean:

``m+ = Phi m + G E[s]``, ``P+ = Phi P Phi' + G Var(s) G'``,
``Phi = e^{Abar dt}``, ``G = int_0^dt e^{Abar s} ds B``,

both from one matrix exponential of the augmented matrix [[Abar, B], [0, 0]] dt.
Everything is batched: a whole lambda grid (and a grid of noise conditions) is one call.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie.disturbance import GaussMarkov
from soie.model import LinearAgent, NoiseModel

__all__ = [
    "Moments",
    "SteadyState",
    "augmented_initial",
    "augmented_step",
    "discrete_step",
    "expm_batched",
    "propagate",
    "steady_state",
    "step_moments",
]


def discrete_step(
    agent: LinearAgent, lam: ArrayLike, dt_s: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Zero-order-hold discretisation of the closed loop for a batch of lambda.

    Parameters
    ----------
    agent : LinearAgent
        The closed loop, state in degrees.
    lam : array_like, shape (*batch, n), or (*batch,) for n = 1
        Impedance parameters lambda, dimensionless.
    dt_s : float
        Step of the hold, s.

    Returns
    -------
    Phi : ndarray, shape (*batch, 2n, 2n)
        e^{Abar dt}.
    G : ndarray, shape (*batch, 2n, n)
        int_0^dt e^{Abar s} ds B: the response to a torque held over the step, deg per Nm.
    """
    Abar = agent.closed_loop(lam)
    d, n = agent.B.shape
    batch = Abar.shape[:-2]
    # exp([[X, cY], [0, 0]]) = [[e^X, c F(X) Y], [0, 1]] is linear in the upper-right
    # block, so B is scaled to unit size first: it keeps the norm (and the squarings) small.
    scale = float(np.max(np.abs(agent.B))) or 1.0
    aug = np.zeros((*batch, d + n, d + n))
    aug[..., :d, :d] = Abar * dt_s
    aug[..., :d, d:] = agent.B * (dt_s / scale)
    E = expm_batched(aug)
    return E[..., :d, :d], E[..., :d, d:] * scale


def step_moments(
    agent: LinearAgent, noise: NoiseModel, lam: ArrayLike, dt_s: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """One step of the discrete moments: ``m+ = Phi m + g``, ``P+ = Phi P Phi' + W``.

    All three are broadcast (read-only views) to the common batch shape of ``lam`` and
    ``noise``.

    Parameters
    ----------
    agent : LinearAgent
        The closed loop, state in degrees.
    noise : NoiseModel
        Noise condition(s); the batch shape broadcasts with ``lam``'s.
    lam : array_like, shape (*batch, n), or (*batch,) for n = 1
        Impedance parameters lambda, dimensionless.
    dt_s : float
        Step of the hold, s.

    Returns
    -------
    Phi : ndarray, shape (*batch, 2n, 2n)
        e^{Abar dt} (:func:`discrete_step`), dimensionless.
    g : ndarray, shape (*batch, 2n)
        G E[s], the mean added per step, deg.
    W : ndarray, shape (*batch, 2n, 2n)
        G Var(s) G', the covariance added per step, deg^2.
    """
    Phi, G = discrete_step(agent, lam, dt_s)
    s_mean, s_cov = noise.torque_moments(agent, lam)
    g = np.einsum("...ij,...j->...i", G, s_mean)
    W = G @ s_cov @ np.swapaxes(G, -1, -2)
    batch = np.broadcast_shapes(Phi.shape[:-2], g.shape[:-1], W.shape[:-2])
    d = Phi.shape[-1]
    Phi = np.broadcast_to(Phi, (*batch, d, d))
    g = np.broadcast_to(g, (*batch, d))
    W = np.broadcast_to(W, (*batch, d, d))
    return Phi, g, W


def augmented_step(
    agent: LinearAgent,
    noise: NoiseModel,
    lam: ArrayLike,
    dt_s: float,
    disturbance: GaussMarkov,
    *,
    step: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """One step of the moments of X = [z; d_own; d_partner] with a Gauss-Markov disturbance.

    ``X+ = Phi_X X + w``, with (n joints, d = 2n; a channel whose std is 0 across the whole
    batch is left out of X, its rows and columns being zero)::

        Phi_X = [[Phi, -G L'_pos, G H_pos],
                 [0,   diag(a_own), 0     ],
                 [0,   0,  diag(a_partner)]]

    the signs of :meth:`~soie.model.NoiseModel.torque_moments` (``-L' nu + H mu``), the mean
    of w ``(g, 0, 0)`` and its covariance ``blockdiag(W, diag(q_own^2), diag(q_partner^2))``
    (:meth:`~soie.disturbance.GaussMarkov.coefficients`). The disturbance is held over the
    step like the white noise: its value at the start of a step drives the whole step. The
    sign of a channel does not change the moments of z (it flips only the z-d cross
    covariance), so the plant reading, whose own channel enters with ``+L'``, shares them.

    Parameters
    ----------
    agent : LinearAgent
        The closed loop, state in degrees.
    noise : NoiseModel
        The white noise and biases; batch shape broadcasts with ``lam``'s.
    lam : array_like, shape (*batch, n), or (*batch,) for n = 1
        Impedance parameters lambda, dimensionless.
    dt_s : float
        Step of the hold, s.
    disturbance : GaussMarkov
        The disturbance; arrays broadcast to (*batch, n).
    step : tuple of ndarray, optional
        ``(Phi, G)`` of the closed loop, shapes (*batch, 2n, 2n) and (*batch, 2n, n), when
        the caller has them (:func:`soie.cost_1joint.one_joint_step`); by default
        :func:`discrete_step`.

    Returns
    -------
    Phi : ndarray, shape (*batch, D, D)
        Phi_X, D = 2n + n k with k = 1 or 2 channels kept; the z block dimensionless, the
        couplings of z to d in deg (or deg/s) per deg.
    g : ndarray, shape (*batch, D)
        Mean added per step, deg (z) and 0 (d).
    W : ndarray, shape (*batch, D, D)
        Covariance added per step, deg^2.
    """
    Phi, G = discrete_step(agent, lam, dt_s) if step is None else step
    s_mean, s_cov = noise.torque_moments(agent, lam)
    g = np.einsum("...ij,...j->...i", G, s_mean)
    W = G @ s_cov @ np.swapaxes(G, -1, -2)
    n = agent.n
    d = 2 * n
    Lp = agent.gain(lam)[..., :, :n]  # (*b, n, n), Nm/deg
    Hp = agent.H[:, :n]
    a_o, a_p, q_o, q_p = disturbance.coefficients(dt_s)
    batch = np.broadcast_shapes(
        Phi.shape[:-2],
        g.shape[:-1],
        W.shape[:-2],
        *(x.shape[:-1] for x in (a_o, a_p, q_o, q_p)),
    )
    # Couplings to z of the channels that have a disturbance somewhere in the batch: a
    # channel with std 0 everywhere is left out, which keeps T small (13x13, not 21x21).
    inputs = {"own": (-(G @ Lp), a_o, q_o), "partner": (G @ Hp, a_p, q_p)}
    chans = [inputs[c] for c in _active_channels(disturbance)]
    D = d + n * len(chans)
    PhiX = np.zeros((*batch, D, D))
    PhiX[..., :d, :d] = Phi
    WX = np.zeros((*batch, D, D))
    WX[..., :d, :d] = W
    for j, (coupling, a, q) in enumerate(chans):
        idx = np.arange(d + j * n, d + (j + 1) * n)
        PhiX[..., :d, idx] = coupling
        PhiX[..., idx, idx] = a
        WX[..., idx, idx] = q**2
    gX = np.zeros((*batch, D))
    gX[..., :d] = g
    return PhiX, gX, WX


def _active_channels(disturbance: GaussMarkov) -> list[str]:
    """The channels, own before partner, whose std is nonzero somewhere in the batch."""
    out = []
    if np.any(disturbance.own_std_deg):
        out.append("own")
    if np.any(disturbance.partner_std_deg):
        out.append("partner")
    return out


def augmented_initial(
    disturbance: GaussMarkov,
    batch: tuple[int, ...],
    n: int,
    m0: ArrayLike | None = None,
    P0: ArrayLike | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Initial mean and covariance of X = [z; d]: d stationary, uncorrelated with z.

    X holds the channels of :func:`augmented_step` (those with a nonzero std), in its order.

    Parameters
    ----------
    disturbance : GaussMarkov
        The disturbance; its stds broadcast to (*batch, n).
    batch : tuple of int
        The batch shape.
    n : int
        Number of joints.
    m0, P0 : array_like, optional
        Initial mean (2n,) and covariance (2n, 2n) of z, deg; zero by default.

    Returns
    -------
    m : ndarray, shape (*batch, D)
        ``(m0, 0, ...)``, deg.
    P : ndarray, shape (*batch, D, D)
        ``blockdiag(P0, diag(sigma_own^2), diag(sigma_partner^2))``, deg^2.
    """
    stds = {"own": disturbance.own_std_deg, "partner": disturbance.partner_std_deg}
    chans = [stds[c] for c in _active_channels(disturbance)]
    d = 2 * n
    D = d + n * len(chans)
    m = np.zeros((*batch, D))
    P = np.zeros((*batch, D, D))
    if m0 is not None:
        m[..., :d] = np.asarray(m0, dtype=float)
    if P0 is not None:
        P[..., :d, :d] = np.asarray(P0, dtype=float)
    for j, std in enumerate(chans):
        idx = np.arange(d + j * n, d + (j + 1) * n)
        P[..., idx, idx] = std**2
    return m, P


def expm_batched(X: ArrayLike, *, order: int = 14) -> NDArray[np.float64]:
    """Matrix exponential of a stack of small matrices, shape (..., k, k).

    Scaling and squaring: X is scaled by 2^-s so that its 1-norm is at most 1/2, the
    Taylor series is summed to ``order`` terms by Horner's rule (truncation error below
    0.5^15/15! ~ 2e-17 relative), then squared s times. numpy's stacked matmul keeps a
    whole lambda grid in a few calls; :func:`scipy.linalg.expm` is the reference it is
    tested against.

    Parameters
    ----------
    X : array_like, shape (..., k, k)
        The matrices (any units that make ``X`` dimensionless, e.g. ``Abar dt``).
    order : int, optional
        Number of Taylor terms; 14 by default.

    Returns
    -------
    ndarray, shape (..., k, k)
        e^X for each matrix of the stack.
    """
    A = np.asarray(X, dtype=float)
    k = A.shape[-1]
    norm = np.max(np.sum(np.abs(A), axis=-2), axis=-1) if A.size else np.zeros(A.shape[:-2])
    s = int(max(0, np.ceil(np.log2(max(float(np.max(norm, initial=0.0)), 1e-300) / 0.5))))
    As = A / (2.0**s)
    eye = np.eye(k)
    E = eye + As / order
    for j in range(order - 1, 0, -1):
        E = eye + (As @ E) / j
    for _ in range(s):
        E = E @ E
    return E


@dataclass(frozen=True, eq=False)
class Moments:
    """Mean and covariance trajectories of the tracking error.

    Attributes
    ----------
    time_s : ndarray, shape (N + 1,)
        Times of the samples, s; index 0 is the initial state.
    mean : ndarray, shape (*batch, N + 1, 2n)
        m_i, deg and deg/s.
    cov : ndarray, shape (*batch, N + 1, 2n, 2n)
        P_i, deg^2 (and deg^2/s, deg^2/s^2).
    """

    time_s: NDArray[np.float64]
    mean: NDArray[np.float64]
    cov: NDArray[np.float64]


def propagate(
    agent: LinearAgent,
    noise: NoiseModel,
    lam: ArrayLike,
    *,
    dt_s: float,
    n_steps: int,
    m0: ArrayLike | None = None,
    P0: ArrayLike | None = None,
    disturbance: GaussMarkov | None = None,
) -> Moments:
    """Propagate (m, P) step by step with the exact one-step map.

    Parameters
    ----------
    agent, noise : LinearAgent, NoiseModel
        The closed loop and the noise condition(s); batch shapes broadcast with ``lam``.
    lam : array_like, shape (*batch,) or (*batch, n)
        Impedance parameters.
    dt_s : float
        Step, s.
    n_steps : int
        Number of steps N.
    m0, P0 : array_like, optional
        Initial mean (2n,) and covariance (2n, 2n); zero by default (SPEC §2).
    disturbance : GaussMarkov, optional
        A Gauss-Markov sensing disturbance (:func:`augmented_step`), started stationary
        and uncorrelated with z. None (default): today's white-noise model.

    Returns
    -------
    Moments
        Mean and covariance of z at the N + 1 times 0, dt, ..., N dt.
    """
    if disturbance is not None:
        return _propagate_disturbed(agent, noise, lam, dt_s, n_steps, m0, P0, disturbance)
    Phi, g, W = step_moments(agent, noise, lam, dt_s)
    batch, d = g.shape[:-1], g.shape[-1]
    PhiT = np.swapaxes(Phi, -1, -2)
    mean = np.empty((*batch, n_steps + 1, d))
    cov = np.empty((*batch, n_steps + 1, d, d))
    mean[..., 0, :] = 0.0 if m0 is None else np.asarray(m0, dtype=float)
    cov[..., 0, :, :] = 0.0 if P0 is None else np.asarray(P0, dtype=float)
    m = mean[..., 0, :]
    P = cov[..., 0, :, :]
    for i in range(1, n_steps + 1):
        m = np.einsum("...ij,...j->...i", Phi, m) + g
        P = Phi @ P @ PhiT + W
        mean[..., i, :] = m
        cov[..., i, :, :] = P
    return Moments(time_s=np.arange(n_steps + 1, dtype=float) * dt_s, mean=mean, cov=cov)


def _propagate_disturbed(
    agent: LinearAgent,
    noise: NoiseModel,
    lam: ArrayLike,
    dt_s: float,
    n_steps: int,
    m0: ArrayLike | None,
    P0: ArrayLike | None,
    disturbance: GaussMarkov,
) -> Moments:
    """:func:`propagate` of the augmented state; the z blocks are kept."""
    Phi, g, W = augmented_step(agent, noise, lam, dt_s, disturbance)
    batch = g.shape[:-1]
    d = 2 * agent.n
    m, P = augmented_initial(disturbance, batch, agent.n, m0, P0)
    PhiT = np.swapaxes(Phi, -1, -2)
    mean = np.empty((*batch, n_steps + 1, d))
    cov = np.empty((*batch, n_steps + 1, d, d))
    mean[..., 0, :] = m[..., :d]
    cov[..., 0, :, :] = P[..., :d, :d]
    for i in range(1, n_steps + 1):
        m = np.einsum("...ij,...j->...i", Phi, m) + g
        P = Phi @ P @ PhiT + W
        mean[..., i, :] = m[..., :d]
        cov[..., i, :, :] = P[..., :d, :d]
    return Moments(time_s=np.arange(n_steps + 1, dtype=float) * dt_s, mean=mean, cov=cov)


@dataclass(frozen=True, eq=False)
class SteadyState:
    """The stationary mean and covariance of the discrete model, where one exists.

    Attributes
    ----------
    mean : ndarray, shape (*batch, 2n)
        m_inf = (1 - Phi)^-1 G E[s], deg.
    cov : ndarray, shape (*batch, 2n, 2n)
        P_inf solving P = Phi P Phi' + G Var(s) G' (discrete Lyapunov), deg^2.
    stable : ndarray of bool, shape (*batch,)
        Spectral radius of Phi below 1; where False, mean and cov are NaN.
    """

    mean: NDArray[np.float64]
    cov: NDArray[np.float64]
    stable: NDArray[np.bool_]


def steady_state(
    agent: LinearAgent, noise: NoiseModel, lam: ArrayLike, *, dt_s: float
) -> SteadyState:
    """Stationary moments by one batched linear solve of the discrete Lyapunov equation.

    vec(P) = (1 - Phi kron Phi)^-1 vec(W), solved for the whole batch at once; it agrees
    with :func:`scipy.linalg.solve_discrete_lyapunov` item by item (tested).

    Parameters
    ----------
    agent : LinearAgent
        The closed loop, state in degrees.
    noise : NoiseModel
        The noise condition(s); batch shapes broadcast with ``lam``.
    lam : array_like, shape (*batch, n), or (*batch,) for n = 1
        Impedance parameters lambda, dimensionless.
    dt_s : float
        Step of the discrete model, s.

    Returns
    -------
    SteadyState
        Stationary mean and covariance; NaN where the loop is not stable.
    """
    Phi, g, W = step_moments(agent, noise, lam, dt_s)
    batch, d = g.shape[:-1], g.shape[-1]
    radius = np.max(np.abs(np.linalg.eigvals(Phi)), axis=-1)
    # A margin keeps (1 - Phi kron Phi) away from singular for marginally stable loops.
    stable = radius < 1.0 - 1e-12
    kron = np.einsum("...ik,...jl->...ijkl", Phi, Phi).reshape(*batch, d * d, d * d)
    eye2 = np.eye(d * d)
    eye = np.eye(d)
    safe_kron = np.where(stable[..., None, None], kron, 0.0)
    safe_phi = np.where(stable[..., None, None], Phi, 0.0)
    vecP = np.linalg.solve(eye2 - safe_kron, W.reshape(*batch, d * d, 1))[..., 0]
    mean = np.linalg.solve(eye - safe_phi, g[..., None])[..., 0]
    cov = vecP.reshape(*batch, d, d)
    cov = 0.5 * (cov + np.swapaxes(cov, -1, -2))
    nan = np.nan
    return SteadyState(
        mean=np.where(stable[..., None], mean, nan),
        cov=np.where(stable[..., None, None], cov, nan),
        stable=stable,
    )
