"""The SOIE impedance controller, one cycle at a time (eqs. e:control, e:vis, e:prediction).

Control law (per cycle, SI units)::

    u = psi(eta~) - K_c (q - eta~) - D_c (qdot - eta~dot)          (e:control, e:vis)
    psi(eta~) = I eta~ddot + D_p eta~dot + K_p eta~                  (plant feedforward)
    eta_hat = eta~ + tau / K_c                                       (e:prediction)

with ``q, qdot`` the handle angle and velocity, ``eta~`` the target as the robot senses
it (true target plus sensing noise), ``tau`` the measured interaction torque,
``K_c = lambda 180/pi`` Nm/rad and ``D_c = rho K_c`` Nm s/rad the control stiffness and
damping of the gain schedule, and ``I, K_p, D_p`` the plant's inertia and intrinsic
stiffness and damping (K_p = D_p = 0 for a robot handle, so psi = I eta~ddot). The command
is saturated at the motor limit and replaced by 0 Nm while the watchdog is tripped
(:mod:`soie.control.safety`).

:func:`impedance_torque` is that law on plain floats or on numpy arrays alike; the class
:class:`ImpedanceController` and the batched simulation (:mod:`soie.sim.dyad`) both call it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from soie._errors import InputError
from soie.control.safety import SafetyLimits, Watchdog, saturate
from soie.control.schedule import Gains, GainSchedule

__all__ = [
    "ImpedanceController",
    "PlantModel",
    "Sensors",
    "decoded_target",
    "impedance_torque",
]


@dataclass(frozen=True, slots=True)
class Sensors:
    """One cycle of sensor readings of one handle (SI units).

    Attributes
    ----------
    angle_rad : float
        Handle angle q, rad (encoder).
    velocity_rad_s : float
        Handle velocity qdot, rad/s.
    interaction_torque_Nm : float
        Measured interaction torque tau on this handle, Nm (torque sensor): positive when it
        pulls towards positive angles.
    target_rad : float
        The sensed target eta~ = target + sensing noise, rad.
    target_velocity_rad_s, target_acceleration_rad_s2 : float or None
        The sensed target's velocity (rad/s) and acceleration (rad/s^2), when the device
        knows them (a trajectory generator does: the simulated devices give the analytic
        derivatives, the sensing noise being on position only, SPEC §2). None: the
        controller differentiates ``target_rad`` itself with the measured period, through a
        first-order low-pass (``derivative_cutoff_hz``).
    """

    angle_rad: float
    velocity_rad_s: float
    interaction_torque_Nm: float
    target_rad: float
    target_velocity_rad_s: float | None = None
    target_acceleration_rad_s2: float | None = None


@dataclass(frozen=True)
class PlantModel:
    """The plant model of the feedforward psi (eq. e:linearisation).

    Attributes
    ----------
    inertia_kgm2 : float
        I, kg m^2. Hi5 handle: 0.008.
    stiffness_Nm_per_rad, damping_Nms_per_rad : float
        Intrinsic K_p, D_p of the plant; 0 for a robot handle (a held relaxed hand may be
        modelled here, e.g. 1.28 Nm/rad, 0.064 Nm s/rad).
    """

    inertia_kgm2: float = 0.008
    stiffness_Nm_per_rad: float = 0.0
    damping_Nms_per_rad: float = 0.0

    def __post_init__(self) -> None:
        for name in ("inertia_kgm2", "stiffness_Nm_per_rad", "damping_Nms_per_rad"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v >= 0):
                raise InputError(f"plant {name} must be finite and >= 0, got {v!r}")
            object.__setattr__(self, name, v)


def impedance_torque(
    q: Any,
    qd: Any,
    eta: Any,
    eta_d: Any,
    eta_dd: Any,
    stiffness: Any,
    damping: Any,
    inertia: Any,
    plant_stiffness: Any = 0.0,
    plant_damping: Any = 0.0,
) -> Any:
    """The unsaturated motor command of the law (floats or broadcastable arrays).

    Parameters
    ----------
    q, qd : float or ndarray
        Handle angle (rad) and velocity (rad/s).
    eta, eta_d, eta_dd : float or ndarray
        Sensed target (rad), its velocity (rad/s) and acceleration (rad/s^2).
    stiffness, damping : float or ndarray
        Control stiffness K_c (Nm/rad) and damping D_c (Nm s/rad).
    inertia, plant_stiffness, plant_damping : float or ndarray
        Plant model of the feedforward psi: I (kg m^2), K_p (Nm/rad), D_p (Nm s/rad). All
        zero means no feedforward.

    Returns
    -------
    float or ndarray
        ``I eta_dd + D_p eta_d + K_p eta - K_c (q - eta) - D_c (qd - eta_d)``, Nm.
    """
    return (
        inertia * eta_dd
        + plant_damping * eta_d
        + plant_stiffness * eta
        - stiffness * (q - eta)
        - damping * (qd - eta_d)
    )


def decoded_target(eta: Any, torque: Any, stiffness: Any) -> Any:
    """Target prediction ``eta~ + tau / K_c`` (eq. e:prediction), floats or arrays.

    Parameters
    ----------
    eta : float or ndarray
        Sensed target eta~, rad.
    torque : float or ndarray
        Measured interaction torque tau, Nm.
    stiffness : float or ndarray
        Control stiffness K_c, Nm/rad (> 0).

    Returns
    -------
    float or ndarray
        Predicted target, rad.
    """
    return eta + torque / stiffness


class ImpedanceController:
    """SOIE / constant-impedance controller for a real-time loop.

    Call :meth:`update` once per control cycle with the time, the **measured** period since
    the previous call (0 on the first) and the sensor readings; it returns the motor torque
    to command. Nothing is allocated per call: the state is plain Python floats.

    Parameters
    ----------
    gains : GainSchedule or Gains
        A schedule (looked up for the noise condition given here and by
        :meth:`set_condition`) or one fixed setting.
    own_bias_deg, partner_bias_deg : float
        The current noise condition (own sensing bias delta_nu, partner bias delta_mu), deg.
    plant : PlantModel
        Plant model of the feedforward.
    limits : SafetyLimits
        Saturation and watchdog limits.
    feedforward : bool
        Add psi(eta~) (default). False gives a pure impedance (spring-damper) tracker.
    derivative_cutoff_hz : float
        Cutoff of the first-order low-pass on the differentiated sensed target, Hz; used only
        when the sensors do not carry the target's velocity and acceleration. The
        differentiator starts from zero velocity and acceleration on the first cycle and
        again on the cycle the watchdog recovers (its history is stale by then); a cycle
        with period 0 keeps the previous estimates.

    Examples
    --------
    >>> c = ImpedanceController(Gains(lambda_=0.2))
    >>> s = Sensors(0.0, 0.0, 0.0, 0.01, 0.0, 0.0)
    >>> round(c.update(0.0, 0.0, s), 6)  # 0.2 Nm/deg * 0.573 deg
    0.114592
    """

    __slots__ = (
        "_a",
        "_d",
        "_ff_d",
        "_ff_i",
        "_ff_k",
        "_first",
        "_gains",
        "_k",
        "_prev_eta",
        "_schedule",
        "_tau_f",
        "_umax",
        "_v",
        "decoded_target_rad",
        "feedforward",
        "limits",
        "plant",
        "saturated",
        "time_s",
        "torque_Nm",
        "watchdog",
    )

    def __init__(
        self,
        gains: GainSchedule | Gains,
        *,
        own_bias_deg: float = 0.0,
        partner_bias_deg: float = 0.0,
        plant: PlantModel | None = None,
        limits: SafetyLimits | None = None,
        feedforward: bool = True,
        derivative_cutoff_hz: float = 10.0,
    ) -> None:
        if not (math.isfinite(derivative_cutoff_hz) and derivative_cutoff_hz > 0):
            raise InputError(f"derivative_cutoff_hz must be > 0, got {derivative_cutoff_hz!r}")
        self.plant = PlantModel() if plant is None else plant
        self.limits = SafetyLimits() if limits is None else limits
        self.feedforward = bool(feedforward)
        self.watchdog = Watchdog(self.limits)
        self._umax = self.limits.max_torque_Nm
        w = 1.0 if self.feedforward else 0.0
        self._ff_i = w * self.plant.inertia_kgm2
        self._ff_k = w * self.plant.stiffness_Nm_per_rad
        self._ff_d = w * self.plant.damping_Nms_per_rad
        self._tau_f = 1.0 / (2.0 * math.pi * derivative_cutoff_hz)
        if isinstance(gains, GainSchedule):
            self._schedule: GainSchedule | None = gains
            self._gains = gains.gains(own_bias_deg, partner_bias_deg)
        elif isinstance(gains, Gains):
            self._schedule = None
            self._gains = gains
        else:
            raise InputError("gains must be a GainSchedule or a Gains")
        self._k = self._gains.stiffness_Nm_per_rad
        self._d = self._gains.damping_Nms_per_rad
        self.time_s = math.nan
        self.torque_Nm = 0.0
        self.saturated = False
        self.decoded_target_rad = math.nan
        self._first = True
        self._prev_eta = 0.0
        self._v = 0.0
        self._a = 0.0

    # ------------------------------------------------------------------ configuration

    @property
    def gains(self) -> Gains:
        """The impedance in use."""
        return self._gains

    @property
    def tripped(self) -> bool:
        """True while the watchdog holds the output at 0 Nm."""
        return self.watchdog.tripped

    @property
    def fault(self) -> str | None:
        """Reason of the latest watchdog trip (kept after recovery), or None."""
        return self.watchdog.fault

    def set_condition(self, own_bias_deg: float, partner_bias_deg: float) -> Gains:
        """Look the gains up for a new noise condition (needs a schedule).

        Parameters
        ----------
        own_bias_deg, partner_bias_deg : float
            The new noise condition: own sensing bias delta_nu and partner bias delta_mu,
            deg.

        Returns
        -------
        Gains
            The gains in use from the next cycle on.

        Raises
        ------
        InputError
            If the controller was built with fixed :class:`~soie.control.schedule.Gains`,
            not a schedule.
        """
        if self._schedule is None:
            raise InputError("this controller has fixed gains: build it with a GainSchedule")
        return self.set_gains(self._schedule.gains(own_bias_deg, partner_bias_deg))

    def set_gains(self, gains: Gains) -> Gains:
        """Use ``gains`` from the next cycle on.

        Parameters
        ----------
        gains : Gains
            The new impedance setting.

        Returns
        -------
        Gains
            ``gains``.
        """
        if not isinstance(gains, Gains):
            raise InputError("set_gains needs a Gains")
        self._gains = gains
        self._k = gains.stiffness_Nm_per_rad
        self._d = gains.damping_Nms_per_rad
        return gains

    def reset(self) -> None:
        """Forget the cycle history (differentiator, watchdog): the next call is a first."""
        self.watchdog.reset()
        self._first = True
        self._v = 0.0
        self._a = 0.0
        self.torque_Nm = 0.0
        self.saturated = False
        self.decoded_target_rad = math.nan

    # ------------------------------------------------------------------ the cycle

    def update(self, time_s: float, period_s: float, sensors: Sensors) -> float:
        """One control cycle.

        Parameters
        ----------
        time_s : float
            Time of this cycle, s (recorded in ``time_s``; the law is time-invariant).
        period_s : float
            Measured time since the previous cycle, s; 0 on the first cycle.
        sensors : Sensors
            This cycle's readings.

        Returns
        -------
        float
            Motor torque to command, Nm, within ``+-limits.max_torque_Nm``; 0 while the
            watchdog is tripped. The decoded target of this cycle is left in
            ``decoded_target_rad`` (rad; NaN with zero stiffness).
        """
        q = sensors.angle_rad
        qd = sensors.velocity_rad_s
        tau = sensors.interaction_torque_Nm
        eta = sensors.target_rad
        ev = sensors.target_velocity_rad_s
        ea = sensors.target_acceleration_rad_s2
        self.time_s = time_s
        other = eta + (0.0 if ev is None else ev) + (0.0 if ea is None else ea)
        was_tripped = self.watchdog.tripped
        ok = self.watchdog.check(period_s, q, qd, tau, other)
        k = self._k
        if eta - eta == 0.0:
            if ev is None or ea is None:
                self._differentiate(eta, period_s, ok and was_tripped)
                if ev is None:
                    ev = self._v
                if ea is None:
                    ea = self._a
            self.decoded_target_rad = eta + tau / k if k > 0.0 else math.nan
        else:
            self.decoded_target_rad = math.nan
        if not ok:
            self.torque_Nm = 0.0
            self.saturated = False
            return 0.0
        assert ev is not None and ea is not None
        u = impedance_torque(q, qd, eta, ev, ea, k, self._d, self._ff_i, self._ff_k, self._ff_d)
        out = saturate(u, self._umax)
        self.saturated = out != u
        self.torque_Nm = out
        return out

    def _differentiate(self, eta: float, period_s: float, restart: bool) -> None:
        """Low-passed backward differences of the sensed target with the measured period."""
        if self._first or restart:
            self._first = False
            self._prev_eta = eta
            self._v = 0.0
            self._a = 0.0
            return
        if period_s > 0.0 and period_s - period_s == 0.0:
            g = period_s / (self._tau_f + period_s)
            v_new = self._v + g * ((eta - self._prev_eta) / period_s - self._v)
            self._a += g * ((v_new - self._v) / period_s - self._a)
            self._v = v_new
            self._prev_eta = eta
