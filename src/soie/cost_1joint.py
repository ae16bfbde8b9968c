"""The exact cost of one joint (state [xi, xi_dot], d = 2) in closed form, entry by entry.

The same sums as :func:`soie.power_sums.closed_form_cost`, for the one-joint agent of the
paper, written on the entries of the 2 x 2 matrices as flat arrays over the batch: a whole
lambda grid (and a grid of noise conditions) is one pass of a few hundred array operations
instead of stacked solves, so the grid, its zooms and an 8 x 8 map stay cheap.

- **Discretisation.** ``Phi = e^{Abar dt}`` from the Cayley-Hamilton form of a 2 x 2
  exponential, ``e^{X} = e^{s} [c(k) I + S(k) (X - s I)]`` with ``s = tr X / 2``,
  ``k = s^2 - det X`` and the entire functions ``c(k) = cosh sqrt(k)``,
  ``S(k) = sinh sqrt(k) / sqrt(k)`` (cos and sin for k < 0, 1 at k = 0): no eigenvectors, so
  critical damping (k = 0, Phi defective) is an ordinary point. The held torque's response
  ``G = Abar^-1 (Phi - I) B``. Where ``|det Abar| dt^2 < 1e-2`` (a loop with almost no
  stiffness, where that quotient loses digits) the step comes from
  :func:`soie.moments.discrete_step` instead.
- **Sums.** The mean and the Stein solves are written out for symmetric 2 x 2 matrices
  (three unknowns), in the balanced coordinates of :func:`soie.power_sums.balance`; where
  the 1-norm condition number of that 3 x 3 Stein operator exceeds
  :data:`soie.power_sums.MAX_CONDITION`, the item is summed by doubling.

Agreement with the doubling of :func:`soie.cost.exact_cost` (``solver="doubling"``) is tested
to rtol 1e-10 (tests/test_power_sums.py).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from soie import cost_kernel
from soie.model import LinearAgent, NoiseModel
from soie.moments import discrete_step
from soie.params import CostParams
from soie.power_sums import MAX_CONDITION, doubling_cost, matrix_power

__all__ = ["one_joint_cost", "one_joint_matrices", "one_joint_step"]

FloatArray = NDArray[np.float64]
#: Entries of a 2 x 2 matrix (m11, m12, m21, m22), or of a symmetric one (s11, s12, s22).
Mat = tuple[FloatArray, FloatArray, FloatArray, FloatArray]
Sym = tuple[FloatArray, FloatArray, FloatArray]


#: Past this sqrt(k), cosh overflows a double (it does at about 710).
_R_OVERFLOW = 700.0


def _entire(k: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``cosh sqrt(k)`` and ``sinh sqrt(k) / sqrt(k)`` for real k of either sign."""
    r = np.sqrt(np.abs(k))
    pos = k >= 0
    with np.errstate(over="ignore"):
        c = np.where(pos, np.cosh(r), np.cos(r))
        num = np.where(pos, np.sinh(r), np.sin(r))
    safe = np.where(r > 0, r, 1.0)
    s = np.where(r > 0, num / safe, 1.0)
    return c, s


