"""A lean batched kernel of the 1 kHz robot-robot plant in its linear regime.

The plant of :func:`soie.sim.dyad.simulate_dyad` without saturation, watchdog trips,
encoder quantisation or torque-sensor effects (none of which the control law sees in the
linear regime) is a linear system. In the error coordinates

``e = x - r,   x = [q_1, q_2, qdot_1, qdot_2],   r = [q*, q*, q*', q*']``  (rad, rad/s)

one 1 ms control step of :func:`~soie.sim.dyad.simulate_dyad` is exactly

``e[k+1] = (Phi - Gamma F) e[k] + Gamma (K nu[k] + zeta[k]) + g[k]``

with ``Phi, Gamma`` the exact zero-order-hold step of the handles and spring
(:class:`~soie.sim.dyad.DyadPlant`), ``F = [diag K, diag D]`` the two controllers' gains
(Nm/rad, Nm s/rad), ``nu`` the sensing noise of each robot (rad, one sample per step),
``zeta`` a motor torque noise held over the step (Nm) and
``g[k] = Phi r[k] - r[k+1] + I_ff Gamma [1, 1] q*''(t_k)`` the target's part: what the
held feedforward and the (optional) relaxed hands leave of the target. It does not depend
on the controllers. Because the control torque is held over the step, the closed loop is
``Phi - Gamma F``: the plant's matrix exponential is computed once, not one per gain pair.

Ten steps (one 100 Hz sample) are composed into one exact block map, so that the time
loop runs once per recorded sample:

``e[s+1] = A^R e[s] + sum_j A^(R-1-j) (Gamma K nu_j + Gamma zeta_j) + c + Re(V e^{i w t})``

where the target part is carried exactly through the two frequencies of the multisine,
``q* = (A/2) [cos((alpha - beta) t*) - cos((alpha + beta) t*)]``.

Noise is streamed in chunks of steps and shared by the controllers (common random
numbers): path p of condition c draws from its own generator :func:`path_generator`,
first the start phase t0 (one of the target's zeros), then one block of standard normals
``(n_steps, 4)`` with columns ``[nu_1, nu_2, zeta_1, zeta_2]`` (:func:`draw_path`), in
the same order whatever the chunk size, the number of paths or the other conditions.
Only running sums are kept (:class:`LinearDyadStats`); never a (paths x steps) array.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie.model import DEG_PER_RAD
from soie.sim.dyad import DyadParams, DyadPlant
from soie.sim.target import ROBOT_ROBOT_TARGET, TargetSpec

__all__ = [
    "NOISE_COLUMNS",
    "LinearDyadStats",
    "draw_path",
    "path_generator",
    "simulate_linear_dyad",
]

FloatArray = NDArray[np.float64]

#: The columns of each path's standard normal draws, in order.
NOISE_COLUMNS: tuple[str, ...] = ("nu_1", "nu_2", "zeta_1", "zeta_2")


def path_generator(seed: np.random.SeedSequence, path: int) -> np.random.Generator:
    """The generator of one path of a condition: the child ``path`` of ``seed``.

    It is ``SeedSequence(seed.entropy, spawn_key=seed.spawn_key + (path,))``, the child
    :meth:`numpy.random.SeedSequence.spawn` would give, built directly so that ``seed`` is
    not consumed: path p draws the same numbers whatever the number of paths.

    Parameters
    ----------
    seed : numpy.random.SeedSequence
        The condition's seed (e.g. :func:`soie.experiments.robot_robot.trial_seed`).
    path : int
        Path index, >= 0.

    Returns
    -------
    numpy.random.Generator
        A PCG64 generator.
    """
    child = np.random.SeedSequence(
        seed.entropy, spawn_key=(*seed.spawn_key, int(path)), pool_size=seed.pool_size
    )
    return np.random.default_rng(child)


def draw_path(
    rng: np.random.Generator, zeros_s: FloatArray, n_steps: int
) -> tuple[float, FloatArray]:
    """All the random numbers of one path, in the kernel's order (for tests and replays).

    Parameters
    ----------
    rng : numpy.random.Generator
        The path's generator (:func:`path_generator`), fresh.
    zeros_s : ndarray, shape (n_zeros,)
        Candidate start phases, s (:meth:`soie.sim.target.TargetSpec.zeros`).
    n_steps : int
        Control steps of the trial.

    Returns
    -------
    t0_s : float
        The start phase, s.
    normals : ndarray, shape (n_steps, 4)
        Standard normals, columns :data:`NOISE_COLUMNS`: the sensing noise of robot i is
        ``bias_i + std_i * nu_i`` (deg), its motor noise ``motor_std_i * zeta_i`` (Nm).
    """
    t0 = float(zeros_s[rng.integers(0, zeros_s.size)])
    return t0, rng.standard_normal((int(n_steps), 4))


@dataclass(frozen=True, eq=False)
class LinearDyadStats:
    """Running sums of the recorded error of a batched run (SI units: rad, rad/s).

    The error is ``e = [q_1 - q*, q_2 - q*, qdot_1 - q*', qdot_2 - q*']`` sampled after
    every ``record_every`` control steps, at ``time_s`` (10 ms, 20 ms, ..., T for the
    robot-robot trial: the SOIE grid's times i = 1..N; the error at t = 0 is the initial
    one). "Mean over samples" below is the plain mean over those n_samples times.

    Attributes
    ----------
    time_s : ndarray, shape (n_samples,)
        Sample times, s.
    t0_s : ndarray, shape (n_cond, n_paths)
        Start phase of each path, s.
    path_mean : ndarray, shape (n_cond, n_ctrl, n_paths, 4)
        Mean over samples of e, per path.
    path_sq : ndarray, shape (n_cond, n_ctrl, n_paths, 4)
        Mean over samples of e^2, per path.
    path_cross : ndarray, shape (n_cond, n_ctrl, n_paths, 4)
        Mean over samples of ``e * m_t``, with m_t the across-path mean at sample t (for
        the jackknife of the variance).
    sample_mean_sq : ndarray, shape (n_cond, n_ctrl, 4)
        Mean over samples of m_t^2.
    max_feedback_Nm : ndarray, shape (n_cond, n_ctrl, 2)
        Largest ``|K_i (delta_nu_i - m_q,i) - D_i m_qdot,i|`` over the initial state and
        the samples, with m the across-path mean error: the mean feedback torque, Nm, a
        check that the linear regime holds (the motor saturates at 15.38 Nm; the noise
        adds about ``K_i sigma_nu`` to it).
    trajectories : ndarray or None
        The samples themselves, shape (n_samples, n_cond, n_ctrl, n_paths, 4), when
        asked for (small batches only).
    """

    time_s: FloatArray
    t0_s: FloatArray
    path_mean: FloatArray
    path_sq: FloatArray
    path_cross: FloatArray
    sample_mean_sq: FloatArray
    max_feedback_Nm: FloatArray
    trajectories: FloatArray | None = None

    @property
    def n_paths(self) -> int:
        """Paths per (condition, controller)."""
        return int(self.path_mean.shape[2])

    @property
    def n_samples(self) -> int:
        """Recorded samples per path."""
        return int(self.time_s.size)

    def mean(self) -> FloatArray:
        """Mean of e over samples and paths, shape (n_cond, n_ctrl, 4), rad and rad/s."""
        return np.asarray(self.path_mean.mean(axis=2))

    def mean_se(self) -> FloatArray:
        """Standard error of :meth:`mean` (paths are independent), same shape and units."""
        M = self.n_paths
        return np.asarray(self.path_mean.std(axis=2, ddof=1) / math.sqrt(M))

    def variance(self) -> FloatArray:
        """Mean over samples of the across-path variance (ddof = 1), shape (n_cond, n_ctrl, 4).

        Returns
        -------
        ndarray
            rad^2 and (rad/s)^2.
        """
        M = self.n_paths
        return np.asarray(M / (M - 1) * (self.path_sq.mean(axis=2) - self.sample_mean_sq))

    def variance_se(self) -> FloatArray:
        """Jackknife (leave one path out) standard error of :meth:`variance`, same shape."""
        M = self.n_paths
        s2 = self.path_sq.sum(axis=2, keepdims=True)  # mean_t of sum_p e^2
        s1sq = M * M * self.sample_mean_sq[:, :, None, :]  # mean_t of (sum_p e)^2
        # mean_t (S1_t - e_pt)^2 = mean_t S1^2 - 2 M mean_t(m_t e_pt) + mean_t e_pt^2
        loo_s1sq = s1sq - 2.0 * M * self.path_cross + self.path_sq
        v = ((s2 - self.path_sq) - loo_s1sq / (M - 1)) / (M - 2)
        vbar = v.mean(axis=2, keepdims=True)
        return np.asarray(np.sqrt((M - 1) / M * ((v - vbar) ** 2).sum(axis=2)))


def _gains(name: str, value: ArrayLike) -> FloatArray:
    a = np.asarray(value, dtype=float)
    if a.ndim != 3 or a.shape[-1] != 2:
        raise InputError(f"{name} must have shape (n_cond, n_ctrl, 2), got {a.shape}")
    if not np.all(np.isfinite(a)) or np.any(a < 0):
        raise InputError(f"{name} must be finite and >= 0")
    return a


def _per_robot(name: str, value: ArrayLike, n_cond: int, *, nonneg: bool) -> FloatArray:
    try:
        a = np.broadcast_to(np.asarray(value, dtype=float), (n_cond, 2)).copy()
    except ValueError:
        raise InputError(f"{name} must broadcast to (n_cond, 2) = ({n_cond}, 2)") from None
    if not np.all(np.isfinite(a)) or (nonneg and np.any(a < 0)):
        raise InputError(f"{name} must be finite" + (" and >= 0" if nonneg else ""))
    return a


def _feedback(K: FloatArray, D: FloatArray) -> FloatArray:
    """F = [diag K, diag D] of each controller pair, shape (..., 2, 4)."""
    F = np.zeros((*K.shape[:-1], 2, 4))
    F[..., 0, 0], F[..., 1, 1] = K[..., 0], K[..., 1]
    F[..., 0, 2], F[..., 1, 3] = D[..., 0], D[..., 1]
    return F


def _feedback_torque(e: FloatArray, K: FloatArray, D: FloatArray, bias: FloatArray) -> FloatArray:
    """|K (delta_nu - e_q) - D e_qdot| per robot; K, D, bias broadcast to e[..., :2]."""
    return np.asarray(np.abs(K * (bias - e[..., :2]) - D * e[..., 2:]))


#: Largest m n k of a matrix product that OpenBLAS computes on one thread (its
#: ``GEMM_MULTITHREAD_THRESHOLD`` 4 x 65536). On a shared machine the threaded product is
#: many times slower than the serial one, and on two idle cores it is no faster.
_SERIAL_MNK = 4 * 65536


def _matmul_serial(a: FloatArray, b: FloatArray, out: FloatArray) -> None:
    """``out = a @ b`` in row blocks small enough for a single-threaded BLAS call."""
    step = max(1, _SERIAL_MNK // max(1, a.shape[1] * b.shape[1]))
    for r0 in range(0, a.shape[0], step):
        np.matmul(a[r0 : r0 + step], b, out=out[r0 : r0 + step])


def _block_maps(
    plant: DyadPlant, K: FloatArray, D: FloatArray, R: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A, A^R and the stack [A^(R-1-j) Gamma for j < R] of the closed loop, batched."""
    A = plant.Phi - plant.Gamma @ _feedback(K, D)  # (..., 4, 4)
    tail = np.empty((R, *K.shape[:-1], 4, 2))  # tail[j] = A^(R-1-j) Gamma
    acc = np.broadcast_to(plant.Gamma, (*K.shape[:-1], 4, 2)).copy()
    for j in range(R - 1, -1, -1):
        tail[j] = acc
        acc = A @ acc
    AR = np.broadcast_to(np.eye(4), A.shape).copy()
    for _ in range(R):
        AR = A @ AR
    return A, AR, tail


