"""The sums of :mod:`soie.sampled`, compiled (numba), item by item.

The same doubling as :func:`soie.sampled.doubling_sums`, with the augmented 5 x 5 step's
blocks written out on 4 x 4 matrices (the power, the mean, the noise's plain and weighted
sums, the sums of the mean and of its outer products): the record step from one control
period, then ``sum_s P_s = N G_N - H_N`` and ``sum_s m_s m_s'`` over the record samples.
A lambda grid of a whole map is one call of a compiled loop instead of some forty stacked
array products per level, which keeps the sampled reading's equilibria fast.

numba is imported on first use; without it :data:`AVAILABLE` is False and
:func:`soie.sampled.doubling_sums` (numpy) is used.
"""

from __future__ import annotations

import importlib.util
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["AVAILABLE", "sampled_sums_compiled"]

FloatArray = NDArray[np.float64]

#: numba can be imported: :func:`sampled_sums_compiled` is compiled on first use.
AVAILABLE = importlib.util.find_spec("numba") is not None

_compiled: Any = None


def _mm(a: FloatArray, b: FloatArray, out: FloatArray) -> None:  # pragma: no cover - compiled
    """``out = a b`` (4 x 4)."""
    for i in range(4):
        for j in range(4):
            s = 0.0
            for k in range(4):
                s += a[i, k] * b[k, j]
            out[i, j] = s


def _mv(a: FloatArray, v: FloatArray, out: FloatArray) -> None:  # pragma: no cover - compiled
    """``out = a v`` (4 x 4 times 4)."""
    for i in range(4):
        s = 0.0
        for k in range(4):
            s += a[i, k] * v[k]
        out[i] = s


def _add_sandwich(
    a: FloatArray, y: FloatArray, c: float, z: FloatArray, tmp: FloatArray, out: FloatArray
) -> None:  # pragma: no cover - compiled
    """``out += a (y + c z) a'`` for symmetric y, z (4 x 4)."""
    for i in range(4):
        for j in range(4):
            s = 0.0
            for k in range(4):
                s += a[i, k] * (y[k, j] + c * z[k, j])
            tmp[i, j] = s
    for i in range(4):
        for j in range(i, 4):
            s = 0.0
            for k in range(4):
                s += tmp[i, k] * a[j, k]
            out[i, j] += s
            if j != i:
                out[j, i] += s


def _combine(
    Pa: FloatArray,
    ma: FloatArray,
    Ga: FloatArray,
    Ha: FloatArray,
    Sa: FloatArray,
    ua: FloatArray,
    a: int,
    Pk: FloatArray,
    mk: FloatArray,
    Gk: FloatArray,
    Hk: FloatArray,
    Sk: FloatArray,
    uk: FloatArray,
    k: int,
    sums: bool,
    t4: FloatArray,
    t44: FloatArray,
    v: FloatArray,
) -> None:  # pragma: no cover - compiled
    """Block a (in place) followed by block k: the rules of :func:`soie.sampled.doubling_sums`.

    P: the power; m: the mean after the block from zero; G, H: the noise's plain and
    j-weighted sums; S, u: the sums of m_j m_j' and of m_j over the block (``sums``).
    """
    if sums:
        _add_sandwich(Pa, Hk, float(a), Gk, t44, Ha)
        # S += Pa Sk Pa' + Pa uk ma' + ma uk' Pa' + k ma ma'
        _add_sandwich(Pa, Sk, 0.0, Sk, t44, Sa)
        _mv(Pa, uk, v)
        for i in range(4):
            for j in range(4):
                Sa[i, j] += v[i] * ma[j] + ma[i] * v[j] + k * ma[i] * ma[j]
        for i in range(4):
            ua[i] += v[i] + k * ma[i]
    _add_sandwich(Pa, Gk, 0.0, Gk, t44, Ga)
    _mv(Pa, mk, v)
    for i in range(4):
        ma[i] += v[i]
    _mm(Pa, Pk, t4)
    Pa[:, :] = t4