def one_joint_step(
    agent: LinearAgent, lam: FloatArray, dt_s: float
) -> tuple[Mat, tuple[FloatArray, FloatArray]]:
    """``Phi`` and ``G`` of the zero-order hold of a one-joint loop, entry by entry.

    Parameters
    ----------
    agent : LinearAgent
        One joint (n = 1), state in degrees; its A may carry a batch axis (shape
        (*batch, 2, 2), one wrist per condition) that broadcasts with ``lam``.
    lam : ndarray, shape (*batch,)
        Impedance parameters lambda, dimensionless.
    dt_s : float
        Step of the hold, s.

    Returns
    -------
    Phi : tuple of 4 ndarrays, shape (*batch,)
        (Phi_11, Phi_12, Phi_21, Phi_22), as :func:`soie.moments.discrete_step` (to
        ~1e-15 relative).
    G : tuple of 2 ndarrays, shape (*batch,)
        (G_1, G_2), deg per Nm.
    """
    A, B, H = agent.A, agent.B[:, 0], agent.H[0]
    batch = np.broadcast_shapes(np.shape(lam), A.shape[:-2])
    lam = np.broadcast_to(lam, batch)
    l2 = agent.rho_s
    h1, h2 = H[0] + lam, H[1] + l2 * lam
    x11, x12 = (A[..., 0, 0] - B[0] * h1) * dt_s, (A[..., 0, 1] - B[0] * h2) * dt_s
    x21, x22 = (A[..., 1, 0] - B[1] * h1) * dt_s, (A[..., 1, 1] - B[1] * h2) * dt_s
    s = 0.5 * (x11 + x22)
    det = x11 * x22 - x12 * x21
    k = s * s - det
    c, sh = _entire(k)
    e = np.exp(s)
    with np.errstate(invalid="ignore", over="ignore"):
        p11 = e * (c + sh * (x11 - s))
        p22 = e * (c + sh * (x22 - s))
        p12 = e * sh * x12
        p21 = e * sh * x21
    big = (k >= 0) & (np.sqrt(np.abs(k)) > _R_OVERFLOW)
    if np.any(big):
        # A very stiff, very damped loop: cosh sqrt(k) overflows while e^s underflows, so
        # their product is formed from the eigenvalues' own exponentials, e^{s +- r}.
        r = np.sqrt(np.where(big, k, 1.0))
        up, down = np.exp(np.where(big, s + r, 0.0)), np.exp(np.where(big, s - r, 0.0))
        ec, esh = 0.5 * (up + down), 0.5 * (up - down) / r
        p11 = np.where(big, ec + esh * (x11 - s), p11)
        p22 = np.where(big, ec + esh * (x22 - s), p22)
        p12 = np.where(big, esh * x12, p12)
        p21 = np.where(big, esh * x21, p21)
    # G = Abar^-1 (Phi - I) B = X^-1 (Phi - I) B dt.
    v1 = (p11 - 1.0) * B[0] + p12 * B[1]
    v2 = p21 * B[0] + (p22 - 1.0) * B[1]
    weak = np.abs(det) < 1e-2
    safe = np.where(weak, 1.0, det)
    g1 = (x22 * v1 - x12 * v2) / safe * dt_s
    g2 = (x11 * v2 - x21 * v1) / safe * dt_s
    if np.any(weak):
        # A loop with almost no stiffness: the generic step (the matrix exponential).
        idx = np.nonzero(weak)
        A_w = np.broadcast_to(A, (*batch, 2, 2))[idx]
        sub = LinearAgent(A=A_w, B=agent.B, H=agent.H, rho_s=agent.rho_s)
        Phi, G = discrete_step(sub, lam[idx][:, None], dt_s)
        out = [np.array(np.broadcast_to(a, batch)) for a in (p11, p12, p21, p22, g1, g2)]
        for a, v in zip(
            out,
            (Phi[:, 0, 0], Phi[:, 0, 1], Phi[:, 1, 0], Phi[:, 1, 1], G[:, 0, 0], G[:, 1, 0]),
            strict=True,
        ):
            a[idx] = v
        p11, p12, p21, p22, g1, g2 = out
    return (p11, p12, p21, p22), (g1, g2)


def one_joint_matrices(
    agent: LinearAgent, lam: FloatArray, dt_s: float
) -> tuple[FloatArray, FloatArray]:
    """:func:`one_joint_step` as the arrays of :func:`soie.moments.discrete_step`.

    Parameters
    ----------
    agent : LinearAgent
        One joint; A may carry a batch axis.
    lam : ndarray, shape (*batch,)
        Impedance parameters lambda, dimensionless.
    dt_s : float
        Step of the hold, s.

    Returns
    -------
    Phi : ndarray, shape (*batch, 2, 2)
    G : ndarray, shape (*batch, 2, 1)
        Computed entry by entry, so that each item's bits do not depend on the batch
        (the matrix exponential scales the whole batch by its largest norm).
    """
    batch = np.broadcast_shapes(np.shape(lam), agent.A.shape[:-2])
    lam_f = np.broadcast_to(lam, batch).ravel()
    A_f = np.broadcast_to(agent.A, (*batch, 2, 2)).reshape(-1, 2, 2)
    flat = LinearAgent(A=A_f, B=agent.B, H=agent.H, rho_s=agent.rho_s)
    (p11, p12, p21, p22), (g1, g2) = one_joint_step(flat, lam_f, dt_s)
    Phi = np.stack([np.stack([p11, p12], -1), np.stack([p21, p22], -1)], -2)
    G = np.stack([g1, g2], -1)[..., None]
    return Phi.reshape(*batch, 2, 2), G.reshape(*batch, 2, 1)


