"""One trial's command of a simulated wrist on a Hi5 handle, as an equivalent sensing noise.

Both the human-robot and the human-human simulations drive a wrist's handle with
:func:`soie.sim.dyad.simulate_dyad`, whose controllers track ``eta + nu``. A wrist instead
tracks its own reference: the lagged target plus what it sees of it (the disk's bias, or
the cloud centroid's offset, :mod:`soie.sim.visual`), with its motor noise.
:func:`wrist_noise` draws those for a batch of trials and returns the ``nu`` that makes the
two equal sample by sample (:func:`dyad_reference_noise_rad`).

Random draws, in this order from each trial's generator (after the caller's own draws):
the visual feedback, then the motor noise (one sample per hold).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie.model import DEG_PER_RAD
from soie.sim.population import SimulatedHuman
from soie.sim.target import MultisineTarget, TargetSpec
from soie.sim.visual import DotCloud, SharpDisk

__all__ = ["dyad_reference_noise_rad", "wrist_noise"]

FloatArray = NDArray[np.float64]


def wrist_noise(
    humans: Sequence[SimulatedHuman],
    gens: Sequence[np.random.Generator],
    cocontraction_Nm: FloatArray,
    noisy: NDArray[np.bool_],
    lag_s: FloatArray,
    *,
    target: TargetSpec,
    t0_s: FloatArray,
    dt_s: float,
    inertia_kgm2: float,
    disk: SharpDisk,
    cloud: DotCloud,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The equivalent sensing noise of a batch of wrist trials, and the wrists' gains.

    Parameters
    ----------
    humans : sequence of SimulatedHuman, length n
        The wrist of each trial.
    gens : sequence of numpy.random.Generator, length n
        Each trial's generator (visual feedback, then motor noise, are drawn from it).
    cocontraction_Nm : ndarray, shape (n,)
        c of each trial, Nm.
    noisy : ndarray of bool, shape (n,)
        True where the wrist sees the cloud, False the disk.
    lag_s : ndarray, shape (n,)
        Visuomotor lag of the reference, s.
    target : TargetSpec
        The target (its duration sets the trial length).
    t0_s : ndarray, shape (n,)
        Start phase of each trial's target, s.
    dt_s : float
        Control period, s.
    inertia_kgm2 : float
        The handle with the wrist, kg m^2 (the feed-forward's inertia).
    disk, cloud : SharpDisk, DotCloud
        The two visual feedbacks.

    Returns
    -------
    nu_rad : ndarray, shape (n_steps, n)
        Equivalent sensing noise, rad.
    stiffness_Nm_per_rad, damping_Nms_per_rad : ndarray, shape (n,)
        K_0 + kappa c and D_0 + rho kappa c of each wrist.
    """
    n = len(humans)
    T = target.duration_s
    n_steps = round(T / dt_s)
    k_h = np.array(
        [
            float(h.wrist.stiffness_Nm_per_rad(c))
            for h, c in zip(humans, cocontraction_Nm, strict=True)
        ]
    )
    d_h = np.array(
        [
            float(h.wrist.damping_Nms_per_rad(c))
            for h, c in zip(humans, cocontraction_Nm, strict=True)
        ]
    )
    time_grid = np.arange(n_steps) * dt_s
    offset = np.zeros((n_steps, n))
    offset_v = np.zeros((n_steps, n))
    sharp_i = np.flatnonzero(~noisy)
    noisy_i = np.flatnonzero(noisy)
    if sharp_i.size:
        drawn = disk.draw([gens[int(i)] for i in sharp_i])
        offset[:, sharp_i] = drawn.bias_deg[None, :]
    if noisy_i.size:
        dots = cloud.draw([gens[int(i)] for i in noisy_i], duration_s=T)
        offset[:, noisy_i] = dots.offset_deg(time_grid)
        offset_v[:, noisy_i] = dots.offset_velocity_deg_s(time_grid)
    motor = np.empty((n_steps, n))
    for i, (h, g, c) in enumerate(zip(humans, gens, cocontraction_Nm, strict=True)):
        hold = max(1, round(h.wrist.motor_noise_hold_s / dt_s))
        z = g.standard_normal(-(-n_steps // hold))
        motor[:, i] = np.repeat(z, hold)[:n_steps] * float(h.wrist.motor_noise_std(c))
    kin = np.stack(MultisineTarget(target, t0_s).kinematics(time_grid), axis=-1)
    lagged = np.stack(MultisineTarget(target, t0_s - lag_s).kinematics(time_grid), axis=-1)
    nu = dyad_reference_noise_rad(
        target_rad=kin,
        lagged_target_rad=lagged,
        offset_deg=offset,
        offset_velocity_deg_s=offset_v,
        motor_noise_Nm=motor,
        stiffness_Nm_per_rad=k_h,
        damping_Nms_per_rad=d_h,
        inertia_kgm2=inertia_kgm2,
    )
    return nu, k_h, d_h


def dyad_reference_noise_rad(
    *,
    target_rad: FloatArray,
    lagged_target_rad: FloatArray,
    offset_deg: FloatArray,
    offset_velocity_deg_s: FloatArray,
    motor_noise_Nm: FloatArray,
    stiffness_Nm_per_rad: ArrayLike,
    damping_Nms_per_rad: ArrayLike,
    inertia_kgm2: float,
) -> FloatArray:
    """The human's command as a sensing noise of an impedance-controlled handle, rad.

    :func:`soie.sim.dyad.simulate_dyad` commands each handle
    ``u = I eta_ddot - K (q - eta - nu) - D (qdot - eta_dot)`` with the true target
    ``eta``. The wrist commands ``I r_ddot - K (q - r) - D (qdot - r_dot) + zeta`` about its
    reference ``r = eta(t - ell) + o(t)`` (lagged target plus visual offset). The two are
    equal, sample by sample, for

    ``nu = (r - eta) + [D (r_dot - eta_dot) + I (r_ddot - eta_ddot) + zeta] / K``,

    which this returns (K = K_0 + kappa c > 0 always, the relaxed wrist being stiff).

    Parameters
    ----------
    target_rad : ndarray, shape (n_steps, n_trials, 3)
        True target position, velocity, acceleration (rad, rad/s, rad/s^2) on the
        control grid (last axis).
    lagged_target_rad : ndarray, shape (n_steps, n_trials, 3)
        The same at ``t - ell``.
    offset_deg, offset_velocity_deg_s : ndarray, shape (n_steps, n_trials)
        Visual offset o and its rate (:mod:`soie.sim.visual`), deg, deg/s.
    motor_noise_Nm : ndarray, shape (n_steps, n_trials)
        zeta, Nm.
    stiffness_Nm_per_rad, damping_Nms_per_rad : array_like, shape (n_trials,)
        K and D of the wrist in each trial.
    inertia_kgm2 : float
        I of the controller's feed-forward (the handle with the wrist).

    Returns
    -------
    ndarray, shape (n_steps, n_trials)
    """
    k = np.asarray(stiffness_Nm_per_rad, dtype=float)
    d = np.asarray(damping_Nms_per_rad, dtype=float)
    if np.any(k <= 0) or not np.all(np.isfinite(k)):
        raise InputError("wrist stiffness must be finite and > 0")
    dp = lagged_target_rad[..., 0] - target_rad[..., 0] + offset_deg / DEG_PER_RAD
    dv = lagged_target_rad[..., 1] - target_rad[..., 1] + offset_velocity_deg_s / DEG_PER_RAD
    da = lagged_target_rad[..., 2] - target_rad[..., 2]
    return np.asarray(dp + (d * dv + inertia_kgm2 * da + motor_noise_Nm) / k, dtype=float)
