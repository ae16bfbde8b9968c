"""Online adaptation: estimate the noise condition during a trial, move lambda with it.

On a rig nobody hands the robot its noise condition. This module estimates it from what the
robot senses, once per 1 kHz control cycle, and moves lambda through the impedance map with
a rate limit and hysteresis.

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

Simulation
----------
:func:`simulate_adaptation` runs the adaptive robot and, on the same noise, the offline
controller (the SOIE optimum of the true condition, told the condition) in the two-handle
plant of :mod:`soie.sim.dyad` at 1 kHz, the adaptive robot through
:class:`soie.control.controller.ImpedanceController` (``set_gains`` each time lambda moves). The
partner is a robot with a constant impedance (default: its own offline SOIE optimum for
its initial condition). Both robots' biases are added to the target with the same sign, as
in :mod:`soie.sim.dyad`; the map is read as in the robot-robot experiment (own sensing bias,
partner sensing bias). The cost is the Methods' sum over the trial on the 100 Hz samples of
the true tracking error in degrees, ``sum [e' Q e + R lambda^2]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie.control.controller import ImpedanceController, PlantModel, Sensors, impedance_torque
from soie.control.safety import SafetyLimits
from soie.control.schedule import Gains
from soie.impedance_map import ImpedanceMap, impedance_map
from soie.model import DEG_PER_RAD
from soie.optimize import optimal_impedance
from soie.params import SOIEParams
from soie.sim.dyad import DyadParams, DyadPlant
from soie.sim.target import HUMAN_ROBOT_TARGET, MultisineTarget, TargetSpec

__all__ = [
    "REFERENCES",
    "AdaptationResult",
    "AdaptationSettings",
    "AdaptiveController",
    "ImpedanceAdapter",
    "NoiseEstimate",
    "NoiseEstimator",
    "adaptation_map",
    "settling_time",
    "simulate_adaptation",
]

#: The absolute references of the own bias (see the module docstring).
REFERENCES = ("start", "target")

Reference = Literal["start", "target"]


def _pos(name: str, v: float, *, strict: bool = True) -> float:
    x = float(v)
    if not math.isfinite(x) or x < 0 or (strict and x == 0):
        raise InputError(f"{name} must be a finite number {'>' if strict else '>='} 0, got {v!r}")
    return x


@dataclass(frozen=True)
class AdaptationSettings:
    """How the estimator filters and how lambda follows it.

    Attributes
    ----------
    time_constant_s : float
        tau_f of each of the two first-order stages of the estimator's low-pass, s.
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
        Time constant of the own-std estimate, s.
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
        for name in (
            "time_constant_s",
            "start_window_s",
            "update_period_s",
            "rate_limit_per_s",
            "std_time_constant_s",
        ):
            object.__setattr__(self, name, _pos(name, getattr(self, name)))
        for name in ("warmup_s", "hysteresis", "hysteresis_floor"):
            object.__setattr__(self, name, _pos(name, getattr(self, name), strict=False))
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
    target : MultisineTarget, optional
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
        target: MultisineTarget | None = None,
    ) -> None:
        self.settings = AdaptationSettings() if settings is None else settings
        self.spring_Nm_per_rad = _pos("spring stiffness", spring_Nm_per_rad)
        self.partner_stiffness_Nm_per_rad = (
            None
            if partner_stiffness_Nm_per_rad is None
            else _pos("partner stiffness", partner_stiffness_Nm_per_rad)
        )
        self.partner_inertia_kgm2 = _pos("partner inertia", partner_inertia_kgm2, strict=False)
        self.rho_s = _pos("rho", rho_s, strict=False)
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
        self.initial_lambda = _pos("initial lambda", lam0, strict=False)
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
    target : MultisineTarget, optional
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
        target: MultisineTarget | None = None,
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