def _congruence(P: Mat, Y: Sym) -> Sym:
    """``P Y P'`` for symmetric Y."""
    p11, p12, p21, p22 = P
    y11, y12, y22 = Y
    a1, a2 = p11 * y11 + p12 * y12, p11 * y12 + p12 * y22
    b1, b2 = p21 * y11 + p22 * y12, p21 * y12 + p22 * y22
    return p11 * a1 + p12 * a2, p21 * a1 + p22 * a2, p21 * b1 + p22 * b2


def _stein(P: Mat) -> tuple[tuple[FloatArray, ...], FloatArray, FloatArray]:
    """Inverse (9 entries, row-major) of the Stein operator on symmetric 2 x 2 matrices.

    ``X - P X P' = Y`` with X, Y as (x11, x12, x22) is ``L x = y``; returns L^-1, its
    determinant and the 1-norm condition number of L (inf where singular).
    """
    p11, p12, p21, p22 = P
    # rows of L = I - M, M x = vec_sym(P X P')
    l11, l12, l13 = 1.0 - p11 * p11, -2.0 * p11 * p12, -p12 * p12
    l21, l22, l23 = -p11 * p21, 1.0 - (p11 * p22 + p12 * p21), -p12 * p22
    l31, l32, l33 = -p21 * p21, -2.0 * p21 * p22, 1.0 - p22 * p22
    c11, c12, c13 = l22 * l33 - l23 * l32, l23 * l31 - l21 * l33, l21 * l32 - l22 * l31
    det = l11 * c11 + l12 * c12 + l13 * c13
    ok = det != 0.0
    inv_det = 1.0 / np.where(ok, det, 1.0)
    # L^-1 = adj(L) / det; adj is the transposed cofactor matrix.
    i11, i21, i31 = c11 * inv_det, c12 * inv_det, c13 * inv_det
    i12 = (l13 * l32 - l12 * l33) * inv_det
    i22 = (l11 * l33 - l13 * l31) * inv_det
    i32 = (l12 * l31 - l11 * l32) * inv_det
    i13 = (l12 * l23 - l13 * l22) * inv_det
    i23 = (l13 * l21 - l11 * l23) * inv_det
    i33 = (l11 * l22 - l12 * l21) * inv_det
    a = np.abs
    norm_l = np.maximum(
        np.maximum(a(l11) + a(l21) + a(l31), a(l12) + a(l22) + a(l32)), a(l13) + a(l23) + a(l33)
    )
    norm_i = np.maximum(
        np.maximum(a(i11) + a(i21) + a(i31), a(i12) + a(i22) + a(i32)), a(i13) + a(i23) + a(i33)
    )
    cond = np.where(ok, norm_l * norm_i, np.inf)
    cond = np.where(np.isfinite(cond), cond, np.inf)
    return (i11, i12, i13, i21, i22, i23, i31, i32, i33), det, cond


def _solve(inv: tuple[FloatArray, ...], Y: Sym) -> Sym:
    i11, i12, i13, i21, i22, i23, i31, i32, i33 = inv
    y1, y2, y3 = Y
    return (
        i11 * y1 + i12 * y2 + i13 * y3,
        i21 * y1 + i22 * y2 + i23 * y3,
        i31 * y1 + i32 * y2 + i33 * y3,
    )


def _trace(Q: Sym, X: Sym) -> FloatArray:
    """``tr(Q X)`` for symmetric Q and X."""
    return Q[0] * X[0] + 2.0 * Q[1] * X[1] + Q[2] * X[2]


def _quad(u: tuple[FloatArray, FloatArray], Q: Sym, v: tuple[FloatArray, FloatArray]) -> FloatArray:
    """``u' Q v`` for symmetric Q."""
    return u[0] * (Q[0] * v[0] + Q[1] * v[1]) + u[1] * (Q[1] * v[0] + Q[2] * v[1])


def _matvec(P: Mat, v: tuple[FloatArray, FloatArray]) -> tuple[FloatArray, FloatArray]:
    return P[0] * v[0] + P[1] * v[1], P[2] * v[0] + P[3] * v[1]


