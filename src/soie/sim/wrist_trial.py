"""One trial's command of a simulated wrist on a Hi5 handle, as an equivalent sensing noise.

Both the human-robot and the human-human simulations drive a wrist's handle with
:func:`soie.sim.dyad.simulate_dyad`, whose controllers track ``eta + nu``. A wrist instead
tracks its own reference: the lagged target plus what it sees of it (the disk's bias, or
the cloud centroid's offset, :mod:`soie.sim.visual`), with its motor noise.
:func:`wrist_noise` draws those for a batch of trials and returns the ``nu`` that makes the
two equal sample by sample (:func:`soie.sim.human.dyad_reference_noise_rad`).

Random draws, in this order from each trial's generator (after the caller's own draws):
the visual feedback, then the motor noise (one sample per hold).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from soie.sim.human import dyad_reference_noise_rad
from soie.sim.population import SimulatedHuman
from soie.sim.target import MultisineTarget, TargetSpec
from soie.sim.visual import DotCloud, SharpDisk

__all__ = ["wrist_noise"]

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
