"""The exact cost of a time-varying impedance schedule and its adjoint gradient (SPEC §3).

The paper fixes lambda within a trial and names continuous impedance adjustment as future
work. Here lambda(t) is piecewise linear on K knots over [0, T] (20-40 in practice), and the
cost is the Methods' sum over the exact one-step map with lambda_k = lambda(t_k) held over
step k (t_k = k dt, k = 0 ... N - 1):

``m_{k+1} = Phi_k m_k + G_k E[s_k]``, ``P_{k+1} = Phi_k P_k Phi_k' + G_k Var(s_k) G_k'``,
``Jbar = sum_{i=1..N} [m_i' Q m_i + tr(Q P_i)] + m_N' Q_T m_N + tr(Q_T P_N) + R sum_k lambda_k^2``,

``Phi_k = e^{Abar(lambda_k) dt}``, ``G_k = int_0^dt e^{Abar(lambda_k) s} ds B``. For a constant
schedule this is exactly :func:`soie.cost.exact_cost` (tested).

Gradient (hand-derived adjoint)
-------------------------------
In the augmented second moment ``y = (vec M, m, 1)``, ``M = P + m m'``, one step is linear,
``y_{k+1} = T_k y_k`` (:func:`soie.cost.transition` of (Phi_k, g_k, W_k) with
``g_k = G_k E[s_k]``, ``W_k = G_k Var(s_k) G_k'``), and the error part of Jbar is
``sum_i c' y_i + c_T' y_N``. The adjoint ``a_i = dJ/dy_i`` runs backwards:
``a_N = c + c_T``, ``a_i = c + T_i' a_{i+1}``. With ``A = mat(a_{k+1})_M`` (symmetric) and
``b = (a_{k+1})_m``, the sensitivities of step k are

``dJ/dPhi_k = 2 A Phi M_k + 2 A g m_k' + b m_k'``, ``dJ/dg_k = 2 A (Phi m_k + g) + b``,
``dJ/dW_k = A``,

and ``dJ/dlambda_k = <dJ/dPhi_k, Phi'> + <dJ/dg_k, G' E[s] + G E[s]'> + <A, G' S G' + G S' G' +
G S G''> + 2 R lambda_k`` (primes: d/dlambda_k). ``E[s] = -lambda delta_nu + h delta_mu`` is
linear and ``Var(s) = lambda^2 sigma_nu^2 + ...`` quadratic in lambda. ``Phi'`` and ``G'`` are
the Fréchet derivative of the augmented exponential ``exp([[Abar dt, B dt], [0, 0]])`` in
the direction ``[[dAbar/dlambda dt, 0], [0, 0]]``, read off the upper-right block of the
exponential of ``[[X, E], [0, X]]`` (Van Loan's block trick; tested against
:func:`scipy.linalg.expm_frechet`). The knot gradient is ``B_interp' dJ/dlambda``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie.cost import transition, weight_matrices
from soie.model import LinearAgent, NoiseModel
from soie.moments import discrete_step, expm_batched
from soie.params import CostParams

__all__ = [
    "SPACINGS",
    "discrete_step_derivative",
    "interpolation_matrix",
    "knot_grid",
    "stage_costs",
    "time_varying_cost",
]

#: Knot placements: uniform, or cosine-spaced (denser near t = 0 and t = T, where the
#: transients of the mean and the end of the horizon are).
SPACINGS = ("cosine", "uniform")

Spacing = Literal["cosine", "uniform"]


def knot_grid(
    horizon_s: float, n_knots: int = 30, spacing: Spacing = "cosine"
) -> NDArray[np.float64]:
    """Knot times over [0, T], s; shape (n_knots,), first 0 and last T.

    Parameters
    ----------
    horizon_s : float
        T, s.
    n_knots : int
        K >= 2.
    spacing : {"cosine", "uniform"}
        ``"cosine"``: ``t_j = T (1 - cos(pi j / (K - 1))) / 2``; ``"uniform"``: equal steps.

    Returns
    -------
    ndarray, shape (n_knots,)
    """
    if not (isinstance(n_knots, int | np.integer) and n_knots >= 2):
        raise InputError(f"the schedule needs at least 2 knots, got {n_knots!r}")
    if not (math.isfinite(horizon_s) and horizon_s > 0):
        raise InputError(f"horizon must be > 0, got {horizon_s!r}")
    u = np.linspace(0.0, 1.0, int(n_knots))
    if spacing == "cosine":
        u = 0.5 * (1.0 - np.cos(np.pi * u))
    elif spacing != "uniform":
        raise InputError(f"knot spacing must be one of {', '.join(SPACINGS)}, got {spacing!r}")
    t = horizon_s * u
    t[0], t[-1] = 0.0, float(horizon_s)
    return t


def interpolation_matrix(knots_s: ArrayLike, times_s: ArrayLike) -> NDArray[np.float64]:
    """Hat-function matrix B with ``lambda(times) = B @ lambda_knots`` (piecewise linear).

    Parameters
    ----------
    knots_s : array_like, shape (K,)
        Strictly increasing knot times, s.
    times_s : array_like, shape (N,)
        Evaluation times within [knots[0], knots[-1]], s.

    Returns
    -------
    ndarray, shape (N, K)
        Each row has at most two non-zeros, summing to 1.
    """
    k = np.asarray(knots_s, dtype=float)
    t = np.asarray(times_s, dtype=float)
    if k.ndim != 1 or k.size < 2 or np.any(np.diff(k) <= 0):
        raise InputError("knot times must be 1-D, at least 2, strictly increasing")
    if t.ndim != 1 or np.any(t < k[0] - 1e-12) or np.any(t > k[-1] + 1e-12):
        raise InputError("interpolation times must lie within the knot range")
    j = np.clip(np.searchsorted(k, t, side="right") - 1, 0, k.size - 2)
    w = np.clip((t - k[j]) / (k[j + 1] - k[j]), 0.0, 1.0)
    B = np.zeros((t.size, k.size))
    rows = np.arange(t.size)
    B[rows, j] = 1.0 - w
    B[rows, j + 1] += w
    return B


def discrete_step_derivative(
    agent: LinearAgent, lam: ArrayLike, dt_s: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """d/dlambda of the one-step map (Phi, G) of a one-joint agent, batched.

    The Fréchet derivative of ``exp(X)``, ``X = [[Abar dt, B dt / c], [0, 0]]``, in the
    direction ``E = [[dAbar/dlambda dt, 0], [0, 0]]`` is the upper-right block of
    ``exp([[X, E], [0, X]])``; ``dAbar/dlambda = -B [1, rho]``.

    Parameters
    ----------
    agent : LinearAgent
        One joint.
    lam : array_like, shape (*batch,) or (*batch, 1)
        Impedance parameters.
    dt_s : float
        Step, s.

    Returns
    -------
    dPhi : ndarray, shape (*batch, 2, 2)
        dPhi/dlambda, 1 per unit lambda.
    dG : ndarray, shape (*batch, 2, 1)
        dG/dlambda, deg per Nm per unit lambda.
    """
    if agent.n != 1:
        raise InputError("the time-varying schedule is for one joint (n = 1)")
    a = agent.as_lambda(lam)
    Abar = agent.closed_loop(a)
    dA = -agent.B @ agent.gain(np.ones(1))  # (2, 2): dAbar/dlambda, constant
    d, n = agent.B.shape
    batch = Abar.shape[:-2]
    scale = float(np.max(np.abs(agent.B))) or 1.0
    m = d + n
    big = np.zeros((*batch, 2 * m, 2 * m))
    big[..., :d, :d] = Abar * dt_s
    big[..., :d, d:m] = agent.B * (dt_s / scale)
    big[..., m : m + d, m : m + d] = Abar * dt_s
    big[..., m : m + d, m + d :] = agent.B * (dt_s / scale)
    big[..., :d, m : m + d] = dA * dt_s
    E = expm_batched(big)
    frechet = E[..., :m, m:]
    return frechet[..., :d, :d], frechet[..., :d, d:m] * scale


def _check_steps(lam_steps: ArrayLike, cost: CostParams) -> NDArray[np.float64]:
    lam = np.asarray(lam_steps, dtype=float)
    if lam.shape != (cost.n_steps,):
        raise InputError(
            f"a per-step schedule needs N = {cost.n_steps} values (one per step of dt), "
            f"got shape {lam.shape}"
        )
    if not np.all(np.isfinite(lam)):
        raise InputError("the schedule must be finite")
    return lam


def _initial(m0: ArrayLike | None, P0: ArrayLike | None) -> NDArray[np.float64]:
    m = np.zeros(2) if m0 is None else np.asarray(m0, dtype=float)
    P = np.zeros((2, 2)) if P0 is None else np.asarray(P0, dtype=float)
    if m.shape != (2,) or P.shape != (2, 2):
        raise InputError("initial mean and covariance must have shapes (2,) and (2, 2), deg")
    return np.concatenate([(P + np.outer(m, m)).ravel(), m, [1.0]])


@dataclass(frozen=True, eq=False)
class _Forward:
    Phi: NDArray[np.float64]
    G: NDArray[np.float64]
    s_mean: NDArray[np.float64]
    s_cov: NDArray[np.float64]
    g: NDArray[np.float64]
    T: NDArray[np.float64]
    Y: NDArray[np.float64]  # (N + 1, d^2 + d + 1)


def _forward(
    agent: LinearAgent,
    noise: NoiseModel,
    cost: CostParams,
    lam: NDArray[np.float64],
    y0: NDArray[np.float64],
) -> _Forward:
    a = lam[:, None]
    Phi, G = discrete_step(agent, a, cost.dt_s)
    s_mean, s_cov = noise.torque_moments(agent, a)
    N = lam.size
    s_mean = np.broadcast_to(s_mean, (N, 1))
    s_cov = np.broadcast_to(s_cov, (N, 1, 1))
    g = np.einsum("kij,kj->ki", G, s_mean)
    W = G @ s_cov @ np.swapaxes(G, -1, -2)
    T = transition(Phi, g, W)
    Y = np.empty((N + 1, T.shape[-1]))
    Y[0] = y = y0
    for k in range(N):
        y = T[k] @ y
        Y[k + 1] = y
    return _Forward(Phi=Phi, G=G, s_mean=s_mean, s_cov=s_cov, g=g, T=T, Y=Y)


def _weights(cost: CostParams) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    Q, QT = weight_matrices(cost, 1)
    pad = np.zeros(3)
    return np.concatenate([Q.ravel(), pad]), np.concatenate([QT.ravel(), pad])


def time_varying_cost(
    agent: LinearAgent,
    noise: NoiseModel,
    cost: CostParams,
    lam_steps: ArrayLike,
    *,
    m0: ArrayLike | None = None,
    P0: ArrayLike | None = None,
    gradient: bool = False,
) -> tuple[float, NDArray[np.float64] | None]:
    """Exact Jbar of a per-step schedule and, if asked, its gradient by the adjoint.

    Parameters
    ----------
    agent : LinearAgent
        One joint.
    noise : NoiseModel
        One condition (arrays of shape (1,)).
    cost : CostParams
        Weights, horizon and dt (N = T / dt steps).
    lam_steps : array_like, shape (N,)
        lambda_k held over step k.
    m0, P0 : array_like, optional
        Initial mean (2,) and covariance (2, 2), deg; zero by default.
    gradient : bool
        Also return dJbar/dlambda_k.

    Returns
    -------
    cost : float
        Jbar.
    grad : ndarray, shape (N,), or None
        dJbar/dlambda_k.
    """
    if agent.n != 1:
        raise InputError("the time-varying schedule is for one joint (n = 1)")
    lam = _check_steps(lam_steps, cost)
    y0 = _initial(m0, P0)
    fw = _forward(agent, noise, cost, lam, y0)
    c, cT = _weights(cost)
    R = cost.effort_weight
    J = float(np.sum(fw.Y[1:] @ c) + fw.Y[-1] @ cT + R * np.sum(lam**2))
    if not gradient:
        return J, None
    N = lam.size
    d = 2
    k2 = d * d
    adj = np.empty_like(fw.Y)  # adj[i] = dJ/dy_i, i = 1 ... N (row 0 unused)
    a = c + cT
    adj[N] = a
    TT = np.swapaxes(fw.T, -1, -2)
    for i in range(N - 1, 0, -1):
        a = c + TT[i] @ a
        adj[i] = a
    A = adj[1:, :k2].reshape(N, d, d)
    A = 0.5 * (A + np.swapaxes(A, -1, -2))
    b = adj[1:, k2 : k2 + d]
    M = fw.Y[:-1, :k2].reshape(N, d, d)
    m = fw.Y[:-1, k2 : k2 + d]
    Phi, g = fw.Phi, fw.g
    Phi_m = np.einsum("kij,kj->ki", Phi, m)
    dJ_dPhi = (
        2.0 * A @ Phi @ M
        + 2.0 * np.einsum("kij,kj,kl->kil", A, g, m)
        + np.einsum("ki,kj->kij", b, m)
    )
    dJ_dg = 2.0 * np.einsum("kij,kj->ki", A, Phi_m + g) + b
    dPhi, dG = discrete_step_derivative(agent, lam[:, None], cost.dt_s)
    # E[s] is linear and Var(s) quadratic in lambda (no cross terms, one joint).
    s0_mean, s0_cov = noise.torque_moments(agent, np.zeros(1))
    s1_mean, s1_cov = noise.torque_moments(agent, np.ones(1))
    ds_mean = np.broadcast_to(s1_mean - s0_mean, (N, 1))
    ds_cov = 2.0 * lam[:, None, None] * np.broadcast_to(s1_cov - s0_cov, (N, 1, 1))
    G, S = fw.G, fw.s_cov
    dg = np.einsum("kij,kj->ki", dG, fw.s_mean) + np.einsum("kij,kj->ki", G, ds_mean)
    GT = np.swapaxes(G, -1, -2)
    dGT = np.swapaxes(dG, -1, -2)
    dW = dG @ S @ GT + G @ ds_cov @ GT + G @ S @ dGT
    grad = (
        np.einsum("kij,kij->k", dJ_dPhi, dPhi)
        + np.einsum("ki,ki->k", dJ_dg, dg)
        + np.einsum("kij,kij->k", A, dW)
        + 2.0 * R * lam
    )
    return J, grad


def stage_costs(
    agent: LinearAgent,
    noise: NoiseModel,
    cost: CostParams,
    lam_steps: ArrayLike,
    *,
    m0: ArrayLike | None = None,
    P0: ArrayLike | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per-step error and effort parts of Jbar (they sum to it).

    Parameters
    ----------
    agent, noise, cost, lam_steps, m0, P0
        As in :func:`time_varying_cost`.

    Returns
    -------
    error : ndarray, shape (N,)
        ``m_{k+1}' Q m_{k+1} + tr(Q P_{k+1})`` (the terminal term added to the last).
    effort : ndarray, shape (N,)
        ``R lambda_k^2``.
    """
    lam = _check_steps(lam_steps, cost)
    fw = _forward(agent, noise, cost, lam, _initial(m0, P0))
    c, cT = _weights(cost)
    err = fw.Y[1:] @ c
    err[-1] += fw.Y[-1] @ cT
    return err, cost.effort_weight * lam**2
