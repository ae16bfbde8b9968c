"""The 1 kHz loop of :func:`soie.sim.dyad.simulate_dyad`, compiled (numba).

The loop is not linear between recorded samples: each 1 ms cycle checks the torque
sensor's range, the motor's saturation and the watchdog (which trips and recovers by
cycles) against that cycle's state, and may quantise the encoder angle; a block map of
several steps (:mod:`soie.sim.linear_dyad`) would have to know in advance that none of
these happens and would reorder the arithmetic. So the same per-cycle arithmetic as the
Python loop, in the same order, is compiled instead: one pass over the trials inside one
pass over the cycles, each trial and robot on its own scalars, so that a trial's bits do
not depend on the others run beside it. The small matrix products ``x @ Phi'``,
``x @ torque_map`` and ``u @ Gamma'`` are summed as the BLAS of numpy does them for a batch
of two or more rows, a chain of fused multiply-adds ``fma(x_3, p_3, fma(x_2, p_2,
fma(x_1, p_1, x_0 p_0)))``, so that the compiled loop gives the Python loop's bits
(tests/sim/test_dyad_kernel.py); for a single trial numpy's BLAS takes another order, and
the compiled loop keeps the chain, so that a trial's bits never depend on the batch.

Without numba (an import error), :data:`AVAILABLE` is False and :func:`~soie.sim.dyad.simulate_dyad`
runs its Python loop.
"""

from __future__ import annotations

import importlib.util
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["AVAILABLE", "dyad_cycles"]

FloatArray = NDArray[np.float64]

#: numba can be imported: :func:`dyad_cycles` is compiled (numba is imported on first use,
#: so that importing soie does not pay for it).
AVAILABLE = importlib.util.find_spec("numba") is not None


def _fma(a: float, b: float, c: float) -> float:  # pragma: no cover - replaced when compiled
    """``a * b + c`` rounded once; the compiled loop uses LLVM's fma (:func:`_compile`)."""
    raise RuntimeError("the fused multiply-add is only defined in the compiled loop")


def _cycles(
    c0: int,
    c1: int,
    every: int,
    dt: float,
    x: FloatArray,
    nu: FloatArray,
    torque_noise: FloatArray,
    motor_noise: FloatArray,
    P: FloatArray,
    V: FloatArray,
    Acc: FloatArray,
    phi_t: FloatArray,
    gam_t: FloatArray,
    tmap: FloatArray,
    K: FloatArray,
    D: FloatArray,
    scalars: FloatArray,
    tripped: NDArray[np.bool_],
    good: NDArray[np.int64],
    trips: NDArray[np.int64],
    sat: NDArray[np.int64],
    rec: FloatArray,
    rec_target: FloatArray,
) -> None:  # pragma: no cover - compiled; its Python twin is the loop of simulate_dyad
    """Cycles c0..c1-1 of the batch, in place (see :func:`dyad_cycles`)."""
    ff_i, umax, motor_max, srange, res = scalars[0], scalars[1], scalars[2], scalars[3], scalars[4]
    wd_range, max_angle, max_vel, max_period = scalars[5], scalars[6], scalars[7], scalars[8]
    recovery = scalars[9]
    has_tn = torque_noise.shape[0] > 0
    has_mn = motor_noise.shape[0] > 0
    check_angle = np.isfinite(max_angle)
    check_vel = np.isfinite(max_vel)
    n = x.shape[0]
    applied = np.empty(2)
    xn = np.empty(4)
    for k in range(c0, c1):
        j = k - c0
        period = dt if k > 0 else 0.0
        period_bad = not (0.0 <= period <= max_period)
        record = k % every == 0
        s = k // every
        for i in range(n):
            p, v, a = P[j, i], V[j, i], Acc[j, i]
            x0, x1, x2, x3 = x[i, 0], x[i, 1], x[i, 2], x[i, 3]
            for r in range(2):
                q = x[i, r]
                qd = x[i, 2 + r]
                if res > 0:
                    q = np.rint(q / res) * res
                eta = p + nu[k, i, r]
                tau = _fma(
                    x3, tmap[3, r], _fma(x2, tmap[2, r], _fma(x1, tmap[1, r], x0 * tmap[0, r]))
                )
                tau_s = tau + torque_noise[k, i, r] if has_tn else tau
                if tau_s < -srange:
                    tau_s = -srange
                elif tau_s > srange:
                    tau_s = srange
                # the watchdog (BatchWatchdog.bad, then .check), per controller
                total = q + qd + tau_s + (eta + v + a)
                bad = (not np.isfinite(total)) or abs(tau_s) >= wd_range
                if check_angle and abs(q) > max_angle:
                    bad = True
                if check_vel and abs(qd) > max_vel:
                    bad = True
                if period_bad:
                    bad = True
                if bad or tripped[i, r]:
                    if bad and not tripped[i, r]:
                        trips[i, r] += 1
                    tripped[i, r] = tripped[i, r] or bad
                    good[i, r] = 0 if bad else good[i, r] + (1 if tripped[i, r] else 0)
                    if tripped[i, r] and good[i, r] >= recovery:
                        tripped[i, r] = False
                        good[i, r] = 0
                ok = not tripped[i, r]
                # impedance_torque(q, qd, eta, v, a, K, D, ff_i): no plant model terms
                u = ff_i * a + 0.0 * v + 0.0 * eta - K[i, r] * (q - eta) - D[i, r] * (qd - v)
                us = u if (u > -umax or u != u) else -umax  # np.maximum: NaN propagates
                us = us if (us < umax or us != us) else umax
                clipped = us != u
                if not ok:
                    us = 0.0
                    clipped = False
                if clipped:
                    sat[i, r] += 1
                if motor_max < umax:
                    us = us if (us > -motor_max or us != us) else -motor_max
                    us = us if (us < motor_max or us != us) else motor_max
                if record:
                    rec[0, s, i, r] = q
                    rec[1, s, i, r] = qd
                    rec[2, s, i, r] = eta
                    rec[3, s, i, r] = tau
                    rec[4, s, i, r] = tau_s
                    rec[5, s, i, r] = us
                    rec[6, s, i, r] = eta + tau_s / K[i, r] if K[i, r] > 0 else np.nan
                applied[r] = us + motor_noise[k, i, r] if has_mn else us
            if record:
                rec_target[0, s, i] = p
                rec_target[1, s, i] = v
                rec_target[2, s, i] = a
            for c in range(4):
                fx = _fma(
                    x3, phi_t[3, c], _fma(x2, phi_t[2, c], _fma(x1, phi_t[1, c], x0 * phi_t[0, c]))
                )
                fu = _fma(applied[1], gam_t[1, c], applied[0] * gam_t[0, c])
                xn[c] = fx + fu
            for c in range(4):
                x[i, c] = xn[c]


