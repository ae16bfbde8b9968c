"""The SOIE cost Jbar (eq_cost_deterministic as the Methods sum it, SPEC §2).

``Jbar(lambda) = sum_{i=1..N} [m_i' Q m_i + R |lambda|^2 + tr(Q P_i)] + m_N' Q_T m_N
+ tr(Q_T P_N)``, with (m_i, P_i) after step i, state in degrees.

Since ``m' Q m + tr(Q P) = tr(Q M)`` with the second moment ``M = P + m m'``, and for a
constant lambda the map of y = (vec M, m, 1) is linear, ``y+ = T y``, the whole sum is
``c' (T + T^2 + ... + T^N) y_0``. :func:`exact_cost` evaluates the power sum by repeated
doubling, O(log N) small matrix products batched over lambda and conditions, instead of a
per-step loop.

With a Gauss-Markov sensing disturbance (:mod:`soie.disturbance`) the state is augmented
to X = [z; d_own; d_partner] (:func:`soie.moments.augmented_step`) and y = (vec M_X, m_X,
1); the cost still sums tr(Q M) over the z block only.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie.disturbance import GaussMarkov
from soie.model import LinearAgent, NoiseModel
from soie.moments import augmented_initial, augmented_step, discrete_step
from soie.params import CostParams

__all__ = ["cost_from_moments", "effort_term", "exact_cost", "transition", "weight_matrices"]


def weight_matrices(
    cost: CostParams, n: int = 1
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Q and Q_T for n joints (the same weights on every joint), shape (2n, 2n) each.

    Parameters
    ----------
    cost : CostParams
        The position and velocity weights, running and terminal.
    n : int, optional
        Number of joints; 1 by default.

    Returns
    -------
    Q, Q_T : ndarray, shape (2n, 2n)
        Diagonal running and terminal weights, 1/deg^2 (position) and s^2/deg^2
        (velocity).
    """
    q = np.concatenate([np.full(n, cost.q_position), np.full(n, cost.q_velocity)])
    qt = np.concatenate(
        [np.full(n, cost.q_terminal_position), np.full(n, cost.q_terminal_velocity)]
    )
    return np.diag(q), np.diag(qt)


def effort_term(lam: NDArray[np.float64], cost: CostParams) -> NDArray[np.float64]:
    """R |lambda|^2 summed over the N steps; ``lam`` of shape (*batch, n).

    Parameters
    ----------
    lam : ndarray, shape (*batch, n)
        Impedance parameters lambda, dimensionless.
    cost : CostParams
        The effort weight R and the number of steps N.

    Returns
    -------
    ndarray, shape (*batch,)
        ``N R sum_j lambda_j^2``, dimensionless.
    """
    return cost.n_steps * cost.effort_weight * np.sum(lam**2, axis=-1)


def cost_from_moments(
    mean: ArrayLike, cov: ArrayLike, lam: ArrayLike, cost: CostParams, *, n: int = 1
) -> NDArray[np.float64]:
    """Jbar from mean and covariance trajectories.

    Parameters
    ----------
    mean : array_like, shape (*batch, N + 1, 2n)
        m_0 ... m_N (index 0, the initial state, is not summed), deg.
    cov : array_like, shape (*batch, N + 1, 2n, 2n)
        P_0 ... P_N, deg^2.
    lam : array_like, shape (*batch,) or (*batch, n)
        Impedance parameters.
    cost : CostParams
        Weights and grid.
    n : int, optional
        Number of joints; 1 by default.

    Returns
    -------
    ndarray, shape (*batch,)
        Jbar, dimensionless (deg^2-weighted).
    """
    m = np.asarray(mean, dtype=float)
    P = np.asarray(cov, dtype=float)
    a = np.asarray(lam, dtype=float)
    if n == 1 and (a.ndim == 0 or a.shape[-1] != 1):
        a = a[..., None]
    Q, QT = weight_matrices(cost, n)
    run = np.einsum("...ti,ij,...tj->...", m[..., 1:, :], Q, m[..., 1:, :]) + np.einsum(
        "ij,...tji->...", Q, P[..., 1:, :, :]
    )
    term = np.einsum("...i,ij,...j->...", m[..., -1, :], QT, m[..., -1, :]) + np.einsum(
        "ij,...ji->...", QT, P[..., -1, :, :]
    )
    return np.asarray(run + term + effort_term(a, cost))