def one_joint_cost(
    agent: LinearAgent,
    noise: NoiseModel,
    cost: CostParams,
    lam: FloatArray,
    m0: FloatArray | None,
    P0: FloatArray | None,
) -> FloatArray:
    """``sum_{i=1..N} tr(Q M_i) + tr(Q_T M_N)`` of a one-joint loop (no effort term).

    Parameters
    ----------
    agent : LinearAgent
        One joint (n = 1).
    noise : NoiseModel
        Condition(s), arrays of shape (*batch, 1) broadcasting with ``lam``.
    cost : CostParams
        Weights, horizon and step.
    lam : ndarray, shape (*batch, 1)
        Impedance parameters lambda, dimensionless.
    m0, P0 : ndarray or None
        Initial mean (2,) and covariance (2, 2), deg; None for zero.

    Returns
    -------
    ndarray, shape (*batch,)
        The running and terminal sums of :func:`soie.cost.exact_cost` (effort excluded).
    """
    a = lam[..., 0]
    nb, nsd = noise.own_bias_deg[..., 0], noise.own_std_deg[..., 0]
    pb, psd = noise.partner_bias_deg[..., 0], noise.partner_std_deg[..., 0]
    msd = noise.motor_std_Nm[..., 0]
    hp = float(agent.H[0, 0])
    batch = np.broadcast_shapes(
        a.shape, nb.shape, nsd.shape, pb.shape, psd.shape, msd.shape, agent.A.shape[:-2]
    )
    a_flat = np.broadcast_to(a, batch).ravel()
    A_flat = np.ascontiguousarray(np.broadcast_to(agent.A, (*batch, 2, 2)).reshape(-1, 2, 2))
    # held torque: mean -lambda nu_bias + H mu_bias, variance (lambda sigma_nu)^2 + ...
    s_mean = np.broadcast_to(-a * nb + hp * pb, batch).ravel()
    s_var = np.broadcast_to((a * nsd) ** 2 + (hp * psd) ** 2 + msd**2, batch).ravel()
    m0v = np.zeros(2) if m0 is None else np.asarray(m0, dtype=float)
    P0m = np.zeros((2, 2)) if P0 is None else np.asarray(P0, dtype=float)
    if cost_kernel.AVAILABLE:
        consts = np.array(
            [
                agent.B[0, 0],
                agent.B[1, 0],
                agent.H[0, 0],
                agent.H[0, 1],
                agent.rho_s,
                cost.dt_s,
                cost.q_position,
                cost.q_velocity,
                cost.q_terminal_position,
                cost.q_terminal_velocity,
                m0v[0],
                m0v[1],
                P0m[0, 0],
                P0m[0, 1],
                P0m[1, 1],
                MAX_CONDITION,
            ]
        )
        value, ok = cost_kernel.one_joint_sums(
            np.ascontiguousarray(a_flat, dtype=float),
            A_flat,
            np.ascontiguousarray(s_mean, dtype=float),
            np.ascontiguousarray(s_var, dtype=float),
            consts,
            cost.n_steps,
        )
        rest = np.flatnonzero(~ok)
        if rest.size:
            value[rest] = _array_sums(
                agent, A_flat[rest], a_flat[rest], s_mean[rest], s_var[rest], cost, m0v, P0m
            )
        return value.reshape(batch)
    return _array_sums(agent, A_flat, a_flat, s_mean, s_var, cost, m0v, P0m).reshape(batch)