_compiled: Any = None


def _compile() -> Any:
    """The compiled :func:`_cycles` (built once; numba caches it on disk)."""
    global _compiled, _fma
    if _compiled is None:
        import numba
        from llvmlite import ir
        from numba.core import types
        from numba.extending import intrinsic

        @intrinsic
        def fma(typingctx: Any, a: Any, b: Any, c: Any) -> Any:
            """``a * b + c`` rounded once (LLVM's fma: the hardware's, or libm's)."""
            sig = types.float64(types.float64, types.float64, types.float64)

            def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
                dbl = ir.DoubleType()
                fnty = ir.FunctionType(dbl, [dbl, dbl, dbl])
                fn = builder.module.declare_intrinsic("llvm.fma", [dbl], fnty)
                return builder.call(fn, args)

            return sig, codegen

        _fma = fma  # type: ignore[assignment]
        _compiled = numba.njit(cache=True, fastmath=False, error_model="numpy")(_cycles)
    return _compiled


def dyad_cycles(*args: Any) -> None:
    """Run control cycles ``c0 .. c1 - 1`` of a batch of trials in place (compiled).

    Parameters
    ----------
    *args
        In order: ``c0, c1, every, dt`` (cycles, recording stride, period s); the state
        ``x`` (n, 4) (rad, rad/s, updated); the sensing, torque-sensor and motor noise
        (n_steps, n, 2) (the last two of length 0 when absent); the target's position,
        velocity and acceleration of the chunk (c1 - c0, n); ``Phi'`` and ``Gamma'`` of
        the plant step, the torque map; the gains K, D (n, 2); ``scalars`` = [feedforward
        inertia, controller limit, motor limit, sensor range, encoder resolution, watchdog
        torque range, max angle, max velocity, max period, recovery cycles]; the
        watchdog's tripped, good-cycle and trip counters and the saturation counts
        (n, 2, updated); the recorded samples (7, n_rec, n, 2) and the recorded target
        (3, n_rec, n), written at every ``every``-th cycle.
    """
    if not AVAILABLE:
        raise RuntimeError("numba is not installed")
    _compile()(*args)