def transition(
    Phi: NDArray[np.float64], g: NDArray[np.float64], W: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The linear one-step map of the first and second moments, ``y+ = T y``.

    With the step ``x+ = Phi x + w``, ``E[w] = g`` and ``Cov[w] = W``, the second moment
    ``M = P + m m'`` and the mean m move together linearly: ``y = (vec M, m, 1)`` (row-major
    vec) obeys ``y+ = T y``.

    Parameters
    ----------
    Phi : ndarray, shape (*batch, d, d)
        State transition of one step (d = 2n: positions in deg, velocities in deg/s).
    g : ndarray, shape (*batch, d)
        Mean of the held noise's contribution over the step, deg and deg/s.
    W : ndarray, shape (*batch, d, d)
        Its covariance, same units squared.

    Returns
    -------
    ndarray, shape (*batch, d^2 + d + 1, d^2 + d + 1)
        T; its blocks map those of y (the state's units squared, the state's units, 1)
        onto each other.
    """
    *batch, d, _ = Phi.shape
    k = d * d
    T = np.zeros((*batch, k + d + 1, k + d + 1))
    # vec(Phi M Phi') = (Phi kron Phi) vec(M) for a row-major vec.
    T[..., :k, :k] = np.einsum("...ik,...jl->...ijkl", Phi, Phi).reshape(*batch, k, k)
    # vec(Phi m g' + g m' Phi'): coefficient of m_k at (i, j) is Phi_ik g_j + g_i Phi_jk.
    cross = np.einsum("...ik,...j->...ijk", Phi, g) + np.einsum("...i,...jk->...ijk", g, Phi)
    T[..., :k, k : k + d] = cross.reshape(*batch, k, d)
    T[..., :k, -1] = (np.einsum("...i,...j->...ij", g, g) + W).reshape(*batch, k)
    T[..., k : k + d, k : k + d] = Phi
    T[..., k : k + d, -1] = g
    T[..., -1, -1] = 1.0
    return T


def _power_and_sum(
    T: NDArray[np.float64], N: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(T^N, T + T^2 + ... + T^N) by binary doubling, batched over leading axes."""
    eye = np.broadcast_to(np.eye(T.shape[-1]), T.shape)
    pow_acc, sum_acc = eye.copy(), np.zeros_like(T)  # the accumulated (T^a, S_a), a = 0
    pow_k, sum_k = T, T  # (T^k, S_k) for k = 1, 2, 4, ...
    while N:
        if N & 1:
            # S_{a+k} = S_a + T^a S_k, T^{a+k} = T^a T^k
            sum_acc = sum_acc + pow_acc @ sum_k
            pow_acc = pow_acc @ pow_k
        N >>= 1
        if N:
            sum_k = sum_k + pow_k @ sum_k
            pow_k = pow_k @ pow_k
    return pow_acc, sum_acc