def _array_sums(
    agent: LinearAgent,
    A_flat: FloatArray,
    a_flat: FloatArray,
    s_mean: FloatArray,
    s_var: FloatArray,
    cost: CostParams,
    m0v: FloatArray,
    P0m: FloatArray,
) -> FloatArray:
    """The sums of :func:`one_joint_cost` for a flat batch, as array operations."""
    flat_agent = LinearAgent(A=A_flat, B=agent.B, H=agent.H, rho_s=agent.rho_s)
    (p11, p12, p21, p22), (G1, G2) = one_joint_step(flat_agent, a_flat, cost.dt_s)
    g1, g2 = G1 * s_mean, G2 * s_mean
    w11, w12, w22 = G1 * s_var * G1, G1 * s_var * G2, G2 * s_var * G2
    N = cost.n_steps
    q = (cost.q_position, 0.0, cost.q_velocity)
    qt = (cost.q_terminal_position, 0.0, cost.q_terminal_velocity)

    # Balance (powers of two, exact): Phi_12 s and Phi_21 / s of one size.
    with np.errstate(divide="ignore", invalid="ignore"):
        ex = np.round(0.5 * np.log2(np.abs(p21) / np.abs(p12)))
    sc = np.exp2(np.where(np.isfinite(ex), ex, 0.0))
    P: Mat = (p11, p12 * sc, p21 / sc, p22)
    g = (g1, g2 / sc)
    W: Sym = (w11, w12 / sc, w22 / (sc * sc))
    m0b = (np.full_like(sc, m0v[0]), m0v[1] / sc)
    P0b: Sym = (np.full_like(sc, P0m[0, 0]), P0m[0, 1] / sc, P0m[1, 1] / (sc * sc))
    Q: Sym = (np.full_like(sc, q[0]), q[1] * sc, q[2] * sc * sc)
    QT: Sym = (np.full_like(sc, qt[0]), qt[1] * sc, qt[2] * sc * sc)

    # mean: (I - Phi)^-1
    d11, d12, d21, d22 = 1.0 - P[0], -P[1], -P[2], 1.0 - P[3]
    det_m = d11 * d22 - d12 * d21
    ok_m = det_m != 0.0
    inv_dm = 1.0 / np.where(ok_m, det_m, 1.0)
    Minv: Mat = (d22 * inv_dm, -d12 * inv_dm, -d21 * inv_dm, d11 * inv_dm)
    a_ = np.abs
    cond_m = np.maximum(a_(d11) + a_(d21), a_(d12) + a_(d22)) * np.maximum(
        a_(Minv[0]) + a_(Minv[2]), a_(Minv[1]) + a_(Minv[3])
    )
    cond_m = np.where(ok_m & np.isfinite(cond_m), cond_m, np.inf)
    m_inf = _matvec(Minv, g)
    inv, _, cond = _stein(P)
    P_inf = _solve(inv, W)

    # Phi^N and Phi^{N+1} by the squaring chain on stacked 2 x 2 matrices.
    stack = np.stack([np.stack([P[0], P[1]], -1), np.stack([P[2], P[3]], -1)], -2)
    PN = matrix_power(stack, N)
    PN1 = PN @ stack
    PhiN: Mat = (PN[:, 0, 0], PN[:, 0, 1], PN[:, 1, 0], PN[:, 1, 1])
    PhiN1: Mat = (PN1[:, 0, 0], PN1[:, 0, 1], PN1[:, 1, 0], PN1[:, 1, 1])

    delta = (m0b[0] - m_inf[0], m0b[1] - m_inf[1])
    Y: Sym = (
        P0b[0] - P_inf[0] + delta[0] * delta[0],
        P0b[1] - P_inf[1] + delta[0] * delta[1],
        P0b[2] - P_inf[2] + delta[1] * delta[1],
    )
    A1 = _congruence(P, Y)
    A2 = _congruence(PhiN1, Y)
    X = _solve(inv, (A1[0] - A2[0], A1[1] - A2[1], A1[2] - A2[2]))
    F_delta = _matvec(
        Minv, _matvec((P[0] - PhiN1[0], P[1] - PhiN1[1], P[2] - PhiN1[2], P[3] - PhiN1[3]), delta)
    )
    S: Sym = (
        P_inf[0] + m_inf[0] * m_inf[0],
        P_inf[1] + m_inf[0] * m_inf[1],
        P_inf[2] + m_inf[1] * m_inf[1],
    )
    value = N * _trace(Q, S) + _trace(Q, X) + 2.0 * _quad(m_inf, Q, F_delta)
    if qt[0] or qt[2]:
        MN = _congruence(PhiN, Y)
        value = value + _trace(QT, (S[0] + MN[0], S[1] + MN[1], S[2] + MN[2]))
        value = value + 2.0 * _quad(m_inf, QT, _matvec(PhiN, delta))
    bad = np.flatnonzero(~((cond <= MAX_CONDITION) & (cond_m <= MAX_CONDITION)))
    if bad.size:
        # the doubling in the model's coordinates (the unbalanced step)
        Phi_b = np.stack(
            [
                np.stack([p11[bad], p12[bad]], -1),
                np.stack([p21[bad], p22[bad]], -1),
            ],
            -2,
        )
        g_b = np.stack([g1[bad], g2[bad]], -1)
        W_b = np.stack([np.stack([w11[bad], w12[bad]], -1), np.stack([w12[bad], w22[bad]], -1)], -2)
        Qm, QTm = np.diag([q[0], q[2]]), np.diag([qt[0], qt[2]])
        value = np.array(value, dtype=float, copy=True)
        value[bad] = doubling_cost(Phi_b, g_b, W_b, N, m0v, P0m, Qm, QTm)
    return np.asarray(value)
