"""The paper's Monte Carlo estimate of the SOIE moments and cost (Methods).

M sample paths of the same discrete model as :mod:`soie.moments` (noise held over each
step of dt), from a seeded :class:`numpy.random.Generator`. The same draws are used for
every lambda of a batch and for every call with the same seed (common random numbers),
so a cost curve over lambda is smooth and its minimiser stable. The Methods' estimates are
``m_hat = sum_i z_i / M`` and ``P_hat = sum_i e_i e_i' / M`` with ``e_i = z_i - m_hat``;
then ``m_hat' Q m_hat + tr(Q P_hat) = sum_i z_i' Q z_i / M``, whose spread over paths
gives the standard error of the cost.

``scheme="euler"`` replaces the exact one-step map by explicit Euler–Maruyama with
``substeps`` sub-steps per dt (the noise sample still held over dt). It is a labelled
comparison only: at dt = 0.01 s it diverges (SPEC §2).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie.cost import effort_term, weight_matrices
from soie.model import LinearAgent, NoiseModel
from soie.moments import Moments, discrete_step
from soie.montecarlo_kernel import exact_paths
from soie.params import CostParams

__all__ = ["SCHEMES", "MonteCarloResult", "monte_carlo"]

#: The one-step schemes: the exact map, or explicit Euler–Maruyama (comparison only).
SCHEMES = ("exact", "euler")


@dataclass(frozen=True, eq=False)
class MonteCarloResult:
    """Monte Carlo estimate of the cost (and optionally the moments) for a batch of lambda.

    Attributes
    ----------
    cost : ndarray, shape (*batch,)
        Jbar(m_hat, P_hat).
    cost_se : ndarray, shape (*batch,)
        Standard error of ``cost`` over paths (std of the per-path cost / sqrt(M)).
    moments : Moments or None
        m_hat, P_hat, shapes (*batch, N + 1, 2n) and (*batch, N + 1, 2n, 2n), when asked.
    n_paths : int
        M.
    scheme : str
        "exact" or "euler".
    substeps : int
        Sub-steps per dt of the Euler scheme (1 for the exact map).
    """

    cost: NDArray[np.float64]
    cost_se: NDArray[np.float64]
    moments: Moments | None
    n_paths: int
    scheme: str
    substeps: int


def _block_seeds(
    seed: int | np.random.SeedSequence | np.random.Generator | None, n_blocks: int
) -> list[np.random.SeedSequence]:
    """One child SeedSequence per block of paths: block b always gets the same stream."""
    if isinstance(seed, np.random.Generator):
        seed = np.random.SeedSequence(int(seed.integers(2**63)))
    elif not isinstance(seed, np.random.SeedSequence):
        seed = np.random.SeedSequence(seed)
    return list(seed.spawn(n_blocks))


@dataclass(frozen=True, eq=False)
class _Block:
    """The sampled sums of one block of paths (to be combined across blocks)."""

    per_path: NDArray[np.float64]  # (*batch, Mb) per-path cost sum_k z_k' Q z_k + terminal
    sum_z: NDArray[np.float64] | None  # (*batch, N + 1, d)
    sum_zz: NDArray[np.float64] | None  # (*batch, N + 1, d, d)


def _simulate_block(
    agent: LinearAgent,
    noise: NoiseModel,
    cost: CostParams,
    a: NDArray[np.float64],
    n_paths: int,
    seed: np.random.SeedSequence,
    scheme: str,
    substeps: int,
    return_moments: bool,
    compiled: bool = True,
) -> _Block:
    """One block of paths: the compiled loop for the exact map, else the array version.

    Parameters
    ----------
    agent, noise, cost : LinearAgent, NoiseModel, CostParams
        As :func:`monte_carlo`.
    a : ndarray, shape (*batch, n)
        lambda.
    n_paths : int
        Paths in the block.
    seed : SeedSequence
        The block's stream.
    scheme : str
        "exact" or "euler".
    substeps : int
        Euler sub-steps per dt.
    return_moments : bool
        Also sum z and z z' over the paths at every step.
    compiled : bool
        The exact map in :mod:`soie.montecarlo_kernel` (default); False: the array version,
        the reference the compiled loop is tested against.

    Returns
    -------
    _Block
        Each path's cost (running and terminal) and the sums when asked.
    """
    rng = np.random.default_rng(seed)
    M = n_paths
    n = agent.n
    d = 2 * n
    N = cost.n_steps
    dt = cost.dt_s
    Lp = agent.gain(a)[..., :, :n]  # (*b, n, n) position block of L'
    Hp = agent.H[:, :n]
    noise_terms = (
        noise.own_bias_deg,
        noise.own_std_deg,
        noise.partner_bias_deg,
        noise.partner_std_deg,
        noise.motor_std_Nm,
    )
    batch = np.broadcast_shapes(a.shape[:-1], *(x.shape[:-1] for x in noise_terms))
    if scheme == "exact":
        Phi, G = discrete_step(agent, a, dt)
        PhiT = np.swapaxes(np.broadcast_to(Phi, (*batch, d, d)), -1, -2)
        GT = np.swapaxes(np.broadcast_to(G, (*batch, d, n)), -1, -2)
    else:
        h = dt / substeps
        AbarT = np.swapaxes(np.broadcast_to(agent.closed_loop(a), (*batch, d, d)), -1, -2)
        BT = agent.B.T
    Q, QT = weight_matrices(cost, n)
    qdiag = np.diag(Q)
    qtdiag = np.diag(QT)
    if scheme == "exact" and compiled:
        with np.errstate(over="ignore", invalid="ignore"):
            zN, per, s1, s2 = exact_paths(
                rng, Phi, G, Lp, Hp, noise_terms, qdiag, M, N, return_moments
            )
            per += (zN * zN) @ qtdiag
        return _Block(per_path=per, sum_z=s1, sum_zz=s2)
    z = np.zeros((*batch, M, d))
    per_path = np.zeros((*batch, M))
    sum_z = np.zeros((*batch, N + 1, d)) if return_moments else None
    sum_zz = np.zeros((*batch, N + 1, d, d)) if return_moments else None
    own_b = noise.own_bias_deg[..., None, :]
    own_s = noise.own_std_deg[..., None, :]
    par_b = noise.partner_bias_deg[..., None, :]
    par_s = noise.partner_std_deg[..., None, :]
    mot_s = noise.motor_std_Nm[..., None, :]
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(1, N + 1):
            xi = rng.standard_normal((M, 3 * n))
            nu = own_b + own_s * xi[:, :n]  # (*, M, n) position sensing noise, deg
            mu = par_b + par_s * xi[:, n : 2 * n]  # haptic noise, deg
            zeta = mot_s * xi[:, 2 * n :]  # motor noise, Nm
            # s = -L' nu + H mu + zeta on the position components (velocity noise is 0)
            s = -np.einsum("...ij,...mj->...mi", Lp, nu) + mu @ Hp.T + zeta
            if scheme == "exact":
                z = z @ PhiT + s @ GT
            else:
                drive = s @ BT
                for _ in range(substeps):
                    z = z + h * (z @ AbarT + drive)
            per_path += (z * z) @ qdiag
            if sum_z is not None and sum_zz is not None:
                sum_z[..., k, :] = z.sum(axis=-2)
                sum_zz[..., k, :, :] = np.einsum("...mi,...mj->...ij", z, z)
        per_path += (z * z) @ qtdiag
    return _Block(per_path=per_path, sum_z=sum_z, sum_zz=sum_zz)


def monte_carlo(
    agent: LinearAgent,
    noise: NoiseModel,
    cost: CostParams,
    lam: ArrayLike,
    *,
    n_paths: int = 500,
    seed: int | np.random.SeedSequence | np.random.Generator | None = 0,
    scheme: str = "exact",
    substeps: int = 1,
    return_moments: bool = False,
    block_paths: int = 250,
    workers: int = 1,
    scheduler: str | None = None,
) -> MonteCarloResult:
    """Sample M paths of the discrete tracking-error model and estimate Jbar.

    Parameters
    ----------
    agent, noise, cost : LinearAgent, NoiseModel, CostParams
        Model, noise condition(s) (batch broadcasts with ``lam``) and cost.
    lam : array_like, shape (*batch,) or (*batch, n)
        Impedance parameters lambda, dimensionless; all share the same noise draws.
    n_paths : int
        M, the number of sample paths (paper: 500).
    seed : int, SeedSequence or Generator
        Source of the draws. Paths come in blocks of ``block_paths``; block b draws from
        the b-th child of ``SeedSequence(seed)``, so an int or SeedSequence gives the same
        draws on every call (the cost is a deterministic function of lambda) and the
        result does not depend on ``workers`` or the scheduler. A Generator is consumed.
    scheme : {"exact", "euler"}
        One-step map.
    substeps : int
        Euler sub-steps per dt (e.g. 10 for 1 ms at dt = 0.01 s); ignored for "exact".
    return_moments : bool
        Also return m_hat and P_hat at every step (memory: batch x N x (2n)^2 floats).
    block_paths : int
        Paths per block (part of the definition of the random stream).
    workers : int
        Local processes for the blocks (joblib).
    scheduler : str, optional
        Address of a dask.distributed scheduler to run the blocks on instead.

    Returns
    -------
    MonteCarloResult
        The cost estimate and its standard error, shape (*batch,), and the moments when
        ``return_moments`` is set.
    """
    from soie.parallel import parallel_map

    if scheme not in SCHEMES:
        raise InputError(f"unknown Monte Carlo scheme {scheme!r}: use one of {', '.join(SCHEMES)}")
    if int(n_paths) != n_paths or n_paths < 2:
        raise InputError(f"the number of paths must be an integer >= 2, got {n_paths!r}")
    if int(substeps) != substeps or substeps < 1:
        raise InputError(f"substeps must be an integer >= 1, got {substeps!r}")
    if int(block_paths) != block_paths or block_paths < 1:
        raise InputError(f"block_paths must be an integer >= 1, got {block_paths!r}")
    M = int(n_paths)
    a = agent.as_lambda(lam)
    n = agent.n
    sizes = [min(block_paths, M - start) for start in range(0, M, int(block_paths))]
    seeds = _block_seeds(seed, len(sizes))
    tasks = [
        (agent, noise, cost, a, size, sq, scheme, int(substeps), return_moments)
        for size, sq in zip(sizes, seeds, strict=True)
    ]
    blocks = parallel_map(_run_block, tasks, workers=workers, scheduler=scheduler)
    per_path = np.concatenate([b.per_path for b in blocks], axis=-1)
    batch = per_path.shape[:-1]
    with np.errstate(over="ignore", invalid="ignore"):
        value = per_path.mean(axis=-1) + effort_term(np.broadcast_to(a, (*batch, n)), cost)
        se = per_path.std(axis=-1, ddof=1) / np.sqrt(M)
    moments = None
    if return_moments:
        s1 = sum(b.sum_z for b in blocks if b.sum_z is not None)
        s2 = sum(b.sum_zz for b in blocks if b.sum_zz is not None)
        mean = np.asarray(s1) / M
        # P_hat = sum_i e_i e_i' / M = sum_i z_i z_i' / M - m_hat m_hat'
        cov = np.asarray(s2) / M - np.einsum("...i,...j->...ij", mean, mean)
        N = cost.n_steps
        moments = Moments(time_s=np.arange(N + 1, dtype=float) * cost.dt_s, mean=mean, cov=cov)
    return MonteCarloResult(
        cost=value, cost_se=se, moments=moments, n_paths=M, scheme=scheme, substeps=int(substeps)
    )


def _run_block(task: tuple[Any, ...]) -> _Block:
    return _simulate_block(*task)