def settling_time(
    time_s: ArrayLike,
    values: ArrayLike,
    reference: ArrayLike,
    *,
    tolerance: float = 0.1,
    start_s: float = 0.0,
    end_s: float = math.inf,
) -> float:
    """Time after ``start_s`` from which ``values`` stays within ``tolerance`` of ``reference``.

    Parameters
    ----------
    time_s : ndarray, shape (S,)
    values : ndarray, shape (S,)
    reference : float or ndarray, shape (S,)
    tolerance : float
        Relative band: ``|values - reference| <= tolerance |reference|``.
    start_s, end_s : float
        The window considered, s.

    Returns
    -------
    float
        Seconds after ``start_s``; NaN if it is not inside the band at the window's end.
    """
    t = np.asarray(time_s, dtype=float)
    v = np.asarray(values, dtype=float)
    r = np.broadcast_to(np.asarray(reference, dtype=float), v.shape)
    window = (t >= start_s) & (t < end_s)
    inside = np.abs(v - r) <= tolerance * np.abs(r)
    idx = np.flatnonzero(window)
    if idx.size == 0 or not inside[idx[-1]]:
        return math.nan
    outside = idx[~inside[idx]]
    first = idx[0] if outside.size == 0 else outside[-1] + 1
    return float(t[first] - start_s)


def adaptation_map(
    params: SOIEParams | None = None, *, max_bias_deg: float = 8.0, step_deg: float = 0.5
) -> ImpedanceMap:
    """The SOIE map the adaptation looks up: own x partner biases 0 ... max.

    Parameters
    ----------
    params : SOIEParams, optional
        Everything but the biases (default :func:`~soie.params.paper_defaults`).
    max_bias_deg : float
        Largest bias of both axes, deg.
    step_deg : float
        Grid step of both axes, deg.

    Returns
    -------
    ImpedanceMap
    """
    params = SOIEParams() if params is None else params
    _pos("max bias", max_bias_deg)
    _pos("bias step", step_deg)
    grid = np.arange(0.0, max_bias_deg + 0.5 * step_deg, step_deg)
    return impedance_map(grid, grid, params)


