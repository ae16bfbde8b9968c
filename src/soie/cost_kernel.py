"""The one-joint closed-form cost of :mod:`soie.cost_1joint`, compiled (numba), item by item.

The same arithmetic as :func:`soie.cost_1joint.one_joint_cost` on scalars: the
Cayley-Hamilton step, the balance, the mean and Stein solves written out, ``Phi^N`` by the
squaring chain, the sums. A lambda grid is then one call of a compiled loop instead of a few
hundred array operations, so that the grid, its zooms and an 8 x 8 map cost little more than
their arithmetic. An item whose Stein solve is ill-conditioned (a condition number above
:data:`soie.power_sums.MAX_CONDITION`) is summed by doubling the 7 x 7 moment map in the
same loop (:func:`soie.power_sums.power_and_sum`'s recursion); one whose step needs the
general discretisation (``|det Abar| dt^2 < 1e-2``) is flagged and left to
:func:`soie.cost_1joint.one_joint_cost`'s array path.

numba is imported on first use; without it :data:`AVAILABLE` is False and the array version
is used.
"""

from __future__ import annotations

import importlib.util
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["AVAILABLE", "one_joint_sums"]

FloatArray = NDArray[np.float64]

#: numba can be imported: :func:`one_joint_sums` is compiled on first use.
AVAILABLE = importlib.util.find_spec("numba") is not None

_compiled: Any = None


def _mm(
    a11: float, a12: float, a21: float, a22: float, b11: float, b12: float, b21: float, b22: float
) -> tuple[float, float, float, float]:
    return (
        a11 * b11 + a12 * b21,
        a11 * b12 + a12 * b22,
        a21 * b11 + a22 * b21,
        a21 * b12 + a22 * b22,
    )


def _doubling(
    p11: float,
    p12: float,
    p21: float,
    p22: float,
    g1: float,
    g2: float,
    w11: float,
    w12: float,
    w22: float,
    N: int,
    consts: FloatArray,
) -> float:  # pragma: no cover - compiled
    """The sums by doubling the 7 x 7 map of (vec M, m, 1) (soie.power_sums.power_and_sum)."""
    q0, q2, qt0, qt2 = consts[6], consts[7], consts[8], consts[9]
    m00, m01, P000, P001, P011 = consts[10], consts[11], consts[12], consts[13], consts[14]
    Phi = np.array([[p11, p12], [p21, p22]])
    g = np.array([g1, g2])
    W = np.array([[w11, w12], [w12, w22]])
    T = np.zeros((7, 7))
    for i in range(2):
        for j in range(2):
            row = 2 * i + j
            for k in range(2):
                for m in range(2):
                    T[row, 2 * k + m] = Phi[i, k] * Phi[j, m]
                T[row, 4 + k] = Phi[i, k] * g[j] + g[i] * Phi[j, k]
            T[row, 6] = g[i] * g[j] + W[i, j]
        for k in range(2):
            T[4 + i, 4 + k] = Phi[i, k]
        T[4 + i, 6] = g[i]
    T[6, 6] = 1.0
    pow_acc = np.eye(7)
    sum_acc = np.zeros((7, 7))
    pow_k = T.copy()
    sum_k = T.copy()
    n = N
    while n:
        if n & 1:
            sum_acc = sum_acc + pow_acc @ sum_k
            pow_acc = pow_acc @ pow_k
        n >>= 1
        if n:
            sum_k = sum_k + pow_k @ sum_k
            pow_k = pow_k @ pow_k
    y0 = np.array(
        [P000 + m00 * m00, P001 + m00 * m01, P001 + m01 * m00, P011 + m01 * m01, m00, m01, 1.0]
    )
    run = 0.0
    term = 0.0
    for r, (qr, qtr) in enumerate(((q0, qt0), (q2, qt2))):
        idx = 3 * r  # vec M entries (0, 0) and (1, 1)
        sr = 0.0
        tr = 0.0
        for col in range(7):
            sr += sum_acc[idx, col] * y0[col]
            tr += pow_acc[idx, col] * y0[col]
        run += qr * sr
        term += qtr * tr
    return run + term


