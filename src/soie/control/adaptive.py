"""Adaptive impedance: estimate the noise condition during a trial, move lambda with it.

On a rig nobody hands the robot its noise condition. This module estimates it from what the
robot senses, once per 1 kHz control cycle, and moves lambda through the impedance map with
a rate limit and hysteresis. :mod:`soie.beyond.adapt` runs it in the two-handle simulation.

What the robot senses
---------------------
Its own angle q (encoder), the interaction torque ``tau = k (q~ - q)`` (torque sensor, known
spring k), and its sensed target ``eta~ = eta + nu``, ``nu ~ N(delta_nu, sigma_nu^2)``. It never
sees the true target eta, nor the partner's sensed target ``eta~' = eta + nu'``.

What is identifiable (derivation)
---------------------------------
1. The partner's angle: ``q~ = q + tau / k`` (exact).
2. The partner's *decoded* target, relative to the own sensed target. The partner tracks its
   sensed target with stiffness K~ and viscosity D~ = rho K~ and the feedforward
   ``I eta_ddot`` (the same law, SPEC §4): ``I q~_ddot = I eta_ddot - K~ (q~ - eta~') - D~ (q~_dot -
   eta_dot) - tau``, so ``eta~' - eta~ = y + [I (q~ - eta)'' + D~ (q~ - eta)' + tau] / K~`` with
   ``y = q~ - eta~`` measured. Passed through a low-pass F (two cascaded first-order stages of
   time constant tau_f), the derivatives of the filtered ``q~ - eta`` are those of the filtered
   y up to the filtered own white noise (``~ sigma_nu / tau_f^2``, negligible), and the
   constant biases pass unchanged, so

   ``Delta_hat = F[y] + (I F[y]'' + D~ F[y]' + F[tau]) / K~  ->  Delta = delta~ - delta_nu``

   exactly in the mean: **the difference of the two sensing biases is identifiable**, given
   the partner's impedance (K~, rho) and inertia. With K~ unknown, the stiff-partner limit
   (K~ -> inf) gives ``Delta ~ E[q~ - eta~]`` (the mean of ``tau / k`` relative to the own
   sensed target), biased by ``E[tau] / K~``. A partner with K~ = 0 does not feed its sensed
   target back at all: its bias then has no effect on anything, and is not identifiable.
3. The own sensing std: the target is smooth, so the second difference of eta~ is
   ``nu_k - 2 nu_{k-1} + nu_{k-2}`` up to ``eta_ddot dt^2`` (< 1e-3 deg at 1 kHz), with
   variance ``6 sigma_nu^2``.
4. **Not identifiable from these signals: the split of Delta into delta_nu and delta~.**
   Shifting both sensed targets by the same c leaves every signal the robot has unchanged
   (only eta, which it never sees, would move). An absolute reference is needed; two are
   offered (``reference``):

   - ``"start"`` (default): the protocol starts every trial with the target at the centre
     (t0 is a zero of q*), so the intercept of a cubic fit of eta~ over the first
     ``start_window_s`` is delta_nu. It is fixed after the window: a later change of the own
     bias is then read as a change of the partner's (a stated limitation).
   - ``"target"``: the rig's target generator is known to the robot, and delta_nu is the
     low-passed ``eta~ - q*(t)`` at every cycle (tracks own-bias changes too).

   Then ``delta~_hat = Delta_hat + delta_nu_hat``. The partner's sensing std is filtered by
   its closed loop before it reaches tau and is not estimated (the map's axes are biases).

Adaptation
----------
Every ``update_period_s`` the map is looked up at the estimate (once ``warmup_s`` has passed);
the target lambda is replaced only when the lookup differs from it by more than the
hysteresis band ``max(hysteresis * target, hysteresis_floor)``; the applied lambda moves
towards the target at most ``rate_limit_per_s`` per second.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie._validate import at_least, check_fields, positive
from soie.control.controller import ImpedanceController, PlantModel, Sensors
from soie.control.safety import SafetyLimits
from soie.control.schedule import Gains
from soie.impedance_map import ImpedanceMap
from soie.model import DEG_PER_RAD

__all__ = [
    "MIN_TIME_CONSTANT_S",
    "REFERENCES",
    "AdaptationSettings",
    "AdaptiveController",
    "ImpedanceAdapter",
    "NoiseEstimate",
    "NoiseEstimator",
    "TargetTrajectory",
]

#: The absolute references of the own bias (see the module docstring).
REFERENCES = ("start", "target")

Reference = Literal["start", "target"]


class TargetTrajectory(Protocol):
    """A known target trajectory, as the ``reference="target"`` estimator reads it.

    :class:`soie.sim.target.MultisineTarget` is one.
    """

    def position_rad(self, t_s: ArrayLike) -> NDArray[np.float64]:
        """q*(t), rad.

        Parameters
        ----------
        t_s : array_like
            Time(s), s.

        Returns
        -------
        ndarray
            The target position at each time, rad, shaped like ``t_s``.
        """
        ...


#: The shortest filter time constant, s: one 1 kHz control period. A shorter first-order
#: stage is no filter at the device's rate, and the bias estimate divides by tau^2.
MIN_TIME_CONSTANT_S = 1e-3


def _time_constant(name: str, value: float) -> float:
    return at_least(name, value, MIN_TIME_CONSTANT_S)


@dataclass(frozen=True)
class AdaptationSettings:
    """How the estimator filters and how lambda follows it.

    Attributes
    ----------
    time_constant_s : float
        tau_f of each of the two first-order stages of the estimator's low-pass, s; at least
        :data:`MIN_TIME_CONSTANT_S`.
    start_window_s : float
        Window of the own-bias fit at the start of the trial (``reference="start"``), s.
    warmup_s : float
        No adaptation before this time (the estimates settle), s.
    update_period_s : float
        Period of the map lookups, s.
    rate_limit_per_s : float
        Largest |d lambda / dt|, 1/s.
    hysteresis : float
        Relative band around the current target lambda inside which lookups are ignored,
        as a fraction of ``|target lambda|`` (dimensionless).
    hysteresis_floor : float
        Absolute floor of that band, in units of lambda (dimensionless).
    std_time_constant_s : float
        Time constant of the own-std estimate, s; at least :data:`MIN_TIME_CONSTANT_S`.
    reference : {"start", "target"}
        Absolute reference of the own bias.
    """

    time_constant_s: float = 0.25
    start_window_s: float = 0.1
    warmup_s: float = 1.0
    update_period_s: float = 0.01
    rate_limit_per_s: float = 1.0
    hysteresis: float = 0.02
    hysteresis_floor: float = 0.002
    std_time_constant_s: float = 1.0
    reference: Reference = "start"

    def __post_init__(self) -> None:
        check_fields(
            self,
            {
                "time_constant_s": _time_constant,
                "start_window_s": positive,
                "warmup_s": at_least,
                "update_period_s": positive,
                "rate_limit_per_s": positive,
                "hysteresis": at_least,
                "hysteresis_floor": at_least,
                "std_time_constant_s": _time_constant,
            },
            default=None,
        )
        if self.reference not in REFERENCES:
            raise InputError(
                f"reference must be one of {', '.join(REFERENCES)}, got {self.reference!r}"
            )


@dataclass(frozen=True)
class NoiseEstimate:
    """The estimator's current reading (deg).

    Attributes
    ----------
    own_bias_deg : float
        delta_nu_hat (NaN until the reference is available).
    partner_bias_deg : float
        delta~_hat = Delta_hat + delta_nu_hat.
    bias_difference_deg : float
        Delta_hat = delta~ - delta_nu (identifiable without a reference).
    own_std_deg : float
        sigma_nu_hat.
    ready : bool
        Both biases available and the warm-up passed.
    """

    own_bias_deg: float
    partner_bias_deg: float
    bias_difference_deg: float
    own_std_deg: float
    ready: bool


class NoiseEstimator:
    """Per-cycle estimator of the own and partner sensing biases (module docstring).

    The low-pass F is three cascaded first-order stages of time constant tau_f, so that the
    first and second derivatives of F[y] come from the stages alone:
    ``F[y] = f3``, ``F[y]' = (f2 - f3) / tau_f``, ``F[y]'' = (f1 - 2 f2 + f3) / tau_f^2``.

    Parameters
    ----------
    spring_Nm_per_rad : float
        Connection spring k, Nm/rad (> 0).
    partner_stiffness_Nm_per_rad : float or None
        The partner's control stiffness K~, Nm/rad (> 0); None: the stiff-partner limit.
    partner_inertia_kgm2 : float
        The partner handle's inertia, kg m^2.
    rho_s : float
        The partner's viscosity/stiffness ratio, s.
    settings : AdaptationSettings
        Filter constants and the own-bias reference.
    target : TargetTrajectory, optional
        The known target (``reference="target"``); its ``position_rad(t)`` is used.

    Notes
    -----
    :meth:`update` takes SI readings (rad, Nm) and keeps plain-float state, apart from the
    4 x 4 normal equations of the start-window fit.
    """

    def __init__(
        self,
        *,
        spring_Nm_per_rad: float,
        partner_stiffness_Nm_per_rad: float | None = None,
        partner_inertia_kgm2: float = 0.008,
        rho_s: float = 0.01,
        settings: AdaptationSettings | None = None,
        target: TargetTrajectory | None = None,
    ) -> None:
        self.settings = AdaptationSettings() if settings is None else settings
        self.spring_Nm_per_rad = positive("spring stiffness", spring_Nm_per_rad)
        self.partner_stiffness_Nm_per_rad = (
            None
            if partner_stiffness_Nm_per_rad is None
            else positive("partner stiffness", partner_stiffness_Nm_per_rad)
        )
        self.partner_inertia_kgm2 = at_least("partner inertia", partner_inertia_kgm2)
        self.rho_s = at_least("rho", rho_s)
        if self.settings.reference == "target" and target is None:
            raise InputError('reference="target" needs the target trajectory')
        self.target = target
        self.reset()

    def reset(self) -> None:
        """Forget the trial: the next :meth:`update` is a first cycle."""
        self.time_s = math.nan
        self._first = True
        self._period = math.nan
        self._a = 0.0
        self._a_std = 0.0
        self._y = [0.0, 0.0, 0.0]  # stages of y = q~ - eta~, deg
        self._t = [0.0, 0.0, 0.0]  # stages of tau, Nm
        self._e = [0.0, 0.0, 0.0]  # stages of eta~ - q*, deg ("target" reference)
        self._prev1 = math.nan
        self._prev2 = math.nan
        self._s2 = math.nan  # low-passed squared second difference of eta~, deg^2
        self._start_A = np.zeros((4, 4))
        self._start_b = np.zeros(4)
        self._n_start = 0
        self._own_start = math.nan

    @staticmethod
    def _stages(x: list[float], u: float, a: float) -> None:
        x[0] += a * (u - x[0])
        x[1] += a * (x[0] - x[1])
        x[2] += a * (x[1] - x[2])

    def update(
        self,
        time_s: float,
        period_s: float,
        angle_rad: float,
        torque_Nm: float,
        sensed_target_rad: float,
    ) -> None:
        """Feed one control cycle's readings.

        Parameters
        ----------
        time_s : float
            Trial time, s (0 at the start of the trial).
        period_s : float
            Time since the previous call, s (0 on the first).
        angle_rad : float
            Own angle q, rad.
        torque_Nm : float
            Measured interaction torque on the own handle, Nm.
        sensed_target_rad : float
            Own sensed target eta~, rad.
        """
        st = self.settings
        eta = sensed_target_rad * DEG_PER_RAD
        y = (angle_rad + torque_Nm / self.spring_Nm_per_rad) * DEG_PER_RAD - eta
        e = (
            eta - float(self.target.position_rad(time_s)) * DEG_PER_RAD
            if self.target is not None
            else 0.0
        )
        self.time_s = time_s
        if self._first:
            self._first = False
            self._y = [y, y, y]
            self._t = [torque_Nm, torque_Nm, torque_Nm]
            self._e = [e, e, e]
            self._prev1 = eta
        else:
            if period_s > 0 and period_s != self._period:
                self._period = period_s
                self._a = 1.0 - math.exp(-period_s / st.time_constant_s)
                self._a_std = 1.0 - math.exp(-period_s / st.std_time_constant_s)
            a = self._a
            self._stages(self._y, y, a)
            self._stages(self._t, torque_Nm, a)
            self._stages(self._e, e, a)
            if not math.isnan(self._prev2):
                s = eta - 2.0 * self._prev1 + self._prev2
                s2 = s * s
                self._s2 = s2 if math.isnan(self._s2) else self._s2 + self._a_std * (s2 - self._s2)
            self._prev2, self._prev1 = self._prev1, eta
        if st.reference == "start":
            if time_s < st.start_window_s:
                u = time_s / st.start_window_s
                basis = np.array([1.0, u, u * u, u * u * u])
                self._start_A += np.outer(basis, basis)
                self._start_b += basis * eta
                self._n_start += 1
            elif math.isnan(self._own_start) and self._n_start >= 4:
                self._own_start = float(np.linalg.solve(self._start_A, self._start_b)[0])

    @property
    def bias_difference_deg(self) -> float:
        """Delta_hat = delta~ - delta_nu from the decoded partner target, deg."""
        if self._first:
            return math.nan
        f1, f2, f3 = self._y
        K = self.partner_stiffness_Nm_per_rad
        if K is None:
            return f3
        tau = self.settings.time_constant_s
        d1 = (f2 - f3) / tau  # F[y]', deg/s
        d2 = (f1 - 2.0 * f2 + f3) / (tau * tau)  # F[y]'', deg/s^2
        # I (deg/s^2 -> Nm via the degree inertia), D~ = rho K~, all over K~ (Nm/deg).
        inertial = self.partner_inertia_kgm2 * d2 / DEG_PER_RAD  # Nm
        viscous = self.rho_s * K * d1 / DEG_PER_RAD  # Nm
        return f3 + (inertial + viscous + self._t[2]) / K * DEG_PER_RAD

    def estimate(self) -> NoiseEstimate:
        """The current :class:`NoiseEstimate`."""
        st = self.settings
        delta = self.bias_difference_deg
        if st.reference == "target":
            own = self._e[2] if not self._first else math.nan
        else:
            own = self._own_start
        std = math.sqrt(self._s2 / 6.0) if not math.isnan(self._s2) else math.nan
        ready = not (math.isnan(own) or math.isnan(delta)) and self.time_s >= st.warmup_s
        return NoiseEstimate(
            own_bias_deg=own,
            partner_bias_deg=delta + own,
            bias_difference_deg=delta,
            own_std_deg=std,
            ready=bool(ready),
        )


class ImpedanceAdapter:
    """lambda from the estimate, through the map, with hysteresis and a rate limit.

    Parameters
    ----------
    impedance_map : ImpedanceMap
        The SOIE map looked up at the estimated (own, partner) biases.
    settings : AdaptationSettings
        Update period, hysteresis, rate limit, warm-up.
    initial_lambda : float, optional
        lambda before the estimates are ready, dimensionless, >= 0; default the map's
        largest (a stiff start).
    """

    def __init__(
        self,
        impedance_map: ImpedanceMap,
        *,
        settings: AdaptationSettings | None = None,
        initial_lambda: float | None = None,
    ) -> None:
        if not isinstance(impedance_map, ImpedanceMap):
            raise InputError("the adapter needs an ImpedanceMap: build one with impedance_map()")
        self.map = impedance_map
        self.settings = AdaptationSettings() if settings is None else settings
        lam0 = impedance_map.lambda_max if initial_lambda is None else initial_lambda
        self.initial_lambda = at_least("initial lambda", lam0)
        self.reset()

    def reset(self) -> None:
        """Back to the initial lambda."""
        self.lambda_ = self.initial_lambda
        self.target_lambda = self.initial_lambda
        self.lookups = 0
        self.switches = 0
        self._next_lookup = -math.inf

    def update(self, time_s: float, period_s: float, estimate: NoiseEstimate) -> float:
        """One cycle: maybe look the map up, then move lambda.

        Parameters
        ----------
        time_s : float
            Trial time, s.
        period_s : float
            Time since the previous call, s (0 on the first: lambda does not move).
        estimate : NoiseEstimate
            The estimator's current reading.

        Returns
        -------
        float
            The lambda to use this cycle.
        """
        st = self.settings
        if estimate.ready and time_s >= self._next_lookup:
            self._next_lookup = time_s + st.update_period_s
            self.lookups += 1
            looked = float(self.map.lookup(estimate.own_bias_deg, estimate.partner_bias_deg))
            band = max(st.hysteresis * abs(self.target_lambda), st.hysteresis_floor)
            if abs(looked - self.target_lambda) > band:
                self.target_lambda = looked
                self.switches += 1
        if period_s > 0:
            step = st.rate_limit_per_s * period_s
            diff = self.target_lambda - self.lambda_
            self.lambda_ += min(max(diff, -step), step)
        return self.lambda_


class AdaptiveController:
    """An :class:`~soie.control.controller.ImpedanceController` whose lambda follows the estimate.

    Call :meth:`update` once per cycle exactly like the plain controller's; the estimate
    and the lambda in use are in ``estimate`` and ``lambda_``.

    Parameters
    ----------
    impedance_map : ImpedanceMap
        The SOIE map.
    spring_Nm_per_rad : float
        Connection spring k, Nm/rad.
    partner_stiffness_Nm_per_rad : float or None
        The partner's stiffness (None: stiff-partner limit).
    settings : AdaptationSettings, optional
    plant : PlantModel, optional
        The controller's plant model (feedforward); also the partner's inertia.
    limits : SafetyLimits, optional
    initial_lambda : float, optional
        The lambda before adapting, dimensionless (see :class:`ImpedanceAdapter`).
    target : TargetTrajectory, optional
        Needed for ``reference="target"``.
    """

    def __init__(
        self,
        impedance_map: ImpedanceMap,
        *,
        spring_Nm_per_rad: float,
        partner_stiffness_Nm_per_rad: float | None = None,
        settings: AdaptationSettings | None = None,
        plant: PlantModel | None = None,
        limits: SafetyLimits | None = None,
        initial_lambda: float | None = None,
        target: TargetTrajectory | None = None,
    ) -> None:
        st = AdaptationSettings() if settings is None else settings
        plant = PlantModel() if plant is None else plant
        self.rho_s = float(impedance_map.rho_s)
        self.estimator = NoiseEstimator(
            spring_Nm_per_rad=spring_Nm_per_rad,
            partner_stiffness_Nm_per_rad=partner_stiffness_Nm_per_rad,
            partner_inertia_kgm2=plant.inertia_kgm2,
            rho_s=self.rho_s,
            settings=st,
            target=target,
        )
        self.adapter = ImpedanceAdapter(impedance_map, settings=st, initial_lambda=initial_lambda)
        self.controller = ImpedanceController(
            Gains(self.adapter.lambda_, self.rho_s), plant=plant, limits=limits
        )
        self.estimate = self.estimator.estimate()

    @property
    def lambda_(self) -> float:
        """The lambda in use."""
        return self.adapter.lambda_

    def update(self, time_s: float, period_s: float, sensors: Sensors) -> float:
        """One control cycle: estimate, adapt, control.

        Parameters
        ----------
        time_s : float
            Trial time, s.
        period_s : float
            Measured time since the previous call, s (0 on the first).
        sensors : Sensors
            This cycle's readings (SI units).

        Returns
        -------
        float
            Motor torque to command, Nm (saturated; 0 while the watchdog is tripped).
        """
        self.estimator.update(
            time_s, period_s, sensors.angle_rad, sensors.interaction_torque_Nm, sensors.target_rad
        )
        self.estimate = self.estimator.estimate()
        before = self.adapter.lambda_
        lam = self.adapter.update(time_s, period_s, self.estimate)
        if lam != before:
            self.controller.set_gains(Gains(lam, self.rho_s))
        return self.controller.update(time_s, period_s, sensors)