@dataclass(frozen=True, eq=False)
class AdaptationResult:
    """One simulated trial of online adaptation, with the offline controller beside it.

    Attributes
    ----------
    time_s : ndarray, shape (S,)
        Sample times (the cost grid, 100 Hz), s.
    lambda_adaptive, lambda_offline : ndarray, shape (S,)
        lambda in use by the adaptive and by the offline controller.
    own_bias_estimate_deg, partner_bias_estimate_deg : ndarray, shape (S,)
        The estimates (NaN before they exist).
    own_bias_true_deg, partner_bias_true_deg : ndarray, shape (S,)
        The true condition.
    error_adaptive_deg, error_offline_deg : ndarray, shape (S, 2)
        True tracking error of the own robot [position deg, velocity deg/s].
    stage_cost_adaptive, stage_cost_offline : ndarray, shape (S,)
        ``e' Q e + R lambda^2`` per sample (the first sample, t = 0, is not summed).
    own_std_estimate_deg : float
        sigma_nu_hat at the end.
    change_s : float or None
        When the condition changed.
    settling_s : float
        Settling of lambda within 10 % of the offline optimum (of the initial condition,
        before any change), s from the start; NaN if never.
    settling_after_change_s : float or None
        The same after the change, s from the change.
    partner_stiffness_Nm_per_rad : float
        The partner's constant stiffness.
    reference : str
        The own-bias reference used.
    seed : int
    """

    time_s: NDArray[np.float64]
    lambda_adaptive: NDArray[np.float64]
    lambda_offline: NDArray[np.float64]
    own_bias_estimate_deg: NDArray[np.float64]
    partner_bias_estimate_deg: NDArray[np.float64]
    own_bias_true_deg: NDArray[np.float64]
    partner_bias_true_deg: NDArray[np.float64]
    error_adaptive_deg: NDArray[np.float64]
    error_offline_deg: NDArray[np.float64]
    stage_cost_adaptive: NDArray[np.float64]
    stage_cost_offline: NDArray[np.float64]
    own_std_estimate_deg: float
    change_s: float | None
    settling_s: float
    settling_after_change_s: float | None
    partner_stiffness_Nm_per_rad: float
    reference: str
    seed: int

    @property
    def lambda_final(self) -> float:
        """The adaptive lambda at the end of the trial."""
        return float(self.lambda_adaptive[-1])

    @property
    def lambda_offline_final(self) -> float:
        """The offline optimum of the final condition."""
        return float(self.lambda_offline[-1])

    @property
    def cost_adaptive(self) -> float:
        """Jbar of the adaptive trial (Methods' sum of the 100 Hz samples)."""
        return float(np.sum(self.stage_cost_adaptive[1:]))

    @property
    def cost_offline(self) -> float:
        """Jbar of the offline controller on the same noise."""
        return float(np.sum(self.stage_cost_offline[1:]))

    def transient_cost(self) -> float:
        """Extra cost of the adaptive controller while it settles (to ``settling_s``)."""
        end = self.settling_s if self.settling_s == self.settling_s else math.inf
        m = (self.time_s > 0) & (self.time_s <= end)
        return float(np.sum(self.stage_cost_adaptive[m] - self.stage_cost_offline[m]))

    def transient_cost_after_change(self) -> float | None:
        """Extra cost from the change until lambda settles again (None without a change)."""
        if self.change_s is None or self.settling_after_change_s is None:
            return None
        s = self.settling_after_change_s
        end = self.change_s + (s if s == s else math.inf)
        m = (self.time_s >= self.change_s) & (self.time_s <= end)
        return float(np.sum(self.stage_cost_adaptive[m] - self.stage_cost_offline[m]))

    def to_dict(self) -> dict[str, Any]:
        """The JSON keys of ``soie adapt --json``."""
        last = -1

        def rms(e: NDArray[np.float64]) -> float:
            return float(np.sqrt(np.mean(e[1:, 0] ** 2)))

        return {
            "lambda_final": self.lambda_final,
            "lambda_offline": self.lambda_offline_final,
            "stiffness_final_Nm_per_rad": self.lambda_final * DEG_PER_RAD,
            "stiffness_offline_Nm_per_rad": self.lambda_offline_final * DEG_PER_RAD,
            "relative_error_final": abs(self.lambda_final - self.lambda_offline_final)
            / self.lambda_offline_final,
            "settling_s": self.settling_s,
            "settling_after_change_s": self.settling_after_change_s,
            "change_s": self.change_s,
            "cost_adaptive": self.cost_adaptive,
            "cost_offline": self.cost_offline,
            "cost_excess": self.cost_adaptive - self.cost_offline,
            "transient_cost": self.transient_cost(),
            "transient_cost_after_change": self.transient_cost_after_change(),
            "rms_error_adaptive_deg": rms(self.error_adaptive_deg),
            "rms_error_offline_deg": rms(self.error_offline_deg),
            "own_bias_estimate_deg": float(self.own_bias_estimate_deg[last]),
            "partner_bias_estimate_deg": float(self.partner_bias_estimate_deg[last]),
            "own_bias_true_deg": float(self.own_bias_true_deg[last]),
            "partner_bias_true_deg": float(self.partner_bias_true_deg[last]),
            "own_std_estimate_deg": self.own_std_estimate_deg,
            "partner_stiffness_Nm_per_rad": self.partner_stiffness_Nm_per_rad,
            "reference": self.reference,
            "seed": self.seed,
        }