def _sums(
    lam: FloatArray,
    A: FloatArray,
    s_mean: FloatArray,
    s_var: FloatArray,
    consts: FloatArray,
    N: int,
    value: FloatArray,
    ok: NDArray[np.bool_],
) -> None:  # pragma: no cover - compiled; its array twin is soie.cost_1joint.one_joint_cost
    """Fill ``value`` and ``ok`` for each item (see :func:`one_joint_sums`)."""
    B0, B1, H0, H1, rho, dt = consts[0], consts[1], consts[2], consts[3], consts[4], consts[5]
    q0, q2, qt0, qt2 = consts[6], consts[7], consts[8], consts[9]
    m00, m01, P000, P001, P011 = consts[10], consts[11], consts[12], consts[13], consts[14]
    max_cond = consts[15]
    terminal = qt0 != 0.0 or qt2 != 0.0
    for i in range(lam.shape[0]):
        la = lam[i]
        h1, h2 = H0 + la, H1 + rho * la
        x11, x12 = (A[i, 0, 0] - B0 * h1) * dt, (A[i, 0, 1] - B0 * h2) * dt
        x21, x22 = (A[i, 1, 0] - B1 * h1) * dt, (A[i, 1, 1] - B1 * h2) * dt
        s = 0.5 * (x11 + x22)
        det = x11 * x22 - x12 * x21
        if not abs(det) >= 1e-2:
            ok[i] = False
            value[i] = np.nan
            continue
        k = s * s - det
        r = math.sqrt(abs(k))
        if k >= 0 and r > 700.0:
            # cosh overflows while e^s underflows (a very stiff, very damped loop): the
            # product from the eigenvalues' own exponentials, as in soie.cost_1joint.
            up, down = math.exp(s + r), math.exp(s - r)
            ec, esh = 0.5 * (up + down), 0.5 * (up - down) / r
            p11 = ec + esh * (x11 - s)
            p22 = ec + esh * (x22 - s)
            p12 = esh * x12
            p21 = esh * x21
        else:
            if k >= 0:
                c = math.cosh(r)
                num = math.sinh(r)
            else:
                c = math.cos(r)
                num = math.sin(r)
            sh = num / r if r > 0 else 1.0
            e = math.exp(s)
            p11 = e * (c + sh * (x11 - s))
            p22 = e * (c + sh * (x22 - s))
            p12 = e * sh * x12
            p21 = e * sh * x21
        v1 = (p11 - 1.0) * B0 + p12 * B1
        v2 = p21 * B0 + (p22 - 1.0) * B1
        G1 = (x22 * v1 - x12 * v2) / det * dt
        G2 = (x11 * v2 - x21 * v1) / det * dt
        sm, sv = s_mean[i], s_var[i]
        g1, g2 = G1 * sm, G2 * sm
        w11, w12, w22 = G1 * sv * G1, G1 * sv * G2, G2 * sv * G2
        # balance
        ratio = abs(p21) / abs(p12) if p12 != 0.0 else math.inf
        ex = np.rint(0.5 * math.log2(ratio)) if (ratio > 0.0 and math.isfinite(ratio)) else 0.0
        sc = 2.0**ex
        P11, P12, P21, P22 = p11, p12 * sc, p21 / sc, p22
        gb1, gb2 = g1, g2 / sc
        W1, W2, W3 = w11, w12 / sc, w22 / (sc * sc)
        mb0, mb1 = m00, m01 / sc
        Pb1, Pb2, Pb3 = P000, P001 / sc, P011 / (sc * sc)
        Q1, Q3 = q0, q2 * sc * sc
        QT1, QT3 = qt0, qt2 * sc * sc
        # mean: (I - Phi)^-1
        d11, d12, d21, d22 = 1.0 - P11, -P12, -P21, 1.0 - P22
        det_m = d11 * d22 - d12 * d21
        if det_m == 0.0:
            value[i] = _doubling(p11, p12, p21, p22, g1, g2, w11, w12, w22, N, consts)
            ok[i] = True
            continue
        inv_dm = 1.0 / det_m
        M11, M12, M21, M22 = d22 * inv_dm, -d12 * inv_dm, -d21 * inv_dm, d11 * inv_dm
        cond_m = max(abs(d11) + abs(d21), abs(d12) + abs(d22)) * max(
            abs(M11) + abs(M21), abs(M12) + abs(M22)
        )
        mi1 = M11 * gb1 + M12 * gb2
        mi2 = M21 * gb1 + M22 * gb2
        # Stein operator on symmetric matrices, its inverse and condition number
        l11, l12, l13 = 1.0 - P11 * P11, -2.0 * P11 * P12, -P12 * P12
        l21, l22, l23 = -P11 * P21, 1.0 - (P11 * P22 + P12 * P21), -P12 * P22
        l31, l32, l33 = -P21 * P21, -2.0 * P21 * P22, 1.0 - P22 * P22
        c11, c12, c13 = l22 * l33 - l23 * l32, l23 * l31 - l21 * l33, l21 * l32 - l22 * l31
        dS = l11 * c11 + l12 * c12 + l13 * c13
        if dS == 0.0:
            value[i] = _doubling(p11, p12, p21, p22, g1, g2, w11, w12, w22, N, consts)
            ok[i] = True
            continue
        inv_d = 1.0 / dS
        i11, i21, i31 = c11 * inv_d, c12 * inv_d, c13 * inv_d
        i12 = (l13 * l32 - l12 * l33) * inv_d
        i22 = (l11 * l33 - l13 * l31) * inv_d
        i32 = (l12 * l31 - l11 * l32) * inv_d
        i13 = (l12 * l23 - l13 * l22) * inv_d
        i23 = (l13 * l21 - l11 * l23) * inv_d
        i33 = (l11 * l22 - l12 * l21) * inv_d
        norm_l = max(
            max(abs(l11) + abs(l21) + abs(l31), abs(l12) + abs(l22) + abs(l32)),
            abs(l13) + abs(l23) + abs(l33),
        )
        norm_i = max(
            max(abs(i11) + abs(i21) + abs(i31), abs(i12) + abs(i22) + abs(i32)),
            abs(i13) + abs(i23) + abs(i33),
        )
        cond = norm_l * norm_i
        if not (cond <= max_cond and cond_m <= max_cond):
            # near the unit circle: doubling, in the model's coordinates
            value[i] = _doubling(p11, p12, p21, p22, g1, g2, w11, w12, w22, N, consts)
            ok[i] = True
            continue
        Pi1 = i11 * W1 + i12 * W2 + i13 * W3
        Pi2 = i21 * W1 + i22 * W2 + i23 * W3
        Pi3 = i31 * W1 + i32 * W2 + i33 * W3
        # Phi^N (squaring chain, the order of soie.power_sums.matrix_power), Phi^{N+1}
        n = N
        have = False
        o11, o12, o21, o22 = 1.0, 0.0, 0.0, 1.0
        b11, b12, b21, b22 = P11, P12, P21, P22
        while n:
            if n & 1:
                if have:
                    o11, o12, o21, o22 = _mm(o11, o12, o21, o22, b11, b12, b21, b22)
                else:
                    o11, o12, o21, o22 = b11, b12, b21, b22
                    have = True
            n >>= 1
            if n:
                b11, b12, b21, b22 = _mm(b11, b12, b21, b22, b11, b12, b21, b22)
        N11, N12, N21, N22 = _mm(o11, o12, o21, o22, P11, P12, P21, P22)
        dl1, dl2 = mb0 - mi1, mb1 - mi2
        Y1 = Pb1 - Pi1 + dl1 * dl1
        Y2 = Pb2 - Pi2 + dl1 * dl2
        Y3 = Pb3 - Pi3 + dl2 * dl2
        # P Y P' - Phi^{N+1} Y Phi^{N+1}'
        a1, a2 = P11 * Y1 + P12 * Y2, P11 * Y2 + P12 * Y3
        bb1, bb2 = P21 * Y1 + P22 * Y2, P21 * Y2 + P22 * Y3
        A11, A12, A22 = P11 * a1 + P12 * a2, P21 * a1 + P22 * a2, P21 * bb1 + P22 * bb2
        a1, a2 = N11 * Y1 + N12 * Y2, N11 * Y2 + N12 * Y3
        bb1, bb2 = N21 * Y1 + N22 * Y2, N21 * Y2 + N22 * Y3
        C11, C12, C22 = N11 * a1 + N12 * a2, N21 * a1 + N22 * a2, N21 * bb1 + N22 * bb2
        R1, R2, R3 = A11 - C11, A12 - C12, A22 - C22
        X1 = i11 * R1 + i12 * R2 + i13 * R3
        X3 = i31 * R1 + i32 * R2 + i33 * R3
        e1 = (P11 - N11) * dl1 + (P12 - N12) * dl2
        e2 = (P21 - N21) * dl1 + (P22 - N22) * dl2
        F1 = M11 * e1 + M12 * e2
        F2 = M21 * e1 + M22 * e2
        S1 = Pi1 + mi1 * mi1
        S3 = Pi3 + mi2 * mi2
        # Q is diagonal (soie.cost.weight_matrices): q12 = 0
        val = N * (Q1 * S1 + Q3 * S3) + (Q1 * X1 + Q3 * X3)
        val = val + 2.0 * (mi1 * (Q1 * F1) + mi2 * (Q3 * F2))
        if terminal:
            a1, a2 = o11 * Y1 + o12 * Y2, o11 * Y2 + o12 * Y3
            bb1, bb2 = o21 * Y1 + o22 * Y2, o21 * Y2 + o22 * Y3
            MN1, MN3 = o11 * a1 + o12 * a2, o21 * bb1 + o22 * bb2
            val = val + (QT1 * (S1 + MN1) + QT3 * (S3 + MN3))
            f1 = o11 * dl1 + o12 * dl2
            f2 = o21 * dl1 + o22 * dl2
            val = val + 2.0 * (mi1 * (QT1 * f1) + mi2 * (QT3 * f2))
        value[i] = val
        ok[i] = True


