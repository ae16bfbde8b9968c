"""Sums over N steps of the moments of an affine, time-invariant step (SPEC §2).

For a constant lambda the discrete moments obey ``m+ = Phi m + g``, ``P+ = Phi P Phi' + W``
(:func:`soie.moments.step_moments`), so every sum the SOIE cost needs over the N steps has
two exact evaluations, both batched over a whole lambda grid and over conditions:

- by **doubling** (:func:`power_and_sum`): the map of ``y = (vec M, m, 1)``, with the second
  moment ``M = P + m m'``, is linear, ``y+ = T y`` (:func:`transition`), and
  ``T + T^2 + ... + T^N`` takes O(log N) products of the (d^2 + d + 1)-square T. It is
  valid for every Phi and is the reference the closed form is tested against;
- in **closed form** (:func:`closed_form_cost`, :func:`sampled_sums`): with the stationary
  mean ``m_inf = (I - Phi)^-1 g`` and covariance ``P_inf`` (the Stein equation
  ``P_inf - Phi P_inf Phi' = W``),
  ``m_i = m_inf + Phi^i (m_0 - m_inf)`` and ``P_i = P_inf + Phi^i (P_0 - P_inf) Phi^i'``,
  and the sums of ``Phi^i`` and of ``Phi^i Y Phi^i'`` over i = 1..N are
  ``(I - Phi)^-1 (Phi - Phi^{N+1})`` and the solution X of the Stein equation
  ``X - Phi X Phi' = Phi Y Phi' - Phi^{N+1} Y Phi^{N+1}'``. ``Phi^{N+1}`` comes from a
  squaring chain (:func:`matrix_power`), not from eigenvectors: Phi is defective at
  critical damping. One batched inverse of ``I - Phi kron Phi`` serves every Stein solve.

Near lambda = 0 the plant has little or no damping, the eigenvalues of Phi approach the unit
circle and ``I - Phi kron Phi`` approaches singular (min |1 - e_i e_j| is 7e-5 at
lambda = 1e-4 for Table I): the closed form then cancels large terms. Where the 1-norm
condition number of ``I - Phi kron Phi`` exceeds :data:`MAX_CONDITION` (or of ``I - Phi``),
the batch item is summed by doubling instead; the two agree to ``rtol`` 1e-10 on the tested
cases (tests/test_power_sums.py), the fallback included.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "MAX_CONDITION",
    "affine_cost",
    "balance",
    "closed_form_cost",
    "doubling_cost",
    "matrix_power",
    "power_and_sum",
    "sampled_sums",
    "stein_inverse",
    "transition",
]

FloatArray = NDArray[np.float64]

#: The largest 1-norm condition number of ``I - Phi kron Phi`` (and of ``I - Phi``) at
#: which :func:`affine_cost` and :func:`sampled_sums` use the closed form; above it they sum
#: by doubling. The closed form's relative error grows like the condition number times the
#: machine epsilon times the cancellation between N P_inf and the decaying sums, which is
#: at most about 1/(N (1 - |e|^2)); at 1e3 that leaves the Table I cases below 1e-12 of
#: the doubling (tests/test_power_sums.py measures it on a grid of lambda near 0).
MAX_CONDITION = 1e4


def transition(Phi: FloatArray, g: FloatArray, W: FloatArray) -> FloatArray:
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


def power_and_sum(T: FloatArray, N: int) -> tuple[FloatArray, FloatArray]:
    """``(T^N, T + T^2 + ... + T^N)`` by binary doubling, batched over leading axes.

    Parameters
    ----------
    T : ndarray, shape (*batch, k, k)
        The one-step map (:func:`transition`).
    N : int
        Number of steps (>= 0).

    Returns
    -------
    power, total : ndarray, shape (*batch, k, k)
        T^N and the power sum S_N (S_0 = 0).
    """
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


def matrix_power(Phi: FloatArray, N: int) -> FloatArray:
    """``Phi^N`` by a squaring chain (no eigendecomposition), batched.

    Parameters
    ----------
    Phi : ndarray, shape (*batch, d, d)
        The matrices.
    N : int
        The power (>= 0).

    Returns
    -------
    ndarray, shape (*batch, d, d)
        Phi^N (the identity for N = 0).
    """
    out: FloatArray | None = None
    base = Phi
    while N:
        if N & 1:
            out = base if out is None else out @ base
        N >>= 1
        if N:
            base = base @ base
    if out is None:
        return np.broadcast_to(np.eye(Phi.shape[-1]), Phi.shape).copy()
    return out


def _norm1(A: FloatArray) -> FloatArray:
    """1-norm (largest column sum) of a stack of matrices."""
    return np.asarray(np.max(np.sum(np.abs(A), axis=-2), axis=-1))


def _inverse_and_cond(lhs: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Batched inverse and 1-norm condition number; singular items get cond = inf."""
    inv: FloatArray
    try:
        inv = np.asarray(np.linalg.inv(lhs), dtype=float)
    except np.linalg.LinAlgError:
        # Some item is exactly singular: invert the others (the singular ones get the
        # identity, and an infinite condition number below).
        ok = np.abs(np.linalg.det(lhs)) > 0.0
        eye = np.eye(lhs.shape[-1])
        inv = np.asarray(np.linalg.inv(np.where(ok[:, None, None], lhs, eye)), dtype=float)
        return inv, np.asarray(np.where(ok, _norm1(lhs) * _norm1(inv), np.inf), dtype=float)
    cond = _norm1(lhs) * _norm1(inv)
    return inv, np.asarray(np.where(np.isfinite(cond), cond, np.inf), dtype=float)


