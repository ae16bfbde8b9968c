"""The 1 kHz loop of :func:`soie.sim.dyad.simulate_dyad` in Python (the reference)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from soie.control.controller import decoded_target, impedance_torque
from soie.control.safety import BatchWatchdog
from soie.sim.target import MultisineTarget

__all__ = ["python_cycles"]

FloatArray = NDArray[np.float64]
StepHook = Callable[[float, FloatArray, FloatArray, NDArray[np.bool_]], None]


def python_cycles(
    x: FloatArray,
    nu: FloatArray,
    torque_noise_Nm: FloatArray | None,
    motor_noise_Nm: FloatArray | None,
    K: FloatArray,
    D: FloatArray,
    tgt: MultisineTarget,
    matrices: tuple[FloatArray, FloatArray, FloatArray],
    scalars: tuple[float, float, float, float, float, float],
    n_steps: int,
    every: int,
    wd: BatchWatchdog,
    sat: NDArray[np.int64],
    rec: dict[str, FloatArray],
    target_rec: tuple[FloatArray, FloatArray, FloatArray],
    chunk: int,
    hook: StepHook | None,
) -> FloatArray:
    """The control cycles of :func:`soie.sim.dyad.simulate_dyad` in Python.

    The reference of the compiled loop (:mod:`soie.sim.dyad_kernel`), and the loop that
    runs when a per-cycle hook is set.

    Parameters
    ----------
    x : ndarray, shape (n, 4)
        Initial state [q_1, q_2, qdot_1, qdot_2], rad and rad/s.
    nu, torque_noise_Nm, motor_noise_Nm : ndarray, shape (n_steps, n, 2)
        Sensing noise (rad), torque-sensor and motor noise (Nm; None for none).
    K, D : ndarray, shape (n, 2)
        Control gains, Nm/rad and Nm s/rad.
    tgt : MultisineTarget
        The target of each trial.
    matrices : tuple of ndarray
        ``Phi'`` (4, 4), ``Gamma'`` (2, 4) and the torque map (4, 2) of the plant step.
    scalars : tuple of float
        Control period (s), feedforward inertia (kg m^2), controller and motor torque
        limits and sensor range (Nm), encoder resolution (rad).
    n_steps, every, chunk : int
        Cycles, recording stride, cycles per target evaluation.
    wd : BatchWatchdog
        The watchdogs (updated).
    sat : ndarray of int, shape (n, 2)
        Saturated cycles (updated).
    rec : dict of ndarray
        The recorded samples by name, shape (n_rec, n, 2) (filled).
    target_rec : tuple of ndarray
        The recorded target position, velocity and acceleration, shape (n_rec, n) (filled).
    hook : callable or None
        Called once per cycle (:func:`soie.sim.dyad.observe_steps`).

    Returns
    -------
    ndarray, shape (n, 4)
        The state after the last cycle.
    """
    phi_t, gam_t, tmap = matrices
    dt, ff_i, umax, motor_max, srange, res = scalars
    tp, tv, ta = target_rec
    for c0 in range(0, n_steps, chunk):
        c1 = min(n_steps, c0 + chunk)
        P, V, Acc = tgt.kinematics(np.arange(c0, c1) * dt)  # (chunk, n)
        for k in range(c0, c1):
            j = k - c0
            p, v, a = P[j][:, None], V[j][:, None], Acc[j][:, None]
            q = x[:, :2]
            qd = x[:, 2:]
            if res > 0:
                q = np.round(q / res) * res
            eta = p + nu[k]
            tau = x @ tmap
            tau_s = tau if torque_noise_Nm is None else tau + torque_noise_Nm[k]
            tau_s = np.clip(tau_s, -srange, srange)
            bad = wd.bad(dt if k > 0 else 0.0, q, qd, tau_s, eta + v + a)
            ok = wd.check(bad)
            u = impedance_torque(q, qd, eta, v, a, K, D, ff_i)
            us = np.minimum(np.maximum(u, -umax), umax)
            clipped = us != u
            if not ok.all():
                us = np.where(ok, us, 0.0)
                clipped &= ok  # a tripped cycle commands 0 Nm: not a saturation
            sat += clipped
            if motor_max < umax:  # a motor weaker than the controller's limit clips again
                us = np.minimum(np.maximum(us, -motor_max), motor_max)
            if hook is not None:
                hook(k * dt, q, tau_s, ~ok)
            if k % every == 0:
                s = k // every
                rec["angle"][s] = q
                rec["velocity"][s] = qd
                rec["sensed_target"][s] = eta
                rec["tau"][s] = tau
                rec["tau_s"][s] = tau_s
                rec["u"][s] = us
                with np.errstate(divide="ignore", invalid="ignore"):
                    rec["decoded"][s] = np.where(K > 0, decoded_target(eta, tau_s, K), np.nan)
                tp[s], tv[s], ta[s] = P[j], V[j], Acc[j]
            applied = us if motor_noise_Nm is None else us + motor_noise_Nm[k]
            x = x @ phi_t + applied @ gam_t
    return x