def _compile() -> Any:
    """The compiled :func:`_sums` (built once; numba caches it on disk)."""
    global _compiled, _mm, _doubling
    if _compiled is None:
        import numba

        _mm = numba.njit(cache=True, inline="always")(_mm)
        _doubling = numba.njit(cache=True, error_model="numpy")(_doubling)
        _compiled = numba.njit(cache=True, error_model="numpy")(_sums)
    return _compiled


def one_joint_sums(
    lam: FloatArray,
    A: FloatArray,
    s_mean: FloatArray,
    s_var: FloatArray,
    consts: FloatArray,
    N: int,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """The running and terminal sums of one-joint loops, item by item (compiled).

    Parameters
    ----------
    lam : ndarray, shape (b,)
        lambda of each item, dimensionless.
    A : ndarray, shape (b, 2, 2)
        The open loop of each item (A of :class:`soie.model.LinearAgent`), 1/s and 1/s^2.
    s_mean, s_var : ndarray, shape (b,)
        Mean (Nm) and variance (Nm^2) of the held torque noise.
    consts : ndarray, shape (16,)
        ``B_1, B_2, H_1, H_2, rho, dt, Q_11, Q_22, QT_11, QT_22, m0 (2), P0_11, P0_12,
        P0_22, MAX_CONDITION``.
    N : int
        Number of steps.

    Returns
    -------
    value : ndarray, shape (b,)
        ``sum_i tr(Q M_i) + tr(Q_T M_N)``; NaN where ``ok`` is False.
    ok : ndarray of bool, shape (b,)
        False where the item needs the general path (weak stiffness or ill-conditioned).
    """
    b = lam.shape[0]
    value = np.empty(b)
    ok = np.empty(b, dtype=bool)
    # Writable C-contiguous copies: numba compiles one specialisation per array layout and
    # read-only flag (a broadcast view is read-only), each about 5 s on a fresh cache.
    args = [np.require(x, np.float64, ["C", "W"]) for x in (lam, A, s_mean, s_var, consts)]
    _compile()(*args, int(N), value, ok)
    return value, ok
