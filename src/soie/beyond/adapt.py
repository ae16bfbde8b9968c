"""Online adaptation in simulation: the adaptive robot beside the offline optimum.

The estimator, the adapter and the adaptive controller are in :mod:`soie.control.adaptive`
(what is identifiable from the robot's signals, and how lambda follows the estimate).

Simulation
----------
:func:`simulate_adaptation` runs the adaptive robot and, on the same noise, the offline
controller (the SOIE optimum of the true condition, told the condition) in the two-handle
plant of :mod:`soie.sim.dyad` at 1 kHz, the adaptive robot through
:class:`~soie.control.adaptive.AdaptiveController` (an
:class:`~soie.control.controller.ImpedanceController` told ``set_gains`` each time lambda
moves). The partner is a robot with a constant impedance (default: its own offline SOIE
optimum for its initial condition). Both robots' biases are added to the target with the
same sign, as in :mod:`soie.sim.dyad`; the map is read as in the robot-robot experiment (own
sensing bias, partner sensing bias). The cost is the Methods' sum over the trial on the
100 Hz samples of the true tracking error in degrees, ``sum [e' Q e + R lambda^2]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie._validate import at_least, finite, in_range, positive
from soie.control.adaptive import AdaptationSettings, AdaptiveController
from soie.control.controller import Sensors, impedance_torque
from soie.impedance_map import ImpedanceMap, impedance_map
from soie.model import DEG_PER_RAD
from soie.optimize import optimal_impedance
from soie.params import RANGES, SOIEParams
from soie.sim.dyad import DyadParams, DyadPlant
from soie.sim.target import HUMAN_ROBOT_TARGET, MultisineTarget, TargetSpec

_SECONDS = RANGES["horizon_s"]

__all__ = [
    "AdaptationResult",
    "adaptation_map",
    "settling_time",
    "simulate_adaptation",
]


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
    params: SOIEParams | None = None,
    *,
    max_bias_deg: float = 8.0,
    step_deg: float = 0.5,
    reading: str = "paper",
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
    reading : str
        The reading of the map (:mod:`soie.readings`; ``sampled``: the device's model at
        1 ms, whose lambda* is also fast enough to re-solve online, docs/readings.md).

    Returns
    -------
    ImpedanceMap
    """
    params = SOIEParams() if params is None else params
    positive("max bias", max_bias_deg)
    positive("bias step", step_deg)
    grid = np.arange(0.0, max_bias_deg + 0.5 * step_deg, step_deg)
    return impedance_map(grid, grid, params, reading=reading)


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
        from soie.analysis.metrics import rms as rms_of

        last = -1

        def rms(e: NDArray[np.float64]) -> float:
            return float(rms_of(e[1:, 0]))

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
    finite("own bias", own_bias_deg)
    finite("partner bias", partner_bias_deg)
    # At most an hour, the horizon's range: the trial's per-step arrays are allocated up front.
    T = target.duration_s if seconds is None else in_range("seconds", seconds, *_SECONDS)
    if T <= 0.0:
        raise InputError(f"seconds must be > 0, got {T:g}")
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
        p = params.with_(own_bias_deg=own, partner_bias_deg=partner)
        return optimal_impedance(p, reading=imap.reading).lambda_

    lam_off_before = offline(own_bias_deg, partner_bias_deg)
    lam_off_after = offline(own_after, partner_after) if change_at_s is not None else lam_off_before
    if partner_stiffness_Nm_per_rad is None:
        K_p = offline(partner_bias_deg, own_bias_deg) * DEG_PER_RAD
    else:
        K_p = at_least("partner stiffness", partner_stiffness_Nm_per_rad)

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