def exact_cost(
    agent: LinearAgent,
    noise: NoiseModel,
    cost: CostParams,
    lam: ArrayLike,
    *,
    m0: ArrayLike | None = None,
    P0: ArrayLike | None = None,
    disturbance: GaussMarkov | None = None,
) -> NDArray[np.float64]:
    """Exact Jbar for a batch of lambda (and of noise conditions), no per-step loop.

    Parameters
    ----------
    agent : LinearAgent
        The closed loop.
    noise : NoiseModel
        Condition(s); its batch shape broadcasts with ``lam``'s.
    cost : CostParams
        Weights, horizon and step.
    lam : array_like, shape (*batch,) or (*batch, n)
        Impedance parameters.
    m0, P0 : array_like, optional
        Initial mean (2n,) and covariance (2n, 2n); zero by default.
    disturbance : GaussMarkov, optional
        A Gauss-Markov sensing disturbance, arrays broadcast with the batch: the state is
        augmented with it (started stationary, uncorrelated with z). None, or stds of 0
        everywhere: today's white-noise cost, the same bits.

    Returns
    -------
    ndarray, shape (*batch,)
        Jbar, dimensionless (deg^2-weighted).
    """
    a = agent.as_lambda(lam)
    n = agent.n
    if disturbance is not None and not disturbance.is_zero:
        return _disturbed_cost(agent, noise, cost, a, m0, P0, disturbance)
    Phi, G = discrete_step(agent, a, cost.dt_s)
    s_mean, s_cov = noise.torque_moments(agent, a)
    g = np.einsum("...ij,...j->...i", G, s_mean)
    W = G @ s_cov @ np.swapaxes(G, -1, -2)
    batch = np.broadcast_shapes(Phi.shape[:-2], g.shape[:-1], W.shape[:-2])
    d = 2 * n
    Phi = np.broadcast_to(Phi, (*batch, d, d))
    g = np.broadcast_to(g, (*batch, d))
    W = np.broadcast_to(W, (*batch, d, d))
    T = transition(Phi, g, W)
    TN, SN = _power_and_sum(T, cost.n_steps)
    m_init = np.zeros(d) if m0 is None else np.asarray(m0, dtype=float)
    P_init = np.zeros((d, d)) if P0 is None else np.asarray(P0, dtype=float)
    y0 = np.concatenate([(P_init + np.outer(m_init, m_init)).ravel(), m_init, [1.0]])
    Q, QT = weight_matrices(cost, n)
    c = np.concatenate([Q.ravel(), np.zeros(d + 1)])
    cT = np.concatenate([QT.ravel(), np.zeros(d + 1)])
    run = np.einsum("k,...kl,l->...", c, SN, y0)
    term = np.einsum("k,...kl,l->...", cT, TN, y0)
    a_b = np.broadcast_to(a, (*batch, n))
    return np.asarray(run + term + effort_term(a_b, cost))


def _disturbed_cost(
    agent: LinearAgent,
    noise: NoiseModel,
    cost: CostParams,
    a: NDArray[np.float64],
    m0: ArrayLike | None,
    P0: ArrayLike | None,
    disturbance: GaussMarkov,
) -> NDArray[np.float64]:
    """:func:`exact_cost` of the state augmented with the disturbance (z block summed)."""
    n = agent.n
    Phi, g, W = augmented_step(agent, noise, a, cost.dt_s, disturbance)
    batch, d, D = g.shape[:-1], 2 * n, g.shape[-1]
    T = transition(Phi, g, W)
    TN, SN = _power_and_sum(T, cost.n_steps)
    m_init, P_init = augmented_initial(disturbance, batch, n, m0, P0)
    second = P_init + m_init[..., :, None] * m_init[..., None, :]
    y0 = np.concatenate([second.reshape(*batch, D * D), m_init, np.ones((*batch, 1))], axis=-1)
    Q, QT = weight_matrices(cost, n)
    # Q on the z block of M_X, zero on the d blocks: the disturbance is no error itself.
    QX = np.zeros((D, D))
    QX[:d, :d] = Q
    QTX = np.zeros((D, D))
    QTX[:d, :d] = QT
    c = np.concatenate([QX.ravel(), np.zeros(D + 1)])
    cT = np.concatenate([QTX.ravel(), np.zeros(D + 1)])
    run = np.einsum("k,...kl,...l->...", c, SN, y0)
    term = np.einsum("k,...kl,...l->...", cT, TN, y0)
    a_b = np.broadcast_to(a, (*batch, n))
    return np.asarray(run + term + effort_term(a_b, cost))