def _blocks(
    Phi: FloatArray,
    g: FloatArray,
    W: FloatArray,
    N: int,
    sums: bool,
    out: tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray],
    scratch: tuple[FloatArray, ...],
) -> None:  # pragma: no cover - compiled
    """The N-step block from zero: ``out = (Phi^N, m_N, G_N, H_N, S_N, u_N)``."""
    Pa, ma, Ga, Ha, Sa, ua = out
    Pk, mk, Gk, Hk, Sk, uk, Pc, mc, Gc, Hc, Sc, uc, t4, t44, v = scratch
    Pk[:, :] = Phi
    mk[:] = g
    Gk[:, :] = W
    Hk[:, :] = 0.0
    Sk[:, :] = 0.0  # the one-step block: m_0 = 0 only
    uk[:] = 0.0
    for i in range(4):
        for j in range(4):
            Pa[i, j] = 1.0 if i == j else 0.0
    ma[:] = 0.0
    Ga[:, :] = 0.0
    Ha[:, :] = 0.0
    Sa[:, :] = 0.0
    ua[:] = 0.0
    a = 0
    k = 1
    while True:
        if N & 1:
            _combine(Pa, ma, Ga, Ha, Sa, ua, a, Pk, mk, Gk, Hk, Sk, uk, k, sums, t4, t44, v)
            a += k
        N >>= 1
        if N == 0:
            break
        Pc[:, :] = Pk
        mc[:] = mk
        Gc[:, :] = Gk
        Hc[:, :] = Hk
        Sc[:, :] = Sk
        uc[:] = uk
        _combine(Pk, mk, Gk, Hk, Sk, uk, k, Pc, mc, Gc, Hc, Sc, uc, k, sums, t4, t44, v)
        k *= 2


def _sums(
    Phi1: FloatArray,
    g1: FloatArray,
    W1: FloatArray,
    r: int,
    N: int,
    out_m: FloatArray,
    out_P: FloatArray,
    out_M: FloatArray,
) -> None:  # pragma: no cover - compiled
    b = Phi1.shape[0]
    res = (
        np.empty((4, 4)),
        np.empty(4),
        np.empty((4, 4)),
        np.empty((4, 4)),
        np.empty((4, 4)),
        np.empty(4),
    )
    rec = (
        np.empty((4, 4)),
        np.empty(4),
        np.empty((4, 4)),
        np.empty((4, 4)),
        np.empty((4, 4)),
        np.empty(4),
    )
    scratch = (
        np.empty((4, 4)),
        np.empty(4),
        np.empty((4, 4)),
        np.empty((4, 4)),
        np.empty((4, 4)),
        np.empty(4),
        np.empty((4, 4)),
        np.empty(4),
        np.empty((4, 4)),
        np.empty((4, 4)),
        np.empty((4, 4)),
        np.empty(4),
        np.empty((4, 4)),
        np.empty((4, 4)),
        np.empty(4),
    )
    for it in range(b):
        _blocks(Phi1[it], g1[it], W1[it], r, False, rec, scratch)
        _blocks(rec[0], rec[1], rec[2], N, True, res, scratch)
        _, mN, GN, HN, SN, uN = res
        for i in range(4):
            sP = N * GN[i, i] - HN[i, i]
            out_m[it, i] = (uN[i] + mN[i]) / N
            out_P[it, i] = sP / N
            out_M[it, i] = (sP + SN[i, i] + mN[i] * mN[i]) / N


def _compile() -> Any:
    """The compiled :func:`_sums` (built once; numba caches it on disk)."""
    global _compiled, _mm, _mv, _add_sandwich, _combine, _blocks
    if _compiled is None:
        import numba

        _mm = numba.njit(cache=True, fastmath=True)(_mm)
        _mv = numba.njit(cache=True, fastmath=True)(_mv)
        _add_sandwich = numba.njit(cache=True, fastmath=True)(_add_sandwich)
        _combine = numba.njit(cache=True, fastmath=True)(_combine)
        _blocks = numba.njit(cache=True, fastmath=True)(_blocks)
        _compiled = numba.njit(cache=True, fastmath=True)(_sums)
    return _compiled


def sampled_sums_compiled(
    Phi: FloatArray, g: FloatArray, W: FloatArray, record_every: int, n_samples: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Means over the record samples of the mean, variance and second moment (diagonals).

    Parameters
    ----------
    Phi, g, W : ndarray, shapes (b, 4, 4), (b, 4), (b, 4, 4)
        One control period: transition, the held noise's mean and covariance (deg, deg/s).
    record_every, n_samples : int
        Periods per record sample and record samples.

    Returns
    -------
    mean, variance, second : ndarray, shape (b, 4)
        ``(1/N) sum_s m_s``, ``(1/N) sum_s diag P_s``, ``(1/N) sum_s diag(P_s + m_s m_s')``.
    """
    b = Phi.shape[0]
    out = (np.empty((b, 4)), np.empty((b, 4)), np.empty((b, 4)))
    _compile()(
        np.ascontiguousarray(Phi, dtype=float),
        np.ascontiguousarray(g, dtype=float),
        np.ascontiguousarray(W, dtype=float),
        int(record_every),
        int(n_samples),
        *out,
    )
    return out