def simulate_linear_dyad(
    stiffness_Nm_per_rad: ArrayLike,
    damping_Nms_per_rad: ArrayLike,
    *,
    bias_deg: ArrayLike,
    std_deg: ArrayLike,
    motor_std_Nm: ArrayLike | None = None,
    seeds: Sequence[np.random.SeedSequence],
    n_paths: int,
    params: DyadParams | None = None,
    target: TargetSpec = ROBOT_ROBOT_TARGET,
    chunk_steps: int = 500,
    trajectories: bool = False,
) -> LinearDyadStats:
    """Run conditions x controllers x paths of the linear 1 kHz dyad, noise streamed.

    Parameters
    ----------
    stiffness_Nm_per_rad, damping_Nms_per_rad : array_like, shape (n_cond, n_ctrl, 2)
        Control gains K_c (Nm/rad) and D_c (Nm s/rad) of robot 1 and 2 for every
        controller of every condition.
    bias_deg, std_deg : array_like, broadcastable to (n_cond, 2)
        Sensing bias delta_nu and per-sample std sigma_nu of each robot, deg.
    motor_std_Nm : array_like, broadcastable to (n_cond, 2), optional
        Std sigma_zeta of the motor torque noise of each robot, Nm, one sample per control
        step held over it and added to the command (as :func:`soie.sim.dyad.simulate_dyad`
        does); ``params.motor_std_Nm`` by default.
    seeds : sequence of numpy.random.SeedSequence, length n_cond
        One seed per condition; path p draws from :func:`path_generator` (seed, p).
    n_paths : int
        Paths per condition (>= 3), shared by its controllers.
    params : DyadParams, optional
        Handles, spring, hands, feedforward and initial state (``DyadParams()``); the
        limits are not applied (linear regime: check ``max_feedback_Nm``).
    target : TargetSpec
        The multisine target; its duration is the trial length.
    chunk_steps : int
        Control steps of noise drawn at once (a multiple of the record period); the
        result does not depend on it.
    trajectories : bool
        Also return every sample (memory n_samples x n_cond x n_ctrl x n_paths x 4).

    Returns
    -------
    LinearDyadStats
    """
    params = DyadParams() if params is None else params
    K = _gains("stiffness", stiffness_Nm_per_rad)
    D = _gains("damping", damping_Nms_per_rad)
    if K.shape != D.shape:
        raise InputError("stiffness and damping must have the same shape")
    n_cond, n_ctrl, _ = K.shape
    bias = _per_robot("bias_deg", bias_deg, n_cond, nonneg=False) / DEG_PER_RAD
    std = _per_robot("std_deg", std_deg, n_cond, nonneg=True) / DEG_PER_RAD
    motor = params.motor_std_Nm if motor_std_Nm is None else motor_std_Nm
    mstd = _per_robot("motor_std_Nm", motor, n_cond, nonneg=True)
    if len(seeds) != n_cond:
        raise InputError(f"give one seed per condition: {n_cond} conditions, {len(seeds)} seeds")
    M = int(n_paths)
    if M < 3:
        raise InputError("n_paths must be >= 3 (standard errors need it)")
    hi5 = params.hi5
    dt = hi5.control_period_s
    R = hi5.record_every
    n_steps = round(target.duration_s / dt)
    if n_steps < R or n_steps % R or abs(n_steps * dt - target.duration_s) > 1e-9:
        raise InputError("the trial must be a whole number of record periods")
    n_blocks = n_steps // R
    Bc = max(1, int(chunk_steps) // R)

    plant = DyadPlant.from_params(params)
    A, AR, tail = _block_maps(plant, K, D, R)  # (c,k,4,4) x 2, (R,c,k,4,2)
    ART = np.ascontiguousarray(np.swapaxes(AR, -1, -2))
    # Noise projection: rows (j, column) of the standard normals of one block.
    scale = np.empty((n_cond, n_ctrl, 4))
    scale[..., :2] = K * std[:, None, :]
    scale[..., 2:] = mstd[:, None, :]
    Wn = np.empty((n_cond, R, 4, n_ctrl, 4))
    for col in range(4):
        robot = col % 2
        # tail[j][c, k, :, robot] * scale[c, k, col] -> (R, c, k, 4)
        Wn[:, :, col] = np.moveaxis(tail[..., robot] * scale[None, :, :, col, None], 0, 1)
    const = np.einsum("jckir,ckr->cki", tail, K * bias[:, None, :])  # bias over a block
    # Target part: g_k = Re(c_f gamma_f e^{i w_f t*_k}) per frequency f.
    amp = target.amplitude_deg / DEG_PER_RAD
    freqs = (target.alpha_rad_s - target.beta_rad_s, target.alpha_rad_s + target.beta_rad_s)
    coefs = (0.5 * amp, -0.5 * amp)
    ff = params.plant.inertia_kgm2 if params.feedforward else 0.0
    Wt = np.empty((n_cond, 4, n_ctrl * 4))
    for f, (w, c) in enumerate(zip(freqs, coefs, strict=True)):
        r_hat = np.array([1.0, 1.0, 1j * w, 1j * w])
        gamma = plant.Phi @ r_hat - np.exp(1j * w * dt) * r_hat
        gamma = gamma - ff * w * w * (plant.Gamma @ np.ones(2))
        # V_f = c sum_j A^(R-1-j) gamma e^{i w j dt}; A^(R-1-j) gamma via tail's A powers
        V = np.zeros((n_cond, n_ctrl, 4), dtype=complex)
        acc = np.broadcast_to(gamma, (n_cond, n_ctrl, 4)).astype(complex)
        for j in range(R - 1, -1, -1):
            V += acc * np.exp(1j * w * j * dt)
            acc = np.einsum("ckij,ckj->cki", A, acc)
        V *= c
        Wt[:, 2 * f] = V.real.reshape(n_cond, -1)
        Wt[:, 2 * f + 1] = -V.imag.reshape(n_cond, -1)

    Wall = np.concatenate([Wn.reshape(n_cond, R * 4, n_ctrl * 4), Wt], axis=1)

    zeros = target.zeros()
    gens = [[path_generator(s, p) for p in range(M)] for s in seeds]
    t0 = np.array([[float(zeros[g.integers(0, zeros.size)]) for g in row] for row in gens])
    e = np.zeros((n_cond, n_ctrl, M, 4))
    if params.initial == "rest":
        tgt = target.at(t0.ravel())
        p0, v0, _ = tgt.kinematics(0.0)
        r0 = np.stack([p0, p0, v0, v0], axis=-1).reshape(n_cond, 1, M, 4)
        e = e - r0
    max_fb = _feedback_torque(e.mean(axis=2), K, D, bias[:, None, :])

    path_mean = np.zeros((n_cond, n_ctrl, M, 4))
    path_sq = np.zeros_like(path_mean)
    path_cross = np.zeros_like(path_mean)
    msq = np.zeros((n_cond, n_ctrl, 4))
    traj = np.empty((n_blocks, n_cond, n_ctrl, M, 4)) if trajectories else None
    raw = np.empty((n_cond, M, Bc * R, 4))
    E = np.empty((n_cond, Bc, n_ctrl, M, 4))
    for b0 in range(0, n_blocks, Bc):
        nb = min(Bc, n_blocks - b0)
        buf = raw[:, :, : nb * R]
        for ci in range(n_cond):
            for p in range(M):
                gens[ci][p].standard_normal(out=buf[ci, p])
        # rows (block, path): the block's 40 normals, then its 4 target phases
        rows = np.empty((n_cond, nb, M, R * 4 + 4))
        rows[..., : R * 4] = buf.reshape(n_cond, M, nb, R * 4).transpose(0, 2, 1, 3)
        theta = (t0[:, None, :] + ((b0 + np.arange(nb)) * R * dt)[None, :, None])[..., None]
        theta = theta * np.asarray(freqs)  # (c, nb, M, 2)
        rows[..., R * 4 :: 2], rows[..., R * 4 + 1 :: 2] = np.cos(theta), np.sin(theta)
        U = np.empty((n_cond, nb * M, n_ctrl * 4))
        for ci in range(n_cond):
            _matmul_serial(rows[ci].reshape(nb * M, -1), Wall[ci], U[ci])
            U[ci] += const[ci].reshape(-1)
        U5 = U.reshape(n_cond, nb, M, n_ctrl, 4)
        Ec = E[:, :nb]
        for b in range(nb):
            out = Ec[:, b]
            np.matmul(e, ART, out=out)
            out += U5[:, b].transpose(0, 2, 1, 3)
            e = out
        e = e.copy()
        if traj is not None:
            traj[b0 : b0 + nb] = np.moveaxis(Ec, 1, 0)
        path_mean += Ec.sum(axis=1)
        path_sq += np.einsum("cbkpi,cbkpi->ckpi", Ec, Ec)
        m_t = Ec.mean(axis=3)  # (c, nb, k, 4)
        msq += (m_t * m_t).sum(axis=1)
        path_cross += np.einsum("cbkpi,cbki->ckpi", Ec, m_t)
        fb = _feedback_torque(m_t, K[:, None], D[:, None], bias[:, None, None, :])
        max_fb = np.maximum(max_fb, fb.max(axis=1))
    n = float(n_blocks)
    return LinearDyadStats(
        time_s=np.arange(1, n_blocks + 1, dtype=np.float64) * (R * dt),
        t0_s=t0,
        path_mean=path_mean / n,
        path_sq=path_sq / n,
        path_cross=path_cross / n,
        sample_mean_sq=msq / n,
        max_feedback_Nm=max_fb,
        trajectories=traj,
    )
