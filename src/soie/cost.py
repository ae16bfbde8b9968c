"""The SOIE cost Jbar (eq_cost_deterministic as the Methods sum it, SPEC §2).

``Jbar(lambda) = sum_{i=1..N} [m_i' Q m_i + R |lambda|^2 + tr(Q P_i)] + m_N' Q_T m_N
+ tr(Q_T P_N)``, with (m_i, P_i) after step i, state in degrees.

Since ``m' Q m + tr(Q P) = tr(Q M)`` with the second moment ``M = P + m m'``, and for a
constant lambda the map of y = (vec M, m, 1) is linear, ``y+ = T y``, the whole sum is
``c' (T + T^2 + ... + T^N) y_0``. :func:`exact_cost` evaluates it in closed form, from
``Phi^N`` and Stein-equation solves (:func:`soie.power_sums.closed_form_cost`), batched over
lambda and conditions, and by repeated doubling (O(log N) products of T) where those solves
are ill-conditioned (lambda near 0) or when asked (``solver="doubling"``, the reference).

With a Gauss-Markov sensing disturbance (:mod:`soie.disturbance`) the state is augmented
to X = [z; d_own; d_partner] (:func:`soie.moments.augmented_step`) and y = (vec M_X, m_X,
1); the cost still sums tr(Q M) over the z block only.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie.cost_1joint import one_joint_cost, one_joint_matrices
from soie.disturbance import GaussMarkov
from soie.model import LinearAgent, NoiseModel
from soie.moments import augmented_initial, augmented_step, step_moments
from soie.params import CostParams
from soie.power_sums import affine_cost, transition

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


def exact_cost(
    agent: LinearAgent,
    noise: NoiseModel,
    cost: CostParams,
    lam: ArrayLike,
    *,
    m0: ArrayLike | None = None,
    P0: ArrayLike | None = None,
    disturbance: GaussMarkov | None = None,
    solver: str = "closed",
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
        everywhere: the white-noise cost.
    solver : {"closed", "doubling"}
        ``"closed"`` (default): the closed form of :mod:`soie.power_sums`, doubling where
        its solves are ill-conditioned; ``"doubling"``: binary doubling of the moment map
        for every item, the reference the closed form agrees with to rtol 1e-10.

    Returns
    -------
    ndarray, shape (*batch,)
        Jbar, dimensionless (deg^2-weighted).
    """
    if solver not in ("closed", "doubling"):
        raise InputError(f"unknown solver {solver!r}: use 'closed' or 'doubling'")
    a = agent.as_lambda(lam)
    n = agent.n
    d = 2 * n
    if n == 1 and solver == "closed" and (disturbance is None or disturbance.is_zero):
        batch = np.broadcast_shapes(
            a.shape[:-1], agent.A.shape[:-2], *(x.shape[:-1] for x in _noise_arrays(noise))
        )
        value = one_joint_cost(
            agent,
            noise,
            cost,
            a,
            None if m0 is None else np.asarray(m0, dtype=float),
            None if P0 is None else np.asarray(P0, dtype=float),
        )
        return np.asarray(value + effort_term(np.broadcast_to(a, (*batch, n)), cost))
    Q, QT = weight_matrices(cost, n)
    if disturbance is not None and not disturbance.is_zero:
        step = (
            one_joint_matrices(agent, a[..., 0], cost.dt_s)
            if n == 1 and solver == "closed"
            else None
        )
        Phi, g, W = augmented_step(agent, noise, a, cost.dt_s, disturbance, step=step)
        batch, D = g.shape[:-1], g.shape[-1]
        m_init, P_init = augmented_initial(disturbance, batch, n, m0, P0)
        # Q on the z block of M_X, zero on the d blocks: the disturbance is no error itself.
        QX = np.zeros((D, D))
        QX[:d, :d] = Q
        QTX = np.zeros((D, D))
        QTX[:d, :d] = QT
        Q, QT = QX, QTX
    else:
        Phi, g, W = step_moments(agent, noise, a, cost.dt_s)
        batch = g.shape[:-1]
        m_init = np.zeros(d) if m0 is None else np.asarray(m0, dtype=float)
        P_init = np.zeros((d, d)) if P0 is None else np.asarray(P0, dtype=float)
    value = affine_cost(Phi, g, W, cost.n_steps, m_init, P_init, Q, QT, solver=solver)
    a_b = np.broadcast_to(a, (*batch, n))
    return np.asarray(value + effort_term(a_b, cost))


def _noise_arrays(noise: NoiseModel) -> tuple[NDArray[np.float64], ...]:
    """The five arrays of a noise model."""
    return (
        noise.own_bias_deg,
        noise.own_std_deg,
        noise.partner_bias_deg,
        noise.partner_std_deg,
        noise.motor_std_Nm,
    )
