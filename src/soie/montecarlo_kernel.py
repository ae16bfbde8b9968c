"""The exact-scheme sample paths of :mod:`soie.montecarlo`, compiled (numba), path by path.

The array version steps all paths of every lambda together, one array operation at a
time: each step makes a dozen temporaries of (lambda, path, state) arrays. Here one call
advances a block by a chunk of steps. For one joint without the moments (the optimiser's
case) the block's paths sit side by side, innermost, so that the compiler runs them in SIMD
lanes: the paper's 500-path optimum of one condition, 3.5 s in the array version, takes
0.85 s. Otherwise a general loop steps one path at a time with its state in registers
(faster than the array version, by less). The draws are the array
version's: one ``standard_normal((chunk, M, 3n))`` call gives the same numbers, in the same
order, as ``chunk`` calls of ``standard_normal((M, 3n))`` (a Generator's normals are drawn
one after the other, with nothing carried between calls). The arithmetic is the same
expressions term by term; the products' sums may be rounded in another order (BLAS may fuse
them), so a path's cost agrees to about 1e-14 relative, not to the bit.

numba is imported on first use.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["CHUNK_STEPS", "exact_paths"]

FloatArray = NDArray[np.float64]

#: Steps drawn at once: 256 steps of 250 paths of one joint are 1.5 MB of draws.
CHUNK_STEPS = 256

_compiled: Any = None


def _chunk(
    Phi: FloatArray,
    G: FloatArray,
    Lp: FloatArray,
    Hp: FloatArray,
    own_b: FloatArray,
    own_s: FloatArray,
    par_b: FloatArray,
    par_s: FloatArray,
    mot_s: FloatArray,
    xi: FloatArray,
    qdiag: FloatArray,
    z: FloatArray,
    per_path: FloatArray,
    sum_z: FloatArray,
    sum_zz: FloatArray,
    k0: int,
) -> None:  # pragma: no cover - compiled
    """Advance every path by ``xi``'s steps; ``z``, ``per_path`` and the sums in place."""
    B, M, d = z.shape
    n = Hp.shape[0]
    K = xi.shape[0]
    moments = sum_z.shape[1] > 0
    nu = np.empty(n)
    mu = np.empty(n)
    s = np.empty(n)
    zz = np.empty(d)
    zn = np.empty(d)
    for b in range(B):
        for m in range(M):
            for i in range(d):
                zz[i] = z[b, m, i]
            acc = per_path[b, m]
            for kk in range(K):
                for j in range(n):
                    nu[j] = own_b[b, j] + own_s[b, j] * xi[kk, m, j]
                    mu[j] = par_b[b, j] + par_s[b, j] * xi[kk, m, n + j]
                for i in range(n):
                    lnu = 0.0
                    hmu = 0.0
                    for j in range(n):
                        lnu += Lp[b, i, j] * nu[j]
                        hmu += Hp[i, j] * mu[j]
                    s[i] = -lnu + hmu + mot_s[b, i] * xi[kk, m, 2 * n + i]
                for i in range(d):
                    v = 0.0
                    for j in range(d):
                        v += Phi[b, i, j] * zz[j]
                    w = 0.0
                    for j in range(n):
                        w += G[b, i, j] * s[j]
                    zn[i] = v + w
                q = 0.0
                for i in range(d):
                    zz[i] = zn[i]
                    q += zz[i] * zz[i] * qdiag[i]
                acc += q
                if moments:
                    k = k0 + kk + 1
                    for i in range(d):
                        sum_z[b, k, i] += zz[i]
                        for j in range(d):
                            sum_zz[b, k, i, j] += zz[i] * zz[j]
            per_path[b, m] = acc
            for i in range(d):
                z[b, m, i] = zz[i]


def _chunk_one_joint(
    Phi: FloatArray,
    G: FloatArray,
    Lp: FloatArray,
    Hp: FloatArray,
    own_b: FloatArray,
    own_s: FloatArray,
    par_b: FloatArray,
    par_s: FloatArray,
    mot_s: FloatArray,
    xi: FloatArray,
    qdiag: FloatArray,
    z: FloatArray,
    per_path: FloatArray,
) -> None:  # pragma: no cover - compiled
    """:func:`_chunk` for one joint without the moments: the paths innermost, in SIMD lanes."""
    B, M, _ = z.shape
    K = xi.shape[0]
    h = Hp[0, 0]
    q0 = qdiag[0]
    q1 = qdiag[1]
    z0 = np.empty(M)
    z1 = np.empty(M)
    acc = np.empty(M)
    for b in range(B):
        p00, p01, p10, p11 = Phi[b, 0, 0], Phi[b, 0, 1], Phi[b, 1, 0], Phi[b, 1, 1]
        g0, g1, lp = G[b, 0, 0], G[b, 1, 0], Lp[b, 0, 0]
        ob, osd, pb, psd, msd = own_b[b, 0], own_s[b, 0], par_b[b, 0], par_s[b, 0], mot_s[b, 0]
        for m in range(M):
            z0[m] = z[b, m, 0]
            z1[m] = z[b, m, 1]
            acc[m] = per_path[b, m]
        for kk in range(K):
            for m in range(M):
                nu = ob + osd * xi[kk, m, 0]
                mu = pb + psd * xi[kk, m, 1]
                sk = -(lp * nu) + h * mu + msd * xi[kk, m, 2]
                a0 = (p00 * z0[m] + p01 * z1[m]) + g0 * sk
                a1 = (p10 * z0[m] + p11 * z1[m]) + g1 * sk
                z0[m] = a0
                z1[m] = a1
                acc[m] += a0 * a0 * q0 + a1 * a1 * q1
        for m in range(M):
            z[b, m, 0] = z0[m]
            z[b, m, 1] = z1[m]
            per_path[b, m] = acc[m]


