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

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie.cost import effort_term, weight_matrices
from soie.model import LinearAgent, NoiseModel
from soie.moments import Moments, discrete_step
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


def _as_generator(
    seed: int | np.random.SeedSequence | np.random.Generator | None,
) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    return np.random.default_rng(seed)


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
) -> MonteCarloResult:
    """Sample M paths of the discrete tracking-error model and estimate Jbar.

    Parameters
    ----------
    agent, noise, cost
        Model, noise condition(s) (batch broadcasts with ``lam``) and cost.
    lam : array_like, shape (*batch,) or (*batch, n)
        Impedance parameters; all share the same noise draws.
    n_paths : int
        M, the number of sample paths (paper: 500).
    seed : int, SeedSequence or Generator
        Source of the draws. An int or SeedSequence gives the same draws on every call,
        which makes the cost a deterministic function of lambda; a Generator is consumed.
    scheme : {"exact", "euler"}
        One-step map.
    substeps : int
        Euler sub-steps per dt (e.g. 10 for 1 ms at dt = 0.01 s); ignored for "exact".
    return_moments : bool
        Also return m_hat and P_hat at every step (memory: batch x N x (2n)^2 floats).
    """
    if scheme not in SCHEMES:
        raise InputError(f"unknown Monte Carlo scheme {scheme!r}: use one of {', '.join(SCHEMES)}")
    if int(n_paths) != n_paths or n_paths < 2:
        raise InputError(f"the number of paths must be an integer >= 2, got {n_paths!r}")
    if int(substeps) != substeps or substeps < 1:
        raise InputError(f"substeps must be an integer >= 1, got {substeps!r}")
    M = int(n_paths)
    rng = _as_generator(seed)
    a = agent.as_lambda(lam)
    n = agent.n
    d = 2 * n
    N = cost.n_steps
    dt = cost.dt_s
    Lt = agent.gain(a)
    Lp = Lt[..., :, :n]  # (*b, n, n)
    Hp = agent.H[:, :n]
    batch = np.broadcast_shapes(
        a.shape[:-1], noise.own_bias_deg.shape[:-1], noise.partner_bias_deg.shape[:-1]
    )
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
    z = np.zeros((*batch, M, d))
    per_path = np.zeros((*batch, M))
    mean = cov = None
    if return_moments:
        mean = np.zeros((*batch, N + 1, d))
        cov = np.zeros((*batch, N + 1, d, d))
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
            if return_moments:
                assert mean is not None and cov is not None
                mh = z.mean(axis=-2)
                e = z - mh[..., None, :]
                mean[..., k, :] = mh
                cov[..., k, :, :] = np.einsum("...mi,...mj->...ij", e, e) / M
        per_path += (z * z) @ qtdiag
        value = per_path.mean(axis=-1) + effort_term(np.broadcast_to(a, (*batch, n)), cost)
        se = per_path.std(axis=-1, ddof=1) / np.sqrt(M)
    moments = None
    if return_moments:
        assert mean is not None and cov is not None
        moments = Moments(time_s=np.arange(N + 1, dtype=float) * dt, mean=mean, cov=cov)
    return MonteCarloResult(
        cost=value, cost_se=se, moments=moments, n_paths=M, scheme=scheme, substeps=int(substeps)
    )
