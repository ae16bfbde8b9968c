"""A simulated human wrist that picks its impedance by SOIE.

The paper models a human like the robot ("the human control can be modelled similarly"):
the wrist tracks its perceived target with a viscoelastic feedback whose gain
``L = lambda [1 Nm/deg, rho Nm s/deg]`` it sets by *cocontracting* its flexor and extensor,
and lambda is the SOIE optimum for its own sensing noise and the haptic noise from its
partner (Methods, "Optimal impedance computation"). This module holds that wrist and its
choice of impedance; :mod:`soie.sim.population` draws individual participants around it and
:mod:`soie.sim.emg` makes their muscles' EMG.

Mechanics (SI units; positive angle and torque = flexion)
    ``I qddot = psi - K_w(c) (q - eta_hat) - D_w(c) (qdot - eta_hat_dot) + zeta + tau``
    with the wrist stiffness and viscosity growing with the cocontraction torque ``c``
    (Nm) as ``K_w = K_0 + kappa c`` and ``D_w = D_0 + rho kappa c``: ``K_0 = 1.28 Nm/rad``,
    ``D_0 = 0.064 Nm s/rad`` (the relaxed wrist, commented rows of Table I) and ``kappa``
    the stiffness added per Nm of cocontraction (10 Nm/rad per Nm by default, our stated
    assumption: the paper gives no value). ``psi = I eta_hat_ddot + D_0 eta_hat_dot +
    K_0 eta_hat`` is the learned feed-forward, so the error dynamics are exactly those of
    the SOIE agent with ``K = K_0, D = D_0`` (``A`` of eq. e:state) and the SOIE gain
    ``L = kappa c``.

Cocontraction units
    lambda maps to a cocontraction torque through the stated gain,
    ``c = lambda (180/pi) / kappa`` Nm (:func:`cocontraction_from_lambda`); every
    cocontraction in the package (data, fit, figures) is in those Nm.

Impedance choice
    ``lambda* = argmin Jbar`` for the human's own visual noise (bias ``delta_sharp`` or
    ``delta_noisy``, the two fitted hyper-parameters of Fig. 3; Table I gives 2.56 and
    3.67 deg) and a haptic bias from the partner, with effort weight R (the third
    hyper-parameter, 4.02). Coupled to the robot, the haptic bias is the robot's mean
    offset when the human holds the target, ``delta_r K_r / (K_r + k)`` (the robot's own
    bias ``delta_r`` pulled back by the spring ``k`` against its stiffness ``K_r``), plus a
    floor of 0.5 deg for a partner that is never perfect (:func:`effective_partner_bias_deg`).

Noise and learning
    Motor noise ``zeta`` with std ``sigma_0 + sigma_c c`` (signal-dependent), one sample
    held per 10 ms. A residual visuomotor lag ``ell`` of the reference, learned over the
    solo trials (0.15 s to 0.03 s). In each new condition the wrist starts with extra
    cocontraction that decays over the trials, ``c_j = c* + c_extra exp(-j / tau)``
    (``tau`` 1 trial), so that early trials differ and the last four are flat, and
    varies from trial to trial by a log-normal factor (log-sd 0.2): :class:`LearningCurve`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie._validate import check_fields, nonneg, positive
from soie.cost import exact_cost
from soie.disturbance import GaussMarkov
from soie.model import DEG_PER_RAD, LinearAgent, NoiseModel
from soie.params import AgentParams, CostParams
from soie.readings import check_reading, one_agent_noise
from soie.search import optimize_conditions

__all__ = [
    "HumanHyper",
    "LearningCurve",
    "WristParams",
    "cocontraction_from_lambda",
    "effective_partner_bias_deg",
    "lambda_from_cocontraction",
    "predicted_error_deg",
    "soie_lambda",
]

FloatArray = NDArray[np.float64]


# ------------------------------------------------------------------------------ parameters


@dataclass(frozen=True)
class HumanHyper:
    """The three hyper-parameters of the human SOIE model (fitted in Fig. 3).

    Attributes
    ----------
    sharp_bias_deg : float
        Own sensing bias delta_nu with sharp visual feedback, deg. Table I: 2.56.
    noisy_bias_deg : float
        Own sensing bias with noisy visual feedback, deg. Table I: 3.67.
    effort_weight : float
        Effort weight R, the weight of lambda^2 per step (dimensionless), > 0. Table I: 4.02.
    """

    sharp_bias_deg: float = 2.56
    noisy_bias_deg: float = 3.67
    effort_weight: float = 4.02

    def __post_init__(self) -> None:
        check_fields(self, {"effort_weight": positive}, default=nonneg, numbers_only=True)

    def own_bias_deg(self, noisy: bool) -> float:
        """delta_nu for noisy or sharp visual feedback, deg.

        Parameters
        ----------
        noisy : bool
            True for the cloud, False for the disk.
        """
        return self.noisy_bias_deg if noisy else self.sharp_bias_deg

    def as_array(self) -> FloatArray:
        """``[sharp_bias_deg, noisy_bias_deg, effort_weight]``."""
        return np.array([self.sharp_bias_deg, self.noisy_bias_deg, self.effort_weight])


@dataclass(frozen=True)
class WristParams:
    """Mechanics, noise and SOIE settings of one simulated wrist.

    Attributes
    ----------
    inertia_kgm2 : float
        Inertia of the handle with the wrist, kg m^2. Table I: 0.008.
    relaxed_stiffness_Nm_per_rad, relaxed_damping_Nms_per_rad : float
        K_0, D_0 of the relaxed wrist. Table I (commented rows): 1.28, 0.064.
    stiffness_gain_per_rad : float
        kappa, wrist stiffness added per Nm of cocontraction torque, Nm/rad per Nm
        (i.e. 1/rad). Default 10 (our assumption).
    rho_s : float
        Viscosity / stiffness ratio of the cocontraction impedance, s. 0.01 (Methods).
    coupling_stiffness_Nm_per_rad : float
        H of the human's SOIE model, Nm/rad. Table I: 17.32.
    own_std_deg, partner_std_deg : float
        sigma_nu, sigma_mu of the human's SOIE model, deg. Table I: 0.05.
    haptic_floor_deg : float
        Haptic bias the human assumes for a partner that tracks perfectly, deg. 0.5.
    motor_noise_std_Nm : float
        sigma_0, motor noise std at rest, Nm. 0.05.
    motor_noise_per_cocontraction : float
        sigma_c, extra motor noise std per Nm of cocontraction (dimensionless). 0.02.
    motor_noise_hold_s : float
        One motor-noise sample is held this long, s. 0.01.
    lag_s : float
        Residual visuomotor lag of the reference after learning, s. 0.03.
    max_cocontraction_Nm : float
        Cocontraction ceiling, Nm. 6.
    """

    inertia_kgm2: float = 0.008
    relaxed_stiffness_Nm_per_rad: float = 1.28
    relaxed_damping_Nms_per_rad: float = 0.064
    stiffness_gain_per_rad: float = 10.0
    rho_s: float = 0.01
    coupling_stiffness_Nm_per_rad: float = 17.32
    own_std_deg: float = 0.05
    partner_std_deg: float = 0.05
    haptic_floor_deg: float = 0.5
    motor_noise_std_Nm: float = 0.05
    motor_noise_per_cocontraction: float = 0.02
    motor_noise_hold_s: float = 0.01
    lag_s: float = 0.03
    max_cocontraction_Nm: float = 6.0

    def __post_init__(self) -> None:
        strict = (
            "inertia_kgm2",
            "relaxed_stiffness_Nm_per_rad",
            "stiffness_gain_per_rad",
            "motor_noise_hold_s",
            "max_cocontraction_Nm",
        )
        check_fields(self, dict.fromkeys(strict, positive), default=nonneg, numbers_only=True)

    def agent(self) -> AgentParams:
        """The SOIE agent of this wrist: K = K_0, D = D_0, H = [H_k, 0]."""
        return AgentParams(
            inertia_kgm2=self.inertia_kgm2,
            stiffness_Nm_per_rad=self.relaxed_stiffness_Nm_per_rad,
            damping_Nms_per_rad=self.relaxed_damping_Nms_per_rad,
            coupling_stiffness_Nm_per_rad=self.coupling_stiffness_Nm_per_rad,
            coupling_damping_Nms_per_rad=0.0,
            rho_s=self.rho_s,
        )

    def stiffness_Nm_per_rad(self, cocontraction_Nm: ArrayLike) -> FloatArray:
        """Wrist stiffness K_0 + kappa c, Nm/rad.

        Parameters
        ----------
        cocontraction_Nm : array_like
            c, Nm.
        """
        c = np.asarray(cocontraction_Nm, dtype=float)
        return self.relaxed_stiffness_Nm_per_rad + self.stiffness_gain_per_rad * c

    def damping_Nms_per_rad(self, cocontraction_Nm: ArrayLike) -> FloatArray:
        """Wrist viscosity D_0 + rho kappa c, Nm s/rad.

        Parameters
        ----------
        cocontraction_Nm : array_like
            c, Nm.
        """
        c = np.asarray(cocontraction_Nm, dtype=float)
        return self.relaxed_damping_Nms_per_rad + self.rho_s * self.stiffness_gain_per_rad * c

    def motor_noise_std(self, cocontraction_Nm: ArrayLike) -> FloatArray:
        """Motor noise std sigma_0 + sigma_c c, Nm.

        Parameters
        ----------
        cocontraction_Nm : array_like
            c, Nm.
        """
        c = np.asarray(cocontraction_Nm, dtype=float)
        return self.motor_noise_std_Nm + self.motor_noise_per_cocontraction * c


@dataclass(frozen=True)
class LearningCurve:
    """How a participant's behaviour settles over trials.

    Attributes
    ----------
    extra_cocontraction_Nm : float
        Cocontraction above the SOIE optimum in the first trial of a condition, Nm. 0.8.
    tau_trials : float
        Decay constant of that extra cocontraction, in units of trials. 1.0: learning is over by
        the fifth trial of a block (the paper's LME found the last four trials flat).
    initial_lag_s : float
        Visuomotor lag in the first solo trial, s. 0.15 (decays to the wrist's ``lag_s``).
    solo_tau_trials : float
        Decay constant of the lag over the solo trials, in units of trials. 2.5.
    trial_variability : float
        Trial-to-trial variability of the cocontraction: each trial's is multiplied by
        ``exp(trial_variability z)``, ``z ~ N(0, 1)`` drawn for that trial. 0.2.
    """

    extra_cocontraction_Nm: float = 0.8
    tau_trials: float = 1.0
    initial_lag_s: float = 0.15
    solo_tau_trials: float = 2.5
    trial_variability: float = 0.2

    def __post_init__(self) -> None:
        strict = ("tau_trials", "solo_tau_trials")
        check_fields(self, dict.fromkeys(strict, positive), default=nonneg, numbers_only=True)

    def extra_cocontraction(self, trial_in_block: ArrayLike) -> FloatArray:
        """``c_extra exp(-j / tau)`` for trial j of a condition, Nm.

        Parameters
        ----------
        trial_in_block : array_like
            j, 0-based.
        """
        j = np.asarray(trial_in_block, dtype=float)
        return self.extra_cocontraction_Nm * np.exp(-j / self.tau_trials)

    def lag(self, solo_trial: ArrayLike, final_lag_s: float) -> FloatArray:
        """Visuomotor lag of solo trial j, s.

        Parameters
        ----------
        solo_trial : array_like
            j, 0-based.
        final_lag_s : float
            The lag after learning, s.
        """
        j = np.asarray(solo_trial, dtype=float)
        return final_lag_s + (self.initial_lag_s - final_lag_s) * np.exp(-j / self.solo_tau_trials)


# ------------------------------------------------------------------------------ SOIE choice


def cocontraction_from_lambda(lam: ArrayLike, *, gain_per_rad: float = 10.0) -> FloatArray:
    """Cocontraction torque for an impedance parameter, ``c = lambda (180/pi) / kappa``, Nm.

    Parameters
    ----------
    lam : array_like
        lambda (L = lambda Nm/deg).
    gain_per_rad : float
        kappa, Nm/rad of stiffness per Nm of cocontraction. Default 10.
    """
    k = positive("gain_per_rad", gain_per_rad)
    return np.asarray(lam, dtype=float) * DEG_PER_RAD / k


def lambda_from_cocontraction(
    cocontraction_Nm: ArrayLike, *, gain_per_rad: float = 10.0
) -> FloatArray:
    """lambda for a cocontraction torque, the inverse of :func:`cocontraction_from_lambda`.

    Parameters
    ----------
    cocontraction_Nm : array_like
        c, Nm.
    gain_per_rad : float
        kappa, Nm/rad of stiffness per Nm of cocontraction. Default 10.
    """
    k = positive("gain_per_rad", gain_per_rad)
    return np.asarray(cocontraction_Nm, dtype=float) * k / DEG_PER_RAD


def _noise(
    wrist: WristParams,
    own: FloatArray,
    partner: FloatArray,
    scale: FloatArray,
    stds: tuple[FloatArray | None, FloatArray | None] = (None, None),
) -> NoiseModel:
    own_std = wrist.own_std_deg if stds[0] is None else stds[0]
    partner_std = wrist.partner_std_deg if stds[1] is None else stds[1]
    return NoiseModel.create(
        own_bias_deg=(own * scale)[..., None],
        own_std_deg=(own_std * scale)[..., None],
        partner_bias_deg=(partner * scale)[..., None],
        partner_std_deg=(partner_std * scale)[..., None],
        motor_std_Nm=0.0,
    )


def _stds(
    shape: tuple[int, ...], own_std: ArrayLike | None, partner_std: ArrayLike | None
) -> tuple[FloatArray | None, FloatArray | None]:
    """Per-condition white stds broadcast to the batch and flattened (None: the wrist's)."""
    return tuple(  # type: ignore[return-value]
        None if x is None else np.broadcast_to(np.asarray(x, dtype=float), shape).ravel()
        for x in (own_std, partner_std)
    )


def _cloud(cloud: tuple[FloatArray, ...], scale: FloatArray) -> GaussMarkov | None:
    """The Gauss-Markov disturbance of (own std, own tau, partner std, partner tau), flat
    arrays; None when no channel has one, so that the white-noise path keeps its bits."""
    own_std, own_tau, partner_std, partner_tau = cloud
    if not (np.any(own_std) or np.any(partner_std)):
        GaussMarkov.create(own_tau_s=own_tau, partner_tau_s=partner_tau)  # still validated
        return None
    return GaussMarkov.create(
        own_std_deg=(own_std * scale)[..., None],
        own_tau_s=own_tau[..., None],
        partner_std_deg=(partner_std * scale)[..., None],
        partner_tau_s=partner_tau[..., None],
    )


def _reading_noise(noise: NoiseModel, reading: str) -> NoiseModel:
    if check_reading(reading) == "dyad":
        raise InputError(
            "the human SOIE model is one-agent: it takes the paper or the plant reading"
        )
    return one_agent_noise(noise, reading)


def _batched_agent(wrists: Sequence[WristParams]) -> LinearAgent:
    """One agent whose A carries a batch axis, one per wrist, shape (C, 1, 2, 2).

    Only A (the relaxed wrist's K_0, D_0) may differ: inertia, H and rho must be the same,
    as B, H and rho have no batch axis. A of shape (C, 1, 2, 2) broadcasts against the
    lambda grids of :func:`soie.search.optimize_conditions`, (C, G).
    """
    agents = [LinearAgent.from_params(x.agent()) for x in wrists]
    if not agents:
        raise InputError("give at least one wrist")
    a0 = agents[0]
    for a in agents[1:]:
        if not (np.array_equal(a.B, a0.B) and np.array_equal(a.H, a0.H) and a.rho_s == a0.rho_s):
            raise InputError("wrists batched together must share inertia, coupling and rho")
    A = np.stack([a.A for a in agents])[:, None]
    return LinearAgent(A=A, B=a0.B, H=a0.H, rho_s=a0.rho_s)


def soie_lambda(
    own_bias_deg: ArrayLike,
    partner_bias_deg: ArrayLike,
    effort_weight: ArrayLike,
    *,
    wrist: WristParams | Sequence[WristParams] | None = None,
    cost: CostParams | None = None,
    reading: str = "paper",
    own_cloud_std_deg: ArrayLike = 0.0,
    own_cloud_tau_s: ArrayLike = 0.4,
    partner_cloud_std_deg: ArrayLike = 0.0,
    partner_cloud_tau_s: ArrayLike = 0.4,
    own_std_deg: ArrayLike | None = None,
    partner_std_deg: ArrayLike | None = None,
) -> FloatArray:
    """lambda* of the human SOIE model for a batch of conditions and effort weights.

    The effort weight may differ across the batch although the optimiser takes one R:
    with zero initial state the error part of Jbar is quadratic in the noise (biases and
    standard deviations together), so ``Jbar(lambda; noise, R)`` is proportional to
    ``Jbar(lambda; s noise, R_ref)`` with ``s = sqrt(R_ref / R)``, and both have the same
    minimiser. Each condition's noise is scaled by its ``s`` and one batched optimisation
    with ``R_ref = cost.effort_weight`` gives every lambda* (tested against one-by-one
    optimisation). A Gauss-Markov cloud disturbance (:mod:`soie.disturbance`) is a noise
    amplitude like the others: its std is scaled by ``s`` too, its tau is not.

    Parameters
    ----------
    own_bias_deg, partner_bias_deg : array_like
        delta_nu and delta_mu, deg; broadcast together with ``effort_weight``.
    effort_weight : array_like
        R, the weight of lambda^2 per step (dimensionless), > 0; broadcast together with
        the biases.
    wrist : WristParams or sequence of WristParams, optional
        The SOIE agent (K_0, D_0, H, rho) and the noise stds; or one wrist per condition of
        a flat batch (their K_0, D_0 may differ; the first one's noise stds are used unless
        ``own_std_deg`` / ``partner_std_deg`` are given).
    cost : CostParams, optional
        Q, horizon and grid (paper defaults); its ``effort_weight`` is only the reference.
    reading : {"paper", "plant"}
        The one-agent reading of the model (:func:`soie.readings.one_agent_noise`):
        eq_mean as written (default) or with the plant's signs.
    own_cloud_std_deg, partner_cloud_std_deg : array_like
        Stationary std of a Gauss-Markov disturbance of the own (visual) and the haptic
        position sensing, deg, >= 0; 0 (default) for none. Broadcast with the biases.
    own_cloud_tau_s, partner_cloud_tau_s : array_like
        Its correlation time, s, > 0; 0.4 by default. Broadcast with the biases.
    own_std_deg, partner_std_deg : array_like, optional
        White sensing stds sigma_nu, sigma_mu per condition, deg (broadcast to the batch);
        None: the wrist's ``own_std_deg`` / ``partner_std_deg``.

    Returns
    -------
    ndarray, shape of the broadcast inputs
        lambda*, in [cost.lambda_min, cost.lambda_max].
    """
    if isinstance(wrist, Sequence):
        agent = _batched_agent(wrist)
        w = wrist[0]
    else:
        w = WristParams() if wrist is None else wrist
        agent = LinearAgent.from_params(w.agent())
    c = CostParams() if cost is None else cost
    own, partner, r, *cloud = np.broadcast_arrays(
        np.asarray(own_bias_deg, dtype=float),
        np.asarray(partner_bias_deg, dtype=float),
        np.asarray(effort_weight, dtype=float),
        *(
            np.asarray(x, dtype=float)
            for x in (
                own_cloud_std_deg,
                own_cloud_tau_s,
                partner_cloud_std_deg,
                partner_cloud_tau_s,
            )
        ),
    )
    if not (np.all(np.isfinite(own)) and np.all(np.isfinite(partner))):
        raise InputError("sensing biases must be finite")
    if not np.all(np.isfinite(r)) or np.any(r <= 0):
        raise InputError("effort weight R must be finite and > 0")
    shape = own.shape
    if own.size == 0:
        return np.zeros(shape)
    r_ref = c.effort_weight if c.effort_weight > 0 else 1.0
    cost_ref = replace(c, effort_weight=r_ref)
    scale = np.sqrt(r_ref / r.ravel())
    if agent.A.ndim > 2 and agent.A.shape[0] != own.size:
        raise InputError(f"give one wrist per condition ({own.size}), got {agent.A.shape[0]}")
    stds = _stds(shape, own_std_deg, partner_std_deg)
    noise = _reading_noise(_noise(w, own.ravel(), partner.ravel(), scale, stds), reading)
    dist = _cloud(tuple(x.ravel() for x in cloud), scale)
    res = optimize_conditions(agent, noise, cost_ref, disturbance=dist)
    return np.asarray(res.lam, dtype=float).reshape(shape)


def predicted_error_deg(
    own_bias_deg: ArrayLike,
    partner_bias_deg: ArrayLike,
    lam: ArrayLike,
    *,
    wrist: WristParams | None = None,
    cost: CostParams | None = None,
    reading: str = "paper",
    own_cloud_std_deg: ArrayLike = 0.0,
    own_cloud_tau_s: ArrayLike = 0.4,
    partner_cloud_std_deg: ArrayLike = 0.0,
    partner_cloud_tau_s: ArrayLike = 0.4,
) -> FloatArray:
    """Predicted RMS tracking error over the horizon, ``sqrt(mean_i (m_i^2 + P_i))``, deg.

    The position part of the SOIE moments (exact one-step map, :mod:`soie.cost`), averaged
    over the N steps of the horizon: the model's tracking error z of eq. e:vis, whose mean
    is ``(h delta_mu - l delta_nu) / (h + l)`` in steady state without intrinsic stiffness.

    Parameters
    ----------
    own_bias_deg, partner_bias_deg : array_like
        delta_nu, delta_mu, deg.
    lam : array_like
        lambda; broadcast with the biases.
    wrist, cost : optional
        As :func:`soie_lambda`.
    reading : {"paper", "plant"}
        As :func:`soie_lambda`.
    own_cloud_std_deg, own_cloud_tau_s, partner_cloud_std_deg, partner_cloud_tau_s : array_like
        The Gauss-Markov disturbances, deg and s, as :func:`soie_lambda`.

    Returns
    -------
    ndarray, broadcast shape
    """
    w = WristParams() if wrist is None else wrist
    c = CostParams() if cost is None else cost
    own, partner, a, *cloud = np.broadcast_arrays(
        np.asarray(own_bias_deg, dtype=float),
        np.asarray(partner_bias_deg, dtype=float),
        np.asarray(lam, dtype=float),
        *(
            np.asarray(x, dtype=float)
            for x in (
                own_cloud_std_deg,
                own_cloud_tau_s,
                partner_cloud_std_deg,
                partner_cloud_tau_s,
            )
        ),
    )
    shape = own.shape
    if own.size == 0:
        return np.zeros(shape)
    err_cost = replace(
        c,
        q_position=1.0,
        q_velocity=0.0,
        q_terminal_position=0.0,
        q_terminal_velocity=0.0,
        effort_weight=0.0,
    )
    agent = LinearAgent.from_params(w.agent())
    ones = np.ones(own.size)
    noise = _reading_noise(_noise(w, own.ravel(), partner.ravel(), ones), reading)
    dist = _cloud(tuple(x.ravel() for x in cloud), ones)
    j = exact_cost(agent, noise, err_cost, a.ravel()[:, None], disturbance=dist)
    return np.sqrt(np.maximum(j, 0.0) / c.n_steps).reshape(shape)


def effective_partner_bias_deg(
    robot_bias_deg: ArrayLike,
    robot_stiffness_Nm_per_rad: ArrayLike,
    *,
    spring_Nm_per_rad: float = 17.2,
    floor_deg: float = 0.5,
) -> FloatArray:
    """Haptic bias a human assumes for a robot partner, deg.

    ``floor + delta_r K_r / (K_r + k)``: where a robot of stiffness ``K_r`` tracking a
    target biased by ``delta_r`` settles when its spring ``k`` pulls it towards a human
    on the target, plus the floor for a partner that is never perfect.

    Parameters
    ----------
    robot_bias_deg : array_like
        delta_r, deg.
    robot_stiffness_Nm_per_rad : array_like
        K_r, Nm/rad.
    spring_Nm_per_rad : float
        k, Nm/rad. 17.2.
    floor_deg : float
        Floor, deg. 0.5.
    """
    d = np.asarray(robot_bias_deg, dtype=float)
    kr = np.asarray(robot_stiffness_Nm_per_rad, dtype=float)
    k = nonneg("spring_Nm_per_rad", spring_Nm_per_rad)
    with np.errstate(divide="ignore", invalid="ignore"):
        share = np.where(kr + k > 0, kr / (kr + k), 0.0)
    return np.asarray(floor_deg + np.abs(d) * share, dtype=float)
