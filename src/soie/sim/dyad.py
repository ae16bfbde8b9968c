"""Two Hi5 handles joined by a virtual spring, each run by an impedance controller, batched.

Physics (SI units), handles i = 1, 2 with partner j::

    I qddot_i = u_i + zeta_i + tau_i - K_h,i q_i - D_h,i qdot_i,   tau_1 = k (q_2 - q_1) = -tau_2

(eq. e:torque, k = 17.2 Nm/rad), integrated exactly over each 1 ms control period with the
motor torques held (:func:`soie.sim.hi5.zoh_discretise`; the state is
``x = [q_1, q_2, qdot_1, qdot_2]``).

Motor noise zeta_i (``DyadParams.motor_std_Nm``, sigma_zeta): a zero-mean Gaussian torque
error of each motor, one sample per robot per 1 ms control period, held over that period
(the same hold as the command), added to the saturated command (so it is not clipped) and
drawn by :func:`draw_motor_noise`. K_h, D_h: an optional relaxed hand in a handle, a load
that the controllers' feedforward (the handle inertia only) does not know.

Control, per 1 ms sample k of trial n and robot i: the sensed target
``eta~ = q*(t_k) + nu`` with ``nu ~ N(delta_nu,i, sigma_nu^2)`` drawn per sample (the velocity
and acceleration of the sensed target are the target's, the noise being on position only,
SPEC §2), then the law of :func:`soie.control.controller.impedance_torque`, saturation at
the motor limit and the watchdog of :class:`soie.control.safety.BatchWatchdog` - the same
per-cycle mathematics as :class:`soie.control.controller.ImpedanceController`.

Everything is vectorised over trials: arrays have shape ``(n_trials, 2)`` (robot last), the
time loop runs once for the whole batch.

Per-cycle observer
    Inside ``with observe_steps(hook):`` every :func:`simulate_dyad` of this thread calls
    ``hook(t_s, q_rad, tau_Nm, tripped)`` once per control cycle, after its command: the
    cycle's time from the trial start (s), the measured angles (rad), the sensed interaction
    torques the controllers used (Nm) and the watchdogs' tripped flags, arrays of shape
    ``(n_trials, 2)`` valid only during the call. A live stream of the simulated controller
    (:mod:`soie.session.lsl_link`) uses it, without changing what the simulation returns.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie._validate import check_fields, nonneg
from soie.control.controller import PlantModel
from soie.control.safety import BatchWatchdog, SafetyLimits
from soie.model import DEG_PER_RAD
from soie.sim.dyad_kernel import AVAILABLE, dyad_cycles
from soie.sim.dyad_loop import python_cycles
from soie.sim.hi5 import SPRING_NM_PER_RAD, Hi5Params, RelaxedHand, zoh_discretise
from soie.sim.target import MultisineTarget

__all__ = [
    "DyadParams",
    "DyadPlant",
    "DyadResult",
    "draw_motor_noise",
    "draw_sensing_noise",
    "observe_steps",
    "simulate_dyad",
]

FloatArray = NDArray[np.float64]

#: ``hook(t_s, q_rad, tau_Nm, tripped)`` per control cycle, or None.
StepHook = Callable[[float, FloatArray, FloatArray, NDArray[np.bool_]], None]
# A context variable, not a keyword: the experiments between a caller and simulate_dyad
# need not pass it through, and a hook set in one thread never reaches another.
_STEP_HOOK: contextvars.ContextVar[StepHook | None] = contextvars.ContextVar(
    "soie_dyad_step_hook", default=None
)


@contextlib.contextmanager
def observe_steps(hook: StepHook) -> Iterator[None]:
    """Call ``hook`` once per control cycle of every :func:`simulate_dyad` in the block.

    Parameters
    ----------
    hook : callable
        ``hook(t_s, q_rad, tau_Nm, tripped)``: time from the trial start (s), measured
        angles (rad), sensed interaction torques (Nm) and watchdog flags, each of shape
        ``(n_trials, 2)`` (the module docstring).

    Yields
    ------
    None
    """
    token = _STEP_HOOK.set(hook)
    try:
        yield
    finally:
        _STEP_HOOK.reset(token)


@dataclass(frozen=True)
class DyadParams:
    """Two handles, their spring and their controllers' fixed settings.

    Attributes
    ----------
    hi5 : Hi5Params
        The handle (both handles are alike, apart from the hands below).
    spring_Nm_per_rad : float
        Virtual spring k, Nm/rad. 17.2.
    hand_1, hand_2 : RelaxedHand or None
        A relaxed hand in handle 1 / 2 (the paper's robot-robot experiment had an
        experimenter's relaxed hand in one handle; default: none in either).
    limits : SafetyLimits
        The controllers' saturation and watchdog limits.
    feedforward : bool
        Controllers add psi(eta~) = I eta~ddot (their plant model: the handle inertia, no
        hand). Default True.
    motor_std_Nm : float
        sigma_zeta, the std of each motor's zero-mean torque noise, Nm: one Gaussian sample
        per robot per control period (1 ms), held over it. Default 0 (none); the
        robot-robot experiment uses :data:`soie.readings.DEFAULT_MOTOR_STD_NM`.
    initial : {"target", "rest"}
        Initial state: on the target (q*(0), q*'(0)) or at rest at 0. Default "target",
        so that the measures reflect tracking, not a start-up transient.
    """

    hi5: Hi5Params = field(default_factory=Hi5Params)
    spring_Nm_per_rad: float = SPRING_NM_PER_RAD
    hand_1: RelaxedHand | None = None
    hand_2: RelaxedHand | None = None
    limits: SafetyLimits = field(default_factory=SafetyLimits)
    feedforward: bool = True
    initial: Literal["target", "rest"] = "target"
    motor_std_Nm: float = 0.0

    def __post_init__(self) -> None:
        check_fields(self, {"spring_Nm_per_rad": nonneg, "motor_std_Nm": nonneg}, default=None)
        if self.initial not in ("target", "rest"):
            raise InputError(f"initial must be 'target' or 'rest', got {self.initial!r}")

    @property
    def plant(self) -> PlantModel:
        """The controllers' plant model (handle inertia only)."""
        return PlantModel(inertia_kgm2=self.hi5.inertia_kgm2)


@dataclass(frozen=True, eq=False)
class DyadPlant:
    """The linear two-handle plant and its exact 1 ms step.

    Attributes
    ----------
    A : ndarray, shape (4, 4)
        ``xdot = A x + B u`` with ``x = [q_1, q_2, qdot_1, qdot_2]`` (rad, rad/s).
    B : ndarray, shape (4, 2)
        Motor torques u = [u_1, u_2], Nm.
    Phi, Gamma : ndarray, shapes (4, 4), (4, 2)
        Exact zero-order-hold step over ``dt``.
    torque_map : ndarray, shape (4, 2)
        ``tau = x @ torque_map`` gives the spring torques [tau_1, tau_2], Nm.
    spring_Nm_per_rad : float
        Virtual spring k between the handles, Nm/rad.
    inertia_kgm2 : float
        Inertia I of each handle, kg m^2.
    dt : float
        Step, s.
    """

    A: FloatArray
    B: FloatArray
    Phi: FloatArray
    Gamma: FloatArray
    torque_map: FloatArray
    spring_Nm_per_rad: float
    inertia_kgm2: float
    dt: float

    @classmethod
    def from_params(cls, params: DyadParams) -> DyadPlant:
        """The plant of :class:`DyadParams`.

        Parameters
        ----------
        params : DyadParams
            Handle inertia, control period, spring and the optional relaxed hands.

        Returns
        -------
        DyadPlant
        """
        i = params.hi5.inertia_kgm2
        k = params.spring_Nm_per_rad
        kh = [0.0 if h is None else h.stiffness_Nm_per_rad for h in (params.hand_1, params.hand_2)]
        dh = [0.0 if h is None else h.damping_Nms_per_rad for h in (params.hand_1, params.hand_2)]
        A = np.zeros((4, 4))
        A[0, 2] = A[1, 3] = 1.0
        A[2, 0], A[2, 1], A[2, 2] = -(k + kh[0]) / i, k / i, -dh[0] / i
        A[3, 1], A[3, 0], A[3, 3] = -(k + kh[1]) / i, k / i, -dh[1] / i
        B = np.zeros((4, 2))
        B[2, 0] = B[3, 1] = 1.0 / i
        dt = params.hi5.control_period_s
        phi, gam = zoh_discretise(A, B, dt)
        tm = np.zeros((4, 2))
        tm[0, 0], tm[1, 0] = -k, k  # tau_1 = k (q_2 - q_1)
        tm[0, 1], tm[1, 1] = k, -k  # tau_2 = k (q_1 - q_2)
        return cls(A, B, phi, gam, tm, k, i, dt)

    def step(self, x: FloatArray, u: FloatArray) -> FloatArray:
        """One exact step of ``dt``.

        Parameters
        ----------
        x : ndarray, shape (..., 4)
            State ``[q_1, q_2, qdot_1, qdot_2]`` (rad, rad/s), e.g. ``(n_trials, 4)``.
        u : ndarray, shape (..., 2)
            Motor torques ``[u_1, u_2]``, Nm, held over the step.

        Returns
        -------
        ndarray, shape (..., 4)
            The state after the step.
        """
        return np.asarray(x @ self.Phi.T + u @ self.Gamma.T)

    def energy(self, x: FloatArray) -> FloatArray:
        """Kinetic plus spring energy (hands' springs excluded).

        Parameters
        ----------
        x : ndarray, shape (..., 4)
            State ``[q_1, q_2, qdot_1, qdot_2]`` (rad, rad/s).

        Returns
        -------
        ndarray, shape (...)
            Energy, J.
        """
        q1, q2, v1, v2 = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
        return np.asarray(
            0.5 * self.inertia_kgm2 * (v1 * v1 + v2 * v2)
            + 0.5 * self.spring_Nm_per_rad * (q2 - q1) ** 2
        )


@dataclass(frozen=True, eq=False)
class DyadResult:
    """Recorded samples of a batch of dyad trials.

    Arrays of one robot per column have shape ``(n_samples, n_trials, 2)`` (sample, trial,
    robot); ``target_rad`` and the target derivatives are ``(n_samples, n_trials)``.
    Sample s is taken at ``time_s[s]`` **before** that cycle's step: the sensors the
    controller read and the torque it commanded.

    Attributes
    ----------
    time_s : ndarray, shape (n_samples,)
        Time of each recorded sample from the trial start, s.
    target_rad, target_velocity_rad_s, target_acceleration_rad_s2 : ndarray
        The true target (rad) and its derivatives (rad/s, rad/s^2); shape
        ``(n_samples, n_trials)``.
    angle_rad, velocity_rad_s : ndarray
        Handle states q (rad), qdot (rad/s); shape ``(n_samples, n_trials, 2)``.
    sensed_target_rad : ndarray
        eta~ = target + sensing noise, rad.
    interaction_torque_Nm : ndarray
        True spring torque tau on each handle, Nm.
    sensed_torque_Nm : ndarray
        Torque sensor reading (plus sensor noise, clipped to the range), Nm.
    motor_torque_Nm : ndarray
        Motor torque u commanded: the controller's saturated command (0 while its watchdog
        is tripped), clipped again at the motor's limit if that is the lower one, Nm. The
        motor noise zeta (if any) is added to it in the plant and not recorded here.
    decoded_target_rad : ndarray
        eta~ + sensed tau / K_c (e:prediction), rad.
    stiffness_Nm_per_rad, damping_Nms_per_rad : ndarray, shape (n_trials, 2)
        The gains used, K_c (Nm/rad) and D_c (Nm s/rad).
    saturated_steps, watchdog_trips : ndarray of int, shape (n_trials, 2)
        Control steps (1 kHz) with a saturated command; watchdog trips.
    """

    time_s: FloatArray
    target_rad: FloatArray
    target_velocity_rad_s: FloatArray
    target_acceleration_rad_s2: FloatArray
    angle_rad: FloatArray
    velocity_rad_s: FloatArray
    sensed_target_rad: FloatArray
    interaction_torque_Nm: FloatArray
    sensed_torque_Nm: FloatArray
    motor_torque_Nm: FloatArray
    decoded_target_rad: FloatArray
    stiffness_Nm_per_rad: FloatArray
    damping_Nms_per_rad: FloatArray
    saturated_steps: NDArray[np.int64]
    watchdog_trips: NDArray[np.int64]

    @property
    def n_trials(self) -> int:
        """Number of trials in the batch."""
        return int(self.angle_rad.shape[1])


def draw_sensing_noise(
    rngs: Sequence[np.random.Generator],
    n_steps: int,
    bias_deg: ArrayLike,
    std_deg: ArrayLike,
) -> FloatArray:
    """Per-sample sensing noise nu of both robots of every trial, rad.

    Trial n draws from ``rngs[n]`` alone (``n_steps`` samples of robot 1, then of robot 2),
    so a trial's noise does not depend on the other trials of the batch.

    Parameters
    ----------
    rngs : sequence of numpy.random.Generator, length n_trials
        One generator per trial.
    n_steps : int
        Control samples per trial.
    bias_deg, std_deg : array_like, shape (n_trials, 2) or broadcastable
        delta_nu and sigma_nu of each robot, deg.

    Returns
    -------
    ndarray, shape (n_steps, n_trials, 2)
        nu per control sample, trial and robot, rad.
    """
    n = len(rngs)
    bias = np.broadcast_to(np.asarray(bias_deg, dtype=float), (n, 2)) / DEG_PER_RAD
    std = np.broadcast_to(np.asarray(std_deg, dtype=float), (n, 2)) / DEG_PER_RAD
    if np.any(std < 0) or not np.all(np.isfinite(std)) or not np.all(np.isfinite(bias)):
        raise InputError("sensing noise bias and std must be finite, std >= 0")
    out = np.empty((n_steps, n, 2))
    for i, rng in enumerate(rngs):
        z = rng.standard_normal((2, n_steps))
        out[:, i, :] = (bias[i][:, None] + std[i][:, None] * z).T
    return out


def draw_motor_noise(
    rngs: Sequence[np.random.Generator], n_steps: int, std_Nm: float
) -> FloatArray:
    """Per-sample motor noise zeta of both robots of every trial, Nm.

    Trial n draws ``(n_steps, 2)`` standard normals from ``rngs[n]`` (after whatever the
    caller drew from it before, e.g. the sensing noise), one per robot per control period.

    Parameters
    ----------
    rngs : sequence of numpy.random.Generator, length n_trials
        One generator per trial.
    n_steps : int
        Control samples per trial.
    std_Nm : float
        sigma_zeta, Nm (>= 0).

    Returns
    -------
    ndarray, shape (n_steps, n_trials, 2)
        zeta per control sample, trial and robot, Nm.
    """
    std = nonneg("motor_std_Nm", std_Nm)
    out = np.empty((n_steps, len(rngs), 2))
    for i, rng in enumerate(rngs):
        out[:, i, :] = std * rng.standard_normal((n_steps, 2))
    return out


def _trial_array(name: str, value: ArrayLike, n: int) -> FloatArray:
    a = np.asarray(value, dtype=float)
    try:
        a = np.broadcast_to(a, (n, 2)).copy()
    except ValueError:
        raise InputError(f"{name} must broadcast to (n_trials, 2) = ({n}, 2)") from None
    if not np.all(np.isfinite(a)) or np.any(a < 0):
        raise InputError(f"{name} must be finite and >= 0")
    return a


def simulate_dyad(
    target: MultisineTarget,
    stiffness_Nm_per_rad: ArrayLike,
    damping_Nms_per_rad: ArrayLike,
    sensing_noise_rad: FloatArray,
    *,
    params: DyadParams | None = None,
    duration_s: float | None = None,
    record_every: int | None = None,
    torque_noise_Nm: FloatArray | None = None,
    motor_noise_Nm: FloatArray | None = None,
) -> DyadResult:
    """Run a batch of two-robot tracking trials at the control rate.

    Parameters
    ----------
    target : MultisineTarget
        Target with ``t0_s`` of shape (n_trials,).
    stiffness_Nm_per_rad, damping_Nms_per_rad : array_like, shape (n_trials, 2)
        Control gains K_c, D_c of each robot.
    sensing_noise_rad : ndarray, shape (n_steps, n_trials, 2)
        nu per control sample (:func:`draw_sensing_noise`).
    params : DyadParams, optional
        Handles, spring, limits, feedforward and initial state; ``DyadParams()`` if None.
    duration_s : float, optional
        Trial length, s; the target's ``spec.duration_s`` by default. ``n_steps`` =
        duration / control period.
    record_every : int, optional
        Record one sample in this many control steps; ``params.hi5.record_every`` (10:
        100 Hz) by default, 1 for every step.
    torque_noise_Nm : ndarray, shape (n_steps, n_trials, 2), optional
        Torque sensor noise per control sample, Nm; None for none.
    motor_noise_Nm : ndarray, shape (n_steps, n_trials, 2), optional
        Motor noise zeta per control sample, Nm (:func:`draw_motor_noise` with
        ``params.motor_std_Nm``), added to the applied torque and held over the period;
        required when ``params.motor_std_Nm > 0``, None for none.

    Returns
    -------
    DyadResult
        The recorded samples, ``n_samples = ceil(n_steps / record_every)``.
    """
    params = DyadParams() if params is None else params
    t0 = np.atleast_1d(np.asarray(target.t0_s, dtype=float))
    n = t0.size
    hi5 = params.hi5
    dt = hi5.control_period_s
    T = target.spec.duration_s if duration_s is None else float(duration_s)
    n_steps = round(T / dt)
    if n_steps < 1 or abs(n_steps * dt - T) > 1e-9 * max(T, 1.0):
        raise InputError(f"trial length {T!r} s must be a whole number of control periods")
    every = hi5.record_every if record_every is None else int(record_every)
    if every < 1:
        raise InputError("record_every must be >= 1")
    nu = np.asarray(sensing_noise_rad, dtype=float)
    if nu.shape != (n_steps, n, 2):
        raise InputError(f"sensing noise must have shape {(n_steps, n, 2)}, got {nu.shape}")
    if torque_noise_Nm is not None and np.shape(torque_noise_Nm) != (n_steps, n, 2):
        raise InputError(f"torque noise must have shape {(n_steps, n, 2)}")
    if motor_noise_Nm is None and params.motor_std_Nm > 0:
        raise InputError(
            "params.motor_std_Nm > 0: pass motor_noise_Nm = draw_motor_noise(rngs, n_steps, "
            "params.motor_std_Nm)"
        )
    if motor_noise_Nm is not None and np.shape(motor_noise_Nm) != (n_steps, n, 2):
        raise InputError(f"motor noise must have shape {(n_steps, n, 2)}")
    K = _trial_array("stiffness", stiffness_Nm_per_rad, n)
    D = _trial_array("damping", damping_Nms_per_rad, n)
    plant = DyadPlant.from_params(params)
    model = params.plant
    ff_i = model.inertia_kgm2 if params.feedforward else 0.0
    umax = params.limits.max_torque_Nm
    motor_max = hi5.motor_max_torque_Nm
    srange = hi5.torque_sensor_range_Nm
    res = hi5.encoder_resolution_rad

    tgt = MultisineTarget(target.spec, t0)
    p0, v0, _ = tgt.kinematics(0.0)
    x = np.zeros((n, 4))
    if params.initial == "target":
        x[:, 0] = x[:, 1] = p0
        x[:, 2] = x[:, 3] = v0
    phi_t = np.ascontiguousarray(plant.Phi.T)
    gam_t = np.ascontiguousarray(plant.Gamma.T)
    tmap = plant.torque_map

    n_rec = -(-n_steps // every)
    rec_t: FloatArray = np.arange(n_rec, dtype=np.float64) * float(every * dt)
    rec = {
        name: np.empty((n_rec, n, 2))
        for name in (
            "angle",
            "velocity",
            "sensed_target",
            "tau",
            "tau_s",
            "u",
            "decoded",
        )
    }
    tp, tv, ta = (np.empty((n_rec, n)) for _ in range(3))
    wd = BatchWatchdog(params.limits, (n, 2))
    sat = np.zeros((n, 2), dtype=np.int64)
    chunk = 1000
    hook = _STEP_HOOK.get()
    if hook is None and _compiled_loop_enabled():
        # The same cycles compiled (soie.sim.dyad_kernel); a per-cycle hook needs Python.
        lim = params.limits
        scalars = np.array(
            [
                ff_i,
                umax,
                motor_max,
                srange,
                res,
                lim.torque_sensor_range_Nm,
                lim.max_angle_rad,
                lim.max_velocity_rad_s,
                lim.max_period_s,
                float(lim.recovery_cycles),
            ]
        )
        none = np.zeros((0, n, 2))
        tn = none if torque_noise_Nm is None else np.ascontiguousarray(torque_noise_Nm, float)
        mn = none if motor_noise_Nm is None else np.ascontiguousarray(motor_noise_Nm, float)
        recs = np.empty((7, n_rec, n, 2))
        rec_target = np.empty((3, n_rec, n))
        nu_c = np.ascontiguousarray(nu)
        for c0 in range(0, n_steps, chunk):
            c1 = min(n_steps, c0 + chunk)
            P, V, Acc = tgt.kinematics(np.arange(c0, c1) * dt)  # (chunk, n)
            dyad_cycles(
                c0,
                c1,
                every,
                dt,
                x,
                nu_c,
                tn,
                mn,
                np.ascontiguousarray(P),
                np.ascontiguousarray(V),
                np.ascontiguousarray(Acc),
                phi_t,
                gam_t,
                np.ascontiguousarray(tmap),
                np.ascontiguousarray(K),
                np.ascontiguousarray(D),
                scalars,
                wd.tripped,
                wd.good_cycles,
                wd.trips,
                sat,
                recs,
                rec_target,
            )
        names = ("angle", "velocity", "sensed_target", "tau", "tau_s", "u", "decoded")
        for idx, name in enumerate(names):
            rec[name] = recs[idx]
        tp, tv, ta = rec_target[0], rec_target[1], rec_target[2]
    else:
        x = python_cycles(
            x,
            nu,
            torque_noise_Nm,
            motor_noise_Nm,
            K,
            D,
            tgt,
            (phi_t, gam_t, tmap),
            (dt, ff_i, umax, motor_max, srange, res),
            n_steps,
            every,
            wd,
            sat,
            rec,
            (tp, tv, ta),
            chunk,
            hook,
        )
    return DyadResult(
        time_s=rec_t,
        target_rad=tp,
        target_velocity_rad_s=tv,
        target_acceleration_rad_s2=ta,
        angle_rad=rec["angle"],
        velocity_rad_s=rec["velocity"],
        sensed_target_rad=rec["sensed_target"],
        interaction_torque_Nm=rec["tau"],
        sensed_torque_Nm=rec["tau_s"],
        motor_torque_Nm=rec["u"],
        decoded_target_rad=rec["decoded"],
        stiffness_Nm_per_rad=K,
        damping_Nms_per_rad=D,
        saturated_steps=sat,
        watchdog_trips=wd.trips.copy(),
    )


def _compiled_loop_enabled() -> bool:
    """The compiled loop is used (numba present, ``SOIE_DYAD_PYTHON`` unset or "0")."""
    return AVAILABLE and os.environ.get("SOIE_DYAD_PYTHON", "0") in ("", "0")