def simulate_adaptation(
    own_bias_deg: float,
    partner_bias_deg: float,
    *,
    seconds: float | None = None,
    seed: int = 0,
    params: SOIEParams | None = None,
    change_at_s: float | None = None,
    own_bias_after_deg: float | None = None,
    partner_bias_after_deg: float | None = None,
    settings: AdaptationSettings | None = None,
    impedance: ImpedanceMap | None = None,
    partner_stiffness_Nm_per_rad: float | None = None,
    partner_stiffness_known: bool = True,
    target: TargetSpec = HUMAN_ROBOT_TARGET,
    dyad: DyadParams | None = None,
    initial_lambda: float | None = None,
) -> AdaptationResult:
    """Run the adaptive robot and the offline controller in the two-handle simulation.

    Parameters
    ----------
    own_bias_deg, partner_bias_deg : float
        True sensing biases of the own robot and of the partner robot, deg.
    seconds : float, optional
        Trial length, s (default the target's, 20 s for the human-robot target).
    seed : int
        Seeds the target phase and all noise (one ``numpy.random.Generator``).
    params : SOIEParams, optional
        Sensing stds of the two robots (``own_std_deg``, ``partner_std_deg``), plant and
        cost (Q, R, dt of the cost) of the offline optimum and of the realised cost.
    change_at_s : float, optional
        Time at which the condition changes, s.
    own_bias_after_deg, partner_bias_after_deg : float, optional
        The condition after the change, deg (None: unchanged).
    settings : AdaptationSettings, optional
        Estimator and adapter settings.
    impedance : ImpedanceMap, optional
        The map to look up (default :func:`adaptation_map` of ``params``).
    partner_stiffness_Nm_per_rad : float, optional
        The partner's constant stiffness; default its own offline SOIE optimum for its
        initial condition (own = partner_bias, partner = own_bias).
    partner_stiffness_known : bool
        The estimator knows it (True) or uses the stiff-partner limit (False).
    target : TargetSpec
        Target of the trial.
    dyad : DyadParams, optional
        The two-handle plant (spring 17.2 Nm/rad, limits, feedforward).
    initial_lambda : float, optional
        The adaptive robot's lambda before adapting, dimensionless (default: the map's
        largest).

    Returns
    -------
    AdaptationResult
    """
    params = SOIEParams() if params is None else params
    st = AdaptationSettings() if settings is None else settings
    dyad = DyadParams() if dyad is None else dyad
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")
    for name, v in (("own bias", own_bias_deg), ("partner bias", partner_bias_deg)):
        if not math.isfinite(float(v)):
            raise InputError(f"{name} must be finite")
    T = target.duration_s if seconds is None else _pos("seconds", seconds)
    dt = dyad.hi5.control_period_s
    n_steps = round(T / dt)
    if n_steps < 1 or abs(n_steps * dt - T) > 1e-9 * max(T, 1.0):
        raise InputError(f"--seconds {T!r} must be a whole number of 1 ms control periods")
    cost = params.cost
    rec_every = round(cost.dt_s / dt)
    if rec_every < 1 or abs(rec_every * dt - cost.dt_s) > 1e-12:
        raise InputError("the cost step dt must be a whole number of control periods")
    own_after = own_bias_deg if own_bias_after_deg is None else own_bias_after_deg
    partner_after = partner_bias_deg if partner_bias_after_deg is None else partner_bias_after_deg
    if change_at_s is not None:
        if not (0.0 < change_at_s < T):
            raise InputError(f"the change time must lie inside the trial (0, {T:g}) s")
    elif own_bias_after_deg is not None or partner_bias_after_deg is not None:
        raise InputError("a changed condition needs --change-at")

    imap = adaptation_map(params) if impedance is None else impedance
    rho = params.agent.rho_s

    def offline(own: float, partner: float) -> float:
        return optimal_impedance(params.with_(own_bias_deg=own, partner_bias_deg=partner)).lambda_

    lam_off_before = offline(own_bias_deg, partner_bias_deg)
    lam_off_after = offline(own_after, partner_after) if change_at_s is not None else lam_off_before
    if partner_stiffness_Nm_per_rad is None:
        K_p = offline(partner_bias_deg, own_bias_deg) * DEG_PER_RAD
    else:
        K_p = _pos("partner stiffness", partner_stiffness_Nm_per_rad, strict=False)

    rng = np.random.default_rng(int(seed))
    tgt = target.draw(rng)
    t0 = float(np.asarray(tgt.t0_s))
    trial_target = MultisineTarget(target, np.asarray(t0))
    z = rng.standard_normal((n_steps, 2))
    std = np.array([params.noise.own_std_deg, params.noise.partner_std_deg]) / DEG_PER_RAD
    times = np.arange(n_steps) * dt
    after = (times >= change_at_s) if change_at_s is not None else np.zeros(n_steps, dtype=bool)
    bias = np.where(
        after[:, None],
        np.array([own_after, partner_after]) / DEG_PER_RAD,
        np.array([own_bias_deg, partner_bias_deg]) / DEG_PER_RAD,
    )
    nu = bias + std * z  # (n_steps, 2): own robot, partner robot

    plant = DyadPlant.from_params(dyad)
    model = dyad.plant
    ctrl = AdaptiveController(
        imap,
        spring_Nm_per_rad=dyad.spring_Nm_per_rad,
        partner_stiffness_Nm_per_rad=K_p if partner_stiffness_known and K_p > 0 else None,
        settings=st,
        plant=model,
        limits=dyad.limits,
        initial_lambda=initial_lambda,
        target=trial_target if st.reference == "target" else None,
    )
    ff_i = model.inertia_kgm2 if dyad.feedforward else 0.0
    umax = dyad.limits.max_torque_Nm
    srange = dyad.hi5.torque_sensor_range_Nm
    # Runs: 0 adaptive, 1 offline; columns: own robot, partner robot.
    x = np.zeros((2, 4))
    p0, v0, _ = trial_target.kinematics(0.0)
    if dyad.initial == "target":
        x[:, 0] = x[:, 1] = float(p0)
        x[:, 2] = x[:, 3] = float(v0)
    phi_t = np.ascontiguousarray(plant.Phi.T)
    gam_t = np.ascontiguousarray(plant.Gamma.T)
    tmap = plant.torque_map
    K = np.array([[0.0, K_p], [lam_off_before * DEG_PER_RAD, K_p]])
    n_rec = -(-n_steps // rec_every)
    rec_t = np.empty(n_rec)
    rec = {
        k: np.full(n_rec, np.nan)
        for k in ("lam_a", "lam_o", "own_hat", "partner_hat", "own_true", "partner_true")
    }
    err_a = np.empty((n_rec, 2))
    err_o = np.empty((n_rec, 2))
    P, V, Acc = trial_target.kinematics(times)
    for k in range(n_steps):
        t = times[k]
        p, v, a = float(P[k]), float(V[k]), float(Acc[k])
        q = x[:, :2]
        qd = x[:, 2:]
        eta = p + nu[k]
        tau = np.clip(x @ tmap, -srange, srange)
        lam_o = lam_off_after if after[k] else lam_off_before
        K[1, 0] = lam_o * DEG_PER_RAD
        u = impedance_torque(q, qd, eta, v, a, K, rho * K, ff_i)
        u = np.minimum(np.maximum(u, -umax), umax)
        sensors = Sensors(float(q[0, 0]), float(qd[0, 0]), float(tau[0, 0]), float(eta[0]), v, a)
        u[0, 0] = ctrl.update(t, dt if k > 0 else 0.0, sensors)
        if k % rec_every == 0:
            s = k // rec_every
            rec_t[s] = t
            est = ctrl.estimate
            rec["lam_a"][s] = ctrl.lambda_
            rec["lam_o"][s] = lam_o
            rec["own_hat"][s] = est.own_bias_deg
            rec["partner_hat"][s] = est.partner_bias_deg
            rec["own_true"][s] = bias[k, 0] * DEG_PER_RAD
            rec["partner_true"][s] = bias[k, 1] * DEG_PER_RAD
            err_a[s] = (float(q[0, 0]) - p) * DEG_PER_RAD, (float(qd[0, 0]) - v) * DEG_PER_RAD
            err_o[s] = (float(q[1, 0]) - p) * DEG_PER_RAD, (float(qd[1, 0]) - v) * DEG_PER_RAD
        x = x @ phi_t + u @ gam_t
    qw = np.array([cost.q_position, cost.q_velocity])
    R = cost.effort_weight
    stage_a = err_a**2 @ qw + R * rec["lam_a"] ** 2
    stage_o = err_o**2 @ qw + R * rec["lam_o"] ** 2
    end_first = change_at_s if change_at_s is not None else math.inf
    settle = settling_time(rec_t, rec["lam_a"], rec["lam_o"], end_s=end_first)
    settle_after = (
        settling_time(rec_t, rec["lam_a"], rec["lam_o"], start_s=change_at_s)
        if change_at_s is not None
        else None
    )
    return AdaptationResult(
        time_s=rec_t,
        lambda_adaptive=rec["lam_a"],
        lambda_offline=rec["lam_o"],
        own_bias_estimate_deg=rec["own_hat"],
        partner_bias_estimate_deg=rec["partner_hat"],
        own_bias_true_deg=rec["own_true"],
        partner_bias_true_deg=rec["partner_true"],
        error_adaptive_deg=err_a,
        error_offline_deg=err_o,
        stage_cost_adaptive=stage_a,
        stage_cost_offline=stage_o,
        own_std_estimate_deg=ctrl.estimate.own_std_deg,
        change_s=change_at_s,
        settling_s=settle,
        settling_after_change_s=settle_after,
        partner_stiffness_Nm_per_rad=K_p,
        reference=st.reference,
        seed=int(seed),
    )
