"""A simulated Hi5 handle: rigid inertia, motor saturation, sensors, optional relaxed hand.

Dynamics of one handle (SI units)::

    I qddot = u_sat + tau - K_h q - D_h qdot

with ``I`` = 0.008 kg m^2, ``u_sat`` the motor command clipped at 15.38 Nm, ``tau`` the
interaction torque of the virtual spring to the partner and ``K_h, D_h`` the stiffness and
damping of an optional relaxed hand held in the handle (0 without a hand; a relaxed wrist
1.28 Nm/rad, 0.064 Nm s/rad, the commented rows of Table I).

Integration
-----------
The control loop runs at 1 kHz and holds its torque over each 1 ms period (a zero-order
hold, as a DAQ output does). Between samples the handles are linear time-invariant systems
``xdot = A x + B w``, so the step is computed **exactly** for a held input::

    x[k+1] = Phi x[k] + Gamma w[k],   Phi = e^{A dt},   Gamma = int_0^dt e^{A s} ds B

from one matrix exponential of the augmented matrix ``[[A, B], [0, 0]] dt``
(:func:`zoh_discretise`: the step of the SOIE moments, :func:`soie.moments.discrete_step`).
This is unconditionally stable and exact to rounding (the exponential's series is truncated
below 1e-16 relative): the only approximation is the hold itself, which is what the real
controller does. An explicit Euler step of the same system would be unstable for an
undamped spring (growth factor ``sqrt(1 + (omega dt)^2)`` per step); a semi-implicit step
would be stable but O(dt) in phase.

Sensors
-------
Encoder angle (optionally quantised to ``encoder_resolution_rad``), velocity, and the
interaction torque from a sensor with range ``+-11.29 Nm`` (readings clipped to it) and
optional Gaussian noise. The paper gives no encoder or torque-sensor noise figures: both
default to 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie._validate import check_fields, finite, nonneg, positive
from soie.control.controller import Sensors
from soie.model import DEG_PER_RAD, LinearAgent
from soie.moments import discrete_step
from soie.params import HI5_MAX_TORQUE_NM, HI5_TORQUE_SENSOR_RANGE_NM
from soie.sim.target import ROBOT_ROBOT_TARGET, MultisineTarget

__all__ = [
    "SPRING_NM_PER_RAD",
    "Hi5Params",
    "RelaxedHand",
    "SimDevice",
    "sense_torque",
    "zoh_discretise",
]

FloatArray = NDArray[np.float64]

#: Stiffness of the virtual spring between the handles in the experiments, Nm/rad (e:torque).
SPRING_NM_PER_RAD = 17.2


@dataclass(frozen=True)
class RelaxedHand:
    """A relaxed hand held in a handle: a spring-damper to the hand's rest angle 0.

    Attributes
    ----------
    stiffness_Nm_per_rad : float
        Wrist stiffness, Nm/rad. Table I (commented row): 1.28.
    damping_Nms_per_rad : float
        Wrist viscosity, Nm s/rad. Table I (commented row): 0.064.
    """

    stiffness_Nm_per_rad: float = 1.28
    damping_Nms_per_rad: float = 0.064

    def __post_init__(self) -> None:
        check_fields(self, default=nonneg)


@dataclass(frozen=True)
class Hi5Params:
    """One Hi5 handle (Methods, "Hi5 dual robotic interface").

    Attributes
    ----------
    inertia_kgm2 : float
        Handle inertia (with the wrist), kg m^2. 0.008.
    motor_max_torque_Nm : float
        Motor saturation, Nm. 15.38.
    torque_sensor_range_Nm : float
        Torque sensor range (magnitude), Nm; readings are clipped to it. 11.29.
    torque_noise_std_Nm : float
        Std of the torque sensor's Gaussian noise per sample, Nm. 0 (not given).
    encoder_resolution_rad : float
        Quantisation step of the encoder, rad; 0 for none (not given).
    control_period_s : float
        Control period, s. 0.001 (1 kHz).
    record_period_s : float
        Recording period, s. 0.01 (100 Hz); a multiple of the control period.
    hand : RelaxedHand or None
        A relaxed hand in the handle, or None (default).
    """

    inertia_kgm2: float = 0.008
    motor_max_torque_Nm: float = HI5_MAX_TORQUE_NM
    torque_sensor_range_Nm: float = HI5_TORQUE_SENSOR_RANGE_NM
    torque_noise_std_Nm: float = 0.0
    encoder_resolution_rad: float = 0.0
    control_period_s: float = 0.001
    record_period_s: float = 0.01
    hand: RelaxedHand | None = field(default=None)

    def __post_init__(self) -> None:
        # Every number is > 0 but the two sensor imperfections, which may be 0 (none).
        check_fields(
            self,
            {"torque_noise_std_Nm": nonneg, "encoder_resolution_rad": nonneg},
            default=positive,
            numbers_only=True,
        )
        if self.hand is not None and not isinstance(self.hand, RelaxedHand):
            raise InputError("Hi5 hand must be a RelaxedHand or None")

    @property
    def record_every(self) -> int:
        """Control steps per recorded sample (10 for 1 kHz / 100 Hz)."""
        r = self.record_period_s / self.control_period_s
        n = round(r)
        if n < 1 or abs(r - n) > 1e-9 * r:
            raise InputError("record_period_s must be a whole multiple of control_period_s")
        return n

    @property
    def hand_stiffness_Nm_per_rad(self) -> float:
        """K_h, Nm/rad (0 without a hand)."""
        return 0.0 if self.hand is None else self.hand.stiffness_Nm_per_rad

    @property
    def hand_damping_Nms_per_rad(self) -> float:
        """D_h, Nm s/rad (0 without a hand)."""
        return 0.0 if self.hand is None else self.hand.damping_Nms_per_rad


def zoh_discretise(A: ArrayLike, B: ArrayLike, dt: float) -> tuple[FloatArray, FloatArray]:
    """Exact zero-order-hold discretisation of ``xdot = A x + B w``.

    The plant is the open loop of :class:`soie.model.LinearAgent` (no connection, no gain),
    stepped by the core's exact hold, :func:`soie.moments.discrete_step`: one matrix
    exponential of ``[[A, B], [0, 0]] dt``, so the simulation and the SOIE moments share
    one definition of the step.

    Parameters
    ----------
    A : array_like, shape (2n, 2n)
        State matrix: positions then velocities.
    B : array_like, shape (2n, n)
        Input matrix, one input per joint.
    dt : float
        Hold period, s.

    Returns
    -------
    Phi : ndarray, shape (2n, 2n)
        ``e^{A dt}``.
    Gamma : ndarray, shape (2n, n)
        ``int_0^dt e^{A s} ds B``, so that ``x[k+1] = Phi x[k] + Gamma w[k]`` exactly for
        ``w`` held over the step.
    """
    a = np.asarray(A, dtype=float)
    b = np.asarray(B, dtype=float)
    n = b.shape[1]
    if a.shape != (2 * n, 2 * n) or b.shape != (2 * n, n):
        raise InputError(f"A and B must have shapes (2n, 2n) and (2n, n), got {a.shape}, {b.shape}")
    open_loop = LinearAgent(A=a, B=b, H=np.zeros((n, 2 * n)), rho_s=0.0)
    phi, gam = discrete_step(open_loop, np.zeros(n), dt)
    return np.ascontiguousarray(phi), np.ascontiguousarray(gam)


def sense_torque(
    torque_Nm: FloatArray, hi5: Hi5Params, noise_Nm: FloatArray | None = None
) -> FloatArray:
    """Torque sensor reading: true torque plus noise, clipped to the sensor range.

    Parameters
    ----------
    torque_Nm : ndarray
        True interaction torque, Nm, any shape (e.g. ``(n_trials, 2)``).
    hi5 : Hi5Params
        The handle; its ``torque_sensor_range_Nm`` sets the clipping.
    noise_Nm : ndarray, optional
        Sensor noise added before clipping, Nm, broadcastable to ``torque_Nm``; None for
        none.

    Returns
    -------
    ndarray
        The reading, Nm, within ``+-torque_sensor_range_Nm``; the broadcast shape of
        ``torque_Nm`` and ``noise_Nm``.
    """
    r = hi5.torque_sensor_range_Nm
    t = torque_Nm if noise_Nm is None else torque_Nm + noise_Nm
    return np.clip(t, -r, r)


class SimDevice:
    """One simulated handle, joined by a spring to a partner that follows the target.

    Each :meth:`write` holds the torque for one control period and advances the handle by
    exactly that period (simulated time, independent of the wall clock); :meth:`read`
    returns the sensors at the current simulated time. The partner moves exactly on the
    target, so the interaction torque is ``k (q*(t) - q)``.

    Parameters
    ----------
    hi5 : Hi5Params, optional
        The handle; ``Hi5Params()`` if None.
    target : MultisineTarget, optional
        A target with a scalar t0; the robot-robot target at t0 = 0 by default.
    spring_Nm_per_rad : float
        Virtual spring k, Nm/rad. 17.2.
    own_bias_deg, own_std_deg : float
        Sensing noise of the target position: bias and per-sample std, deg.
    rng : numpy.random.Generator, optional
        Noise source; ``default_rng(0)`` if None.

    Notes
    -----
    The device satisfies the :class:`soie.device.loop.Device` protocol. The handle starts on the
    target (angle and velocity of q* at t = 0). The motor torque is held over each step (a
    DAQ output); the partner's pull ``k q*(t)`` varies within the step and is held at its
    mid-step value, so the step is exact up to O(dt^2) in that term.
    """

    _BLOCK = 4096

    def __init__(
        self,
        hi5: Hi5Params | None = None,
        *,
        target: MultisineTarget | None = None,
        spring_Nm_per_rad: float = SPRING_NM_PER_RAD,
        own_bias_deg: float = 0.0,
        own_std_deg: float = 0.05,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.hi5 = Hi5Params() if hi5 is None else hi5
        self.target = ROBOT_ROBOT_TARGET.at(0.0) if target is None else target
        if np.ndim(self.target.t0_s) != 0:
            raise InputError("SimDevice drives one handle: give a target with a scalar t0")
        self.rng = np.random.default_rng(0) if rng is None else rng
        self.spring = nonneg("spring_Nm_per_rad", spring_Nm_per_rad)
        self._bias = finite("own_bias_deg", own_bias_deg) / DEG_PER_RAD
        self._std = nonneg("own_std_deg", own_std_deg) / DEG_PER_RAD
        self.dt = self.hi5.control_period_s
        i = self.hi5.inertia_kgm2
        kh = self.hi5.hand_stiffness_Nm_per_rad
        dh = self.hi5.hand_damping_Nms_per_rad
        A = np.array([[0.0, 1.0], [-(self.spring + kh) / i, -dh / i]])
        B = np.array([[0.0], [1.0 / i]])
        phi, gam = zoh_discretise(A, B, self.dt)
        self._p00, self._p01, self._p10, self._p11 = (float(v) for v in phi.ravel())
        self._g0, self._g1 = float(gam[0, 0]), float(gam[1, 0])
        self._al = self.target.spec.alpha_rad_s
        self._be = self.target.spec.beta_rad_s
        self._amp = self.target.spec.amplitude_deg / DEG_PER_RAD
        self._t0 = float(self.target.t0_s)
        self.steps = 0
        self._noise: list[float] = []
        self._ni = 0
        p, v, _ = self._kin(0.0)
        self.q = p
        self.qd = v
        self.last_torque_Nm = 0.0

    @property
    def time_s(self) -> float:
        """Simulated time, s."""
        return self.steps * self.dt

    def _kin(self, t: float) -> tuple[float, float, float]:
        a = self._al * (t + self._t0)
        b = self._be * (t + self._t0)
        sa, ca, sb, cb = math.sin(a), math.cos(a), math.sin(b), math.cos(b)
        al, be, amp = self._al, self._be, self._amp
        return (
            amp * sa * sb,
            amp * (al * ca * sb + be * sa * cb),
            amp * (-(al * al + be * be) * sa * sb + 2.0 * al * be * ca * cb),
        )

    def _nu(self) -> float:
        if self._ni >= len(self._noise):
            self._noise = self.rng.normal(self._bias, self._std, self._BLOCK).tolist()
            self._ni = 0
        v = self._noise[self._ni]
        self._ni += 1
        return v

    def read(self) -> Sensors:
        """Sensors now: angle, velocity, sensed torque k (q* - q), sensed target + noise."""
        p, v, a = self._kin(self.time_s)
        tau = self.spring * (p - self.q)
        r = self.hi5.torque_sensor_range_Nm
        tau = r if tau > r else (-r if tau < -r else tau)
        q = self.q
        res = self.hi5.encoder_resolution_rad
        if res > 0:
            q = round(q / res) * res
        return Sensors(q, self.qd, tau, p + self._nu(), v, a)

    def write(self, torque_Nm: float) -> None:
        """Hold a motor torque for one control period and advance the handle by it.

        Parameters
        ----------
        torque_Nm : float
            Commanded motor torque, Nm; saturated at ``hi5.motor_max_torque_Nm``, and a
            non-finite (NaN or infinite) command is replaced by 0 Nm.
        """
        m = self.hi5.motor_max_torque_Nm
        u = torque_Nm if torque_Nm - torque_Nm == 0.0 else 0.0  # a NaN command is refused
        u = m if u > m else (-m if u < -m else u)
        self.last_torque_Nm = u
        # The spring to the partner enters as k q*(t); the partner moves continuously, so
        # its pull is held at the mid-step value (second-order accurate in dt).
        p, _, _ = self._kin(self.time_s + 0.5 * self.dt)
        w = u + self.spring * p
        q, qd = self.q, self.qd
        self.q = self._p00 * q + self._p01 * qd + self._g0 * w
        self.qd = self._p10 * q + self._p11 * qd + self._g1 * w
        self.steps += 1