def _compile() -> Any:
    """The compiled :func:`_chunk` and :func:`_chunk_one_joint` (numba caches them on disk)."""
    global _compiled
    if _compiled is None:
        import numba

        jit = numba.njit(cache=True, error_model="numpy")
        _compiled = (jit(_chunk), jit(_chunk_one_joint))
    return _compiled


def _flat(x: FloatArray, batch: tuple[int, ...], tail: tuple[int, ...]) -> FloatArray:
    """``x`` broadcast to ``(*batch, *tail)``, as a writable C-contiguous float64 array of
    shape ``(prod(batch), *tail)`` (one numba type for every input)."""
    full = np.broadcast_to(x, (*batch, *tail)).reshape(-1, *tail)
    return np.require(full, np.float64, ["C", "W"])


def exact_paths(
    rng: np.random.Generator,
    Phi: FloatArray,
    G: FloatArray,
    Lp: FloatArray,
    Hp: FloatArray,
    noise: tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray],
    qdiag: FloatArray,
    n_paths: int,
    n_steps: int,
    return_moments: bool,
) -> tuple[FloatArray, FloatArray, FloatArray | None, FloatArray | None]:
    """Sample ``n_paths`` paths of the exact one-step map for a batch of lambda.

    Parameters
    ----------
    rng : numpy.random.Generator
        The block's stream; ``n_steps * n_paths * 3n`` normals are drawn from it.
    Phi, G : ndarray, shapes (*batch, 2n, 2n) and (*batch, 2n, n)
        The one-step map (:func:`soie.moments.discrete_step`).
    Lp : ndarray, shape (*batch, n, n)
        The position block of the gain L', Nm/deg.
    Hp : ndarray, shape (n, n)
        The connection's position block, Nm/deg.
    noise : tuple of ndarray, each broadcasting to (*batch, n)
        Own bias and std (deg), partner bias and std (deg), motor std (Nm).
    qdiag : ndarray, shape (2n,)
        The running weights.
    n_paths, n_steps : int
        M and N.
    return_moments : bool
        Also sum z and z z' over paths at every step.

    Returns
    -------
    z : ndarray, shape (*batch, M, 2n)
        The states after the last step.
    per_path : ndarray, shape (*batch, M)
        Each path's running cost, sum_k z_k' Q z_k (no terminal term).
    sum_z, sum_zz : ndarray or None, shapes (*batch, N + 1, 2n) and (*batch, N + 1, 2n, 2n)
        The sums over paths at every step (row 0 zero), when asked.
    """
    d, n = G.shape[-2:]
    batch = np.broadcast_shapes(
        Phi.shape[:-2], G.shape[:-2], Lp.shape[:-2], *(x.shape[:-1] for x in noise)
    )
    B = int(np.prod(batch, dtype=np.int64))
    M = int(n_paths)
    f_Phi, f_G, f_L = _flat(Phi, batch, (d, d)), _flat(G, batch, (d, n)), _flat(Lp, batch, (n, n))
    f_noise = [_flat(x, batch, (n,)) for x in noise]
    z = np.zeros((B, M, d))
    per_path = np.zeros((B, M))
    rows = n_steps + 1 if return_moments else 0
    sum_z = np.zeros((B, rows, d))
    sum_zz = np.zeros((B, rows, d, d))
    general, one_joint = _compile()
    Hp_c = np.require(Hp, np.float64, ["C", "W"])
    q_c = np.require(qdiag, np.float64, ["C", "W"])
    for k0 in range(0, n_steps, CHUNK_STEPS):
        xi = rng.standard_normal((min(CHUNK_STEPS, n_steps - k0), M, 3 * n))
        if n == 1 and not return_moments:
            one_joint(f_Phi, f_G, f_L, Hp_c, *f_noise, xi, q_c, z, per_path)
        else:
            general(f_Phi, f_G, f_L, Hp_c, *f_noise, xi, q_c, z, per_path, sum_z, sum_zz, k0)
    out_z = z.reshape(*batch, M, d)
    out_p = per_path.reshape(*batch, M)
    if not return_moments:
        return out_z, out_p, None, None
    return out_z, out_p, sum_z.reshape(*batch, rows, d), sum_zz.reshape(*batch, rows, d, d)