def stein_inverse(Phi: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The inverse of ``I - Phi kron Phi`` and its 1-norm condition number, batched.

    ``vec(X) = K vec(Y)`` (row-major vec) solves the Stein equation ``X - Phi X Phi' = Y``.

    Parameters
    ----------
    Phi : ndarray, shape (b, d, d)
        A flat stack of transitions.

    Returns
    -------
    K : ndarray, shape (b, d^2, d^2)
        ``(I - Phi kron Phi)^-1``; meaningless where ``cond`` is inf.
    cond : ndarray, shape (b,)
        ``||I - Phi kron Phi||_1 ||K||_1``; inf where the matrix is singular.
    """
    b, d, _ = Phi.shape
    k = d * d
    lhs = np.eye(k) - np.einsum("bik,bjl->bijkl", Phi, Phi).reshape(b, k, k)
    return _inverse_and_cond(lhs)


def balance(Phi: FloatArray, sweeps: int = 2) -> FloatArray:
    """Power-of-two scales s that balance the rows and columns of each Phi.

    ``diag(s)^-1 Phi diag(s)`` has off-diagonal row and column 1-norms within a factor 2
    of each other after the sweeps (Parlett and Reinsch's balancing, as LAPACK's gebal).
    With the state in degrees and deg/s, Phi's velocity row is some 1e4 times its position
    row; a Stein solve of the balanced step is as exact as of the unbalanced one (the
    scales are powers of two, so no digit moves), but its condition number then measures
    how near singular ``I - Phi kron Phi`` is rather than the choice of units.

    Parameters
    ----------
    Phi : ndarray, shape (b, D, D)
        A flat stack of transitions.
    sweeps : int, optional
        Passes over the coordinates; 2 by default.

    Returns
    -------
    ndarray, shape (b, D)
        The scales s, powers of two.
    """
    b, D, _ = Phi.shape
    if D == 2:
        # One coordinate pair: the scale that equalises |Phi_12| s and |Phi_21| / s.
        with np.errstate(divide="ignore", invalid="ignore"):
            e = np.round(0.5 * np.log2(np.abs(Phi[:, 1, 0]) / np.abs(Phi[:, 0, 1])))
        s2 = np.exp2(np.where(np.isfinite(e), e, 0.0))
        return np.stack([np.ones(b), s2], axis=-1)
    A = np.abs(Phi)
    s = np.ones((b, D))
    off = 1.0 - np.eye(D)
    for _ in range(sweeps):
        for i in range(D):
            c = np.sum(A[:, :, i] * off[:, i], axis=-1)
            r = np.sum(A[:, i, :] * off[i], axis=-1)
            with np.errstate(divide="ignore", invalid="ignore"):
                e = np.round(0.5 * np.log2(r / c))
            f = np.where(np.isfinite(e), np.exp2(np.where(np.isfinite(e), e, 0.0)), 1.0)
            A[:, :, i] *= f[:, None]
            A[:, i, :] /= f[:, None]
            s[:, i] *= f
    return s


def _apply(K: FloatArray, Y: FloatArray) -> FloatArray:
    """``X`` with ``vec X = K vec Y`` for a stack Y of shape (b, ..., d, d)."""
    b, d = Y.shape[0], Y.shape[-1]
    flat = Y.reshape(b, -1, d * d)
    return np.einsum("bkl,bjl->bjk", K, flat).reshape(Y.shape)


def _mean_inverse(Phi: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``(I - Phi)^-1`` and its 1-norm condition number (inf where singular)."""
    return _inverse_and_cond(np.eye(Phi.shape[-1]) - Phi)


def closed_form_cost(
    Phi: FloatArray,
    g: FloatArray,
    W: FloatArray,
    N: int,
    m0: FloatArray,
    P0: FloatArray,
    Q: FloatArray,
    QT: FloatArray,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """``sum_{i=1..N} tr(Q M_i) + tr(Q_T M_N)`` in closed form, with a validity mask.

    ``M_i = P_inf + m_inf m_inf' + Phi^i Y Phi^i' + Phi^i delta m_inf' + m_inf delta' Phi^i'``
    with ``delta = m_0 - m_inf`` and ``Y = P_0 - P_inf + delta delta'``, so the sum is
    ``N tr(Q S) + tr(Q X) + 2 m_inf' Q F delta`` (S the stationary second moment,
    ``X = sum_i Phi^i Y Phi^i'`` from one Stein solve, ``F = sum_i Phi^i``), and the
    terminal term the same at i = N alone.

    Parameters
    ----------
    Phi, g, W : ndarray, shapes (b, D, D), (b, D), (b, D, D)
        One step of the moments, a flat batch (units of the state, as in
        :func:`transition`).
    N : int
        Number of steps (>= 1).
    m0, P0 : ndarray, shapes (b, D), (b, D, D)
        Moments at step 0.
    Q, QT : ndarray, shape (D, D)
        Symmetric running and terminal weights.

    Returns
    -------
    value : ndarray, shape (b,)
        The sum (dimensionless for the SOIE weights); not to be used where ``ok`` is False.
    ok : ndarray of bool, shape (b,)
        Both solves have a condition number at most :data:`MAX_CONDITION`.
    """
    # The balanced step (diag(s)^-1 Phi diag(s), exact: s are powers of two) and the
    # moments and weights in its coordinates.
    sc = balance(Phi)
    outer = sc[:, :, None] * sc[:, None, :]
    Phi = Phi * (sc[:, None, :] / sc[:, :, None])
    g, m0 = g / sc, m0 / sc
    W, P0 = W / outer, P0 / outer
    Qb, QTb = Q * outer, QT * outer
    K, cond = stein_inverse(Phi)
    inv, cond_m = _mean_inverse(Phi)
    m_inf = np.einsum("bij,bj->bi", inv, g)
    P_inf = _apply(K, W)
    PhiN = matrix_power(Phi, N)
    PhiN1 = PhiN @ Phi
    PhiT = np.swapaxes(Phi, -1, -2)
    delta = m0 - m_inf
    Y = P0 - P_inf + delta[:, :, None] * delta[:, None, :]
    X = _apply(K, Phi @ Y @ PhiT - PhiN1 @ Y @ np.swapaxes(PhiN1, -1, -2))
    F_delta = np.einsum("bij,bj->bi", inv, np.einsum("bij,bj->bi", Phi - PhiN1, delta))
    S = P_inf + m_inf[:, :, None] * m_inf[:, None, :]
    run = (
        N * np.einsum("bij,bji->b", Qb, S)
        + np.einsum("bij,bji->b", Qb, X)
        + 2.0 * np.einsum("bi,bij,bj->b", m_inf, Qb, F_delta)
    )
    if np.any(QT):
        MN_extra = PhiN @ Y @ np.swapaxes(PhiN, -1, -2)
        PhiN_delta = np.einsum("bij,bj->bi", PhiN, delta)
        term = np.einsum("bij,bji->b", QTb, S + MN_extra) + 2.0 * np.einsum(
            "bi,bij,bj->b", m_inf, QTb, PhiN_delta
        )
    else:
        term = np.zeros(run.shape)
    ok = (cond <= MAX_CONDITION) & (cond_m <= MAX_CONDITION)
    return np.asarray(run + term), ok


def doubling_cost(
    Phi: FloatArray,
    g: FloatArray,
    W: FloatArray,
    N: int,
    m0: FloatArray,
    P0: FloatArray,
    Q: FloatArray,
    QT: FloatArray,
) -> FloatArray:
    """``sum_{i=1..N} tr(Q M_i) + tr(Q_T M_N)`` by doubling (:func:`power_and_sum`).

    Parameters
    ----------
    Phi, g, W, N, m0, P0, Q, QT
        As in :func:`closed_form_cost` (any broadcastable batch shape for Phi, g, W, m0
        and P0).

    Returns
    -------
    ndarray, shape (*batch,)
        The sum.
    """
    D = g.shape[-1]
    TN, SN = power_and_sum(transition(Phi, g, W), N)
    second = P0 + m0[..., :, None] * m0[..., None, :]
    batch = np.broadcast_shapes(second.shape[:-2], m0.shape[:-1])
    y0 = np.concatenate(
        [
            np.broadcast_to(second, (*batch, D, D)).reshape(*batch, D * D),
            np.broadcast_to(m0, (*batch, D)),
            np.ones((*batch, 1)),
        ],
        axis=-1,
    )
    c = np.concatenate([Q.ravel(), np.zeros(D + 1)])
    cT = np.concatenate([QT.ravel(), np.zeros(D + 1)])
    run = np.einsum("k,...kl,...l->...", c, SN, y0)
    term = np.einsum("k,...kl,...l->...", cT, TN, y0)
    return np.asarray(run + term)


def affine_cost(
    Phi: FloatArray,
    g: FloatArray,
    W: FloatArray,
    N: int,
    m0: FloatArray,
    P0: FloatArray,
    Q: FloatArray,
    QT: FloatArray,
    *,
    solver: str = "closed",
) -> FloatArray:
    """``sum_{i=1..N} tr(Q M_i) + tr(Q_T M_N)`` for a batch of affine steps.

    Parameters
    ----------
    Phi, g, W : ndarray, shapes (*batch, D, D), (*batch, D), (*batch, D, D)
        One step of the moments (broadcast together).
    N : int
        Number of steps (>= 1).
    m0, P0 : ndarray, shapes (*batch, D), (*batch, D, D)
        Moments at step 0 (broadcast with the batch).
    Q, QT : ndarray, shape (D, D)
        Symmetric running and terminal weights.
    solver : {"closed", "doubling"}
        ``"closed"`` (default): :func:`closed_form_cost`, with doubling for the items whose
        solves are ill-conditioned; ``"doubling"``: :func:`doubling_cost` for all, the
        reference.

    Returns
    -------
    ndarray, shape (*batch,)
        The sum.
    """
    if solver == "doubling":
        return doubling_cost(Phi, g, W, N, m0, P0, Q, QT)
    if solver != "closed":
        raise ValueError(f"unknown solver {solver!r}: use 'closed' or 'doubling'")
    D = g.shape[-1]
    batch = np.broadcast_shapes(Phi.shape[:-2], g.shape[:-1], W.shape[:-2], m0.shape[:-1])
    batch = np.broadcast_shapes(batch, P0.shape[:-2])
    flat = [
        np.broadcast_to(Phi, (*batch, D, D)).reshape(-1, D, D),
        np.broadcast_to(g, (*batch, D)).reshape(-1, D),
        np.broadcast_to(W, (*batch, D, D)).reshape(-1, D, D),
    ]
    m0f = np.broadcast_to(m0, (*batch, D)).reshape(-1, D)
    P0f = np.broadcast_to(P0, (*batch, D, D)).reshape(-1, D, D)
    value, ok = closed_form_cost(flat[0], flat[1], flat[2], N, m0f, P0f, Q, QT)
    bad = np.flatnonzero(~ok)
    if bad.size:
        value[bad] = doubling_cost(
            flat[0][bad], flat[1][bad], flat[2][bad], N, m0f[bad], P0f[bad], Q, QT
        )
    return value.reshape(batch)


def _kron_solve(Phi: FloatArray, rhs: FloatArray) -> FloatArray:
    """Solve ``X - Phi X Phi' = Y`` for a stack of right-hand sides, shape (*b, k, d, d)."""
    *batch, d, _ = Phi.shape
    kron = np.einsum("...ik,...jl->...ijkl", Phi, Phi).reshape(*batch, d * d, d * d)
    lhs = np.eye(d * d) - kron
    k = rhs.shape[-3]
    b = np.swapaxes(rhs.reshape(*batch, k, d * d), -1, -2)
    x = np.linalg.solve(lhs, b)
    return np.asarray(np.swapaxes(x, -1, -2).reshape(*batch, k, d, d))


def _sampled_closed(
    F: FloatArray, gg: FloatArray, WW: FloatArray, N: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Sums over s = 1..N of m_s, P_s and M_s = P_s + m_s m_s' from zero, closed form.

    The arithmetic of ``soie validate`` since its first version (solves in the model's
    units), so that its results keep their bits.
    """
    eye = np.eye(F.shape[-1])
    m_inf = np.linalg.solve(eye - F, gg[..., None])[..., 0]
    P_inf = _kron_solve(F, WW[:, None])[:, 0]
    FN1 = matrix_power(F, N + 1)
    Fm = np.linalg.solve(eye - F, np.einsum("bij,bj->bi", F - FN1, m_inf)[..., None])[..., 0]
    mm = np.einsum("bi,bj->bij", m_inf, m_inf)
    Y = np.stack([mm, P_inf], axis=1)  # (b, 2, d, d)
    Ft = np.swapaxes(F, -1, -2)[:, None]
    FN1t = np.swapaxes(FN1, -1, -2)[:, None]
    X = _kron_solve(F, F[:, None] @ Y @ Ft - FN1[:, None] @ Y @ FN1t)
    sum_m = N * m_inf - Fm
    sum_mm = N * mm - np.einsum("bi,bj->bij", Fm, m_inf) - np.einsum("bi,bj->bij", m_inf, Fm)
    sum_mm = sum_mm + X[:, 0]
    sum_P = N * P_inf - X[:, 1]
    return sum_m, sum_P, sum_P + sum_mm


def _closed_form_ok(F: FloatArray) -> NDArray[np.bool_]:
    """Where the balanced Stein solve (and that of I - F) is well-conditioned."""
    sc = balance(F)
    Fb = F * (sc[:, None, :] / sc[:, :, None])
    _, cond = stein_inverse(Fb)
    _, cond_m = _mean_inverse(Fb)
    return np.asarray((cond <= MAX_CONDITION) & (cond_m <= MAX_CONDITION))


def _sampled_doubling(
    F: FloatArray, gg: FloatArray, WW: FloatArray, N: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Sums over s = 1..N of m_s, P_s and M_s = P_s + m_s m_s' from zero, by doubling.

    One power sum of the map of (vec M, m, 1) gives the sums of M_s and m_s; a second,
    with the noise mean set to zero, those of P_s (its mean stays 0, so its M is P).
    """
    b, d = gg.shape
    k = d * d
    T = transition(np.concatenate([F, F]), np.concatenate([gg, 0.0 * gg]), np.concatenate([WW, WW]))
    _, S = power_and_sum(T, N)
    total = S[..., -1]  # S_N y0 with y0 = (0, 0, 1): shape (2b, k + d + 1)
    sum_M = total[:b, :k].reshape(b, d, d)
    sum_P = total[b:, :k].reshape(b, d, d)
    return total[:b, k : k + d], sum_P, sum_M


def sampled_sums(
    Phi: FloatArray, g: FloatArray, W: FloatArray, n_samples: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Means over samples s = 1..N of the exact mean, covariance diagonal and E[x^2], from 0.

    Closed form where the step is stable (spectral radius below 1 - 1e-6) and its solves
    are well-conditioned (:data:`MAX_CONDITION`), doubling elsewhere (a free mass
    included); no loop over the samples.

    Parameters
    ----------
    Phi, g, W : ndarray, shapes (*batch, d, d), (*batch, d), (*batch, d, d)
        The step between two samples; the state starts at zero mean and covariance.
    n_samples : int
        N.

    Returns
    -------
    mean, variance, second : ndarray, shape (*batch, d)
        ``(1/N) sum_s m_s``, ``(1/N) sum_s diag P_s``, ``(1/N) sum_s diag(P_s + m_s m_s')``.
    """
    N = int(n_samples)
    d = Phi.shape[-1]
    batch = np.broadcast_shapes(Phi.shape[:-2], g.shape[:-1], W.shape[:-2])
    Phi = np.broadcast_to(Phi, (*batch, d, d)).reshape(-1, d, d)
    g = np.broadcast_to(g, (*batch, d)).reshape(-1, d)
    W = np.broadcast_to(W, (*batch, d, d)).reshape(-1, d, d)
    radius = np.max(np.abs(np.linalg.eigvals(Phi)), axis=-1)
    ok = radius < 1.0 - 1e-6
    ok[ok] = _closed_form_ok(Phi[ok])
    sum_m = np.empty(g.shape)
    sum_P = np.empty(W.shape)
    sum_M = np.empty(W.shape)
    good, bad = np.flatnonzero(ok), np.flatnonzero(~ok)
    if good.size:
        sum_m[good], sum_P[good], sum_M[good] = _sampled_closed(Phi[good], g[good], W[good], N)
    if bad.size:
        sum_m[bad], sum_P[bad], sum_M[bad] = _sampled_doubling(Phi[bad], g[bad], W[bad], N)
    shape = (*batch, d)
    return (
        (sum_m / N).reshape(shape),
        (np.diagonal(sum_P, axis1=-2, axis2=-1) / N).reshape(shape),
        (np.diagonal(sum_M, axis1=-2, axis2=-1) / N).reshape(shape),
    )
