"""A simulated human wrist that picks its impedance by SOIE.

The paper models a human like the robot ("the human control can be modelled similarly"):
the wrist tracks its perceived target with a viscoelastic feedback whose gain
``L = lambda [1 Nm/deg, rho Nm s/deg]`` it sets by *cocontracting* its flexor and extensor,
and lambda is the SOIE optimum for its own sensing noise and the haptic noise from its
partner (Methods, "Optimal impedance computation"). This module holds that human:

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
    varies from trial to trial by a log-normal factor (log-sd 0.2).

Individual variation
    :func:`draw_humans` draws each participant's parameters (effort weight, sensing
    biases, relaxed wrist, kappa, motor noise, lag, learning, EMG gains) from log-normal
    spreads around the defaults, from that participant's own seed stream
    (``SeedSequence(seed).spawn``), so a participant does not depend on how many others
    are drawn or how trials are batched.

EMG
    Each muscle's torque is ``tau_f = c + max(u, 0)``, ``tau_e = c + max(-u, 0)`` for the
    net active torque ``u``; its EMG is amplitude-modulated Gaussian noise
    (:func:`soie.analysis.emg.synthetic_emg`) whose expected envelope is
    ``(tau - b) / a`` (floored at the electrode noise), so that the calibration regression
    ``tau = a u + b`` of eq. eq:regression holds with the participant's true ``a, b > 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie.analysis.emg import (
    Calibration,
    CalibrationProtocol,
    calibration_protocol,
    envelope,
    fit_calibration,
    hold_levels,
    synthetic_emg,
)
from soie.cost import exact_cost
from soie.model import DEG_PER_RAD, LinearAgent, NoiseModel
from soie.optimize import optimize_conditions
from soie.params import AgentParams, CostParams

__all__ = [
    "CalibrationRecording",
    "HumanHyper",
    "HumanPopulation",
    "LearningCurve",
    "SimulatedHuman",
    "WristParams",
    "calibration_recording",
    "cocontraction_from_lambda",
    "draw_humans",
    "dyad_reference_noise_rad",
    "effective_partner_bias_deg",
    "emg_activation",
    "fit_muscle_calibration",
    "lambda_from_cocontraction",
    "muscle_torques",
    "predicted_error_deg",
    "soie_lambda",
    "synthetic_muscle_emg",
]

FloatArray = NDArray[np.float64]

#: Mean of |X| for X ~ N(0, 1): the rectified mean of unit Gaussian EMG.
_MEAN_ABS_NORMAL = math.sqrt(2.0 / math.pi)


def _finite(name: str, value: float, *, low: float = 0.0, strict: bool = False) -> float:
    v = float(value)
    if not math.isfinite(v) or v < low or (strict and v == low):
        op = ">" if strict else ">="
        raise InputError(f"{name} must be a finite number {op} {low:g}, got {value!r}")
    return v


def _check_fields(obj: object, strict: tuple[str, ...] = ()) -> None:
    from dataclasses import fields

    for f in fields(obj):  # type: ignore[arg-type]
        v = getattr(obj, f.name)
        if isinstance(v, float | int) and not isinstance(v, bool):
            object.__setattr__(obj, f.name, _finite(f.name, v, strict=f.name in strict))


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
        _check_fields(self, strict=("effort_weight",))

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
        _check_fields(
            self,
            strict=(
                "inertia_kgm2",
                "relaxed_stiffness_Nm_per_rad",
                "stiffness_gain_per_rad",
                "motor_noise_hold_s",
                "max_cocontraction_Nm",
            ),
        )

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
        _check_fields(self, strict=("tau_trials", "solo_tau_trials"))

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


@dataclass(frozen=True)
class HumanPopulation:
    """Typical values and log-normal spreads of simulated participants.

    Each ``*_spread`` is the standard deviation of ``log`` of the parameter's factor
    around the typical value of ``hyper``, ``wrist`` or ``learning`` (0 gives identical
    participants).

    Attributes
    ----------
    hyper, wrist, learning : HumanHyper, WristParams, LearningCurve
        Typical values.
    effort_weight_spread, bias_spread, relaxed_spread, gain_spread, motor_noise_spread,
    lag_spread, learning_spread : float
        Spreads of R, both sensing biases (one common factor), K_0 and D_0 (one factor),
        kappa, sigma_0, the final lag, and the extra cocontraction and tau: each
        participant's value is the typical one times ``exp(spread z)``, ``z ~ N(0, 1)``, so
        a spread is the std of the log of that factor (dimensionless).
    emg_gain_Nm_per_mV, emg_offset_Nm : float
        Typical calibration a (Nm/mV) and b (Nm) of each muscle. 20, 0.3.
    emg_spread : float
        Spread of a and b (independent per muscle). 0.3.
    emg_noise_gain_mV, emg_baseline_mV : float
        EMG std per unit activation and electrode noise std, mV (see
        :func:`soie.analysis.emg.synthetic_emg`). 1.0, 0.005.
    hold_accuracy : float
        Relative std of the torque a participant produces in a calibration hold, a
        fraction of the requested torque (dimensionless). 0.03.
    centre_time_s : float
        Typical time to bring the cursor back to the centre after the rest, s. 1.5.
    break_probability : float
        Chance, before a trial, that the participant takes a break instead. 0.03.
    break_range_s : tuple of float
        A break lasts a uniform time in this range, s. (10, 40).
    """

    hyper: HumanHyper = field(default_factory=HumanHyper)
    wrist: WristParams = field(default_factory=WristParams)
    learning: LearningCurve = field(default_factory=LearningCurve)
    effort_weight_spread: float = 0.25
    bias_spread: float = 0.10
    relaxed_spread: float = 0.20
    gain_spread: float = 0.15
    motor_noise_spread: float = 0.30
    lag_spread: float = 0.30
    learning_spread: float = 0.30
    emg_gain_Nm_per_mV: float = 20.0
    emg_offset_Nm: float = 0.3
    emg_spread: float = 0.30
    emg_noise_gain_mV: float = 1.0
    emg_baseline_mV: float = 0.005
    hold_accuracy: float = 0.03
    centre_time_s: float = 1.5
    break_probability: float = 0.03
    break_range_s: tuple[float, float] = (10.0, 40.0)

    def __post_init__(self) -> None:
        _check_fields(self, strict=("emg_gain_Nm_per_mV", "emg_offset_Nm", "emg_noise_gain_mV"))
        if not 0.0 <= self.break_probability <= 1.0:
            raise InputError(f"break_probability must be in [0, 1], got {self.break_probability!r}")
        lo, hi = (float(v) for v in self.break_range_s)
        if not (0 <= lo <= hi and math.isfinite(hi)):
            raise InputError(
                "break_range_s must be (low, high) with 0 <= low <= high, "
                f"got {self.break_range_s!r}"
            )


@dataclass(frozen=True)
class SimulatedHuman:
    """One simulated participant.

    Attributes
    ----------
    participant : int
        Index in the cohort, 0-based.
    seed : int
        Root seed of the cohort; every random stream of this participant is
        ``SeedSequence(seed, spawn_key=(participant, stream, ...))``.
    hyper : HumanHyper
        This participant's sensing biases and effort weight.
    wrist : WristParams
        This participant's wrist.
    learning : LearningCurve
        This participant's learning.
    flexor, extensor : soie.analysis.emg.Calibration
        The true ``tau = a u + b`` of each muscle (Nm from mV of envelope).
    emg_noise_gain_mV, emg_baseline_mV : float
        EMG synthesis settings, mV.
    hold_accuracy : float
        Relative std of a calibration hold's torque, a fraction of the requested torque
        (dimensionless).
    centre_time_s, break_probability, break_range_s
        Start-gating behaviour (see :meth:`time_to_centre_s`).
    """

    participant: int
    seed: int
    hyper: HumanHyper
    wrist: WristParams
    learning: LearningCurve
    flexor: Calibration
    extensor: Calibration
    emg_noise_gain_mV: float = 1.0
    emg_baseline_mV: float = 0.005
    hold_accuracy: float = 0.03
    centre_time_s: float = 1.5
    break_probability: float = 0.03
    break_range_s: tuple[float, float] = (10.0, 40.0)

    def rng(self, stream: int, *index: int) -> np.random.Generator:
        """The generator of one random stream of this participant.

        Further positional integers extend the key: the trial's index for streams 2, 3.

        Parameters
        ----------
        stream : int
            0 calibration, 1 start gating, 2 a trial's noise, 3 a trial's EMG.
        """
        key = (int(self.participant), int(stream), *(int(i) for i in index))
        return np.random.default_rng(np.random.SeedSequence(int(self.seed), spawn_key=key))

    def time_to_centre_s(self, rng: np.random.Generator) -> float:
        """Seconds after the rest until the cursor is at the centre (a break sometimes).

        ``centre_time_s`` times a log-normal factor (log-sd 0.3), plus, with probability
        ``break_probability``, a break uniform in ``break_range_s``.

        Parameters
        ----------
        rng : numpy.random.Generator
            The gating stream.
        """
        t = self.centre_time_s * math.exp(0.3 * float(rng.standard_normal()))
        if float(rng.random()) < self.break_probability:
            lo, hi = self.break_range_s
            t += float(rng.uniform(lo, hi))
        return t

    def cocontraction_Nm(
        self, lambda_star: ArrayLike, trial_in_block: ArrayLike, variation: ArrayLike = 0.0
    ) -> FloatArray:
        """Cocontraction of trial j of a condition whose SOIE optimum is ``lambda_star``, Nm.

        ``(c* + c_extra exp(-j / tau)) exp(trial_variability z)`` for the trial's standard
        normal draw ``z = variation``, clipped to ``[0, max_cocontraction_Nm]``.

        Parameters
        ----------
        lambda_star : array_like
            lambda* of the condition, dimensionless; broadcast together with
            ``trial_in_block`` and ``variation``.
        trial_in_block : array_like
            j, 0-based.
        variation : array_like
            z, the trial's standard normal draw, dimensionless (0: none); same broadcast.
        """
        c = cocontraction_from_lambda(lambda_star, gain_per_rad=self.wrist.stiffness_gain_per_rad)
        c = c + self.learning.extra_cocontraction(trial_in_block)
        c = c * np.exp(self.learning.trial_variability * np.asarray(variation, dtype=float))
        return np.clip(c, 0.0, self.wrist.max_cocontraction_Nm)


def draw_humans(
    n: int, *, seed: int = 0, population: HumanPopulation | None = None
) -> list[SimulatedHuman]:
    """Draw ``n`` simulated participants.

    Participant i draws from ``SeedSequence(seed).spawn(n)[i]`` only, so participant i is
    the same whatever ``n`` (>= i + 1).

    Parameters
    ----------
    n : int
        Number of participants, >= 0.
    seed : int
        Root seed, >= 0.
    population : HumanPopulation, optional
        Typical values and spreads.

    Returns
    -------
    list of SimulatedHuman
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 0:
        raise InputError(f"number of participants must be an integer >= 0, got {n!r}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")
    pop = HumanPopulation() if population is None else population
    out = []
    for i, child in enumerate(np.random.SeedSequence(int(seed)).spawn(int(n))):
        g = np.random.default_rng(child)

        def factor(spread: float, gen: np.random.Generator = g) -> float:
            return math.exp(spread * float(gen.standard_normal()))

        r = factor(pop.effort_weight_spread)
        b = factor(pop.bias_spread)
        k0 = factor(pop.relaxed_spread)
        kap = factor(pop.gain_spread)
        mot = factor(pop.motor_noise_spread)
        lag = factor(pop.lag_spread)
        lc = factor(pop.learning_spread)
        lt = factor(pop.learning_spread)
        a_f, b_f, a_e, b_e = (factor(pop.emg_spread) for _ in range(4))
        hyper = HumanHyper(
            sharp_bias_deg=pop.hyper.sharp_bias_deg * b,
            noisy_bias_deg=pop.hyper.noisy_bias_deg * b,
            effort_weight=pop.hyper.effort_weight * r,
        )
        w = pop.wrist
        wrist = replace(
            w,
            relaxed_stiffness_Nm_per_rad=w.relaxed_stiffness_Nm_per_rad * k0,
            relaxed_damping_Nms_per_rad=w.relaxed_damping_Nms_per_rad * k0,
            stiffness_gain_per_rad=w.stiffness_gain_per_rad * kap,
            motor_noise_std_Nm=w.motor_noise_std_Nm * mot,
            lag_s=w.lag_s * lag,
        )
        learning = replace(
            pop.learning,
            extra_cocontraction_Nm=pop.learning.extra_cocontraction_Nm * lc,
            tau_trials=pop.learning.tau_trials * lt,
        )
        out.append(
            SimulatedHuman(
                participant=i,
                seed=int(seed),
                hyper=hyper,
                wrist=wrist,
                learning=learning,
                flexor=Calibration(a=pop.emg_gain_Nm_per_mV * a_f, b=pop.emg_offset_Nm * b_f),
                extensor=Calibration(a=pop.emg_gain_Nm_per_mV * a_e, b=pop.emg_offset_Nm * b_e),
                emg_noise_gain_mV=pop.emg_noise_gain_mV,
                emg_baseline_mV=pop.emg_baseline_mV,
                hold_accuracy=pop.hold_accuracy,
                centre_time_s=pop.centre_time_s,
                break_probability=pop.break_probability,
                break_range_s=(float(pop.break_range_s[0]), float(pop.break_range_s[1])),
            )
        )
    return out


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
    k = _finite("gain_per_rad", gain_per_rad, strict=True)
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
    k = _finite("gain_per_rad", gain_per_rad, strict=True)
    return np.asarray(cocontraction_Nm, dtype=float) * k / DEG_PER_RAD


def _noise(
    wrist: WristParams, own: FloatArray, partner: FloatArray, scale: FloatArray
) -> NoiseModel:
    return NoiseModel.create(
        own_bias_deg=(own * scale)[..., None],
        own_std_deg=(wrist.own_std_deg * scale)[..., None],
        partner_bias_deg=(partner * scale)[..., None],
        partner_std_deg=(wrist.partner_std_deg * scale)[..., None],
        motor_std_Nm=0.0,
    )


def soie_lambda(
    own_bias_deg: ArrayLike,
    partner_bias_deg: ArrayLike,
    effort_weight: ArrayLike,
    *,
    wrist: WristParams | None = None,
    cost: CostParams | None = None,
) -> FloatArray:
    """lambda* of the human SOIE model for a batch of conditions and effort weights.

    The effort weight may differ across the batch although the optimiser takes one R:
    with zero initial state the error part of Jbar is quadratic in the noise (biases and
    standard deviations together), so ``Jbar(lambda; noise, R)`` is proportional to
    ``Jbar(lambda; s noise, R_ref)`` with ``s = sqrt(R_ref / R)``, and both have the same
    minimiser. Each condition's noise is scaled by its ``s`` and one batched optimisation
    with ``R_ref = cost.effort_weight`` gives every lambda* (tested against one-by-one
    optimisation).

    Parameters
    ----------
    own_bias_deg, partner_bias_deg : array_like
        delta_nu and delta_mu, deg; broadcast together with ``effort_weight``.
    effort_weight : array_like
        R, the weight of lambda^2 per step (dimensionless), > 0; broadcast together with
        the biases.
    wrist : WristParams, optional
        The SOIE agent (K_0, D_0, H, rho) and the noise stds.
    cost : CostParams, optional
        Q, horizon and grid (paper defaults); its ``effort_weight`` is only the reference.

    Returns
    -------
    ndarray, shape of the broadcast inputs
        lambda*, in [cost.lambda_min, cost.lambda_max].
    """
    w = WristParams() if wrist is None else wrist
    c = CostParams() if cost is None else cost
    own, partner, r = np.broadcast_arrays(
        np.asarray(own_bias_deg, dtype=float),
        np.asarray(partner_bias_deg, dtype=float),
        np.asarray(effort_weight, dtype=float),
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
    agent = LinearAgent.from_params(w.agent())
    noise = _noise(w, own.ravel(), partner.ravel(), scale)
    res = optimize_conditions(agent, noise, cost_ref)
    return np.asarray(res.lam, dtype=float).reshape(shape)


def predicted_error_deg(
    own_bias_deg: ArrayLike,
    partner_bias_deg: ArrayLike,
    lam: ArrayLike,
    *,
    wrist: WristParams | None = None,
    cost: CostParams | None = None,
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

    Returns
    -------
    ndarray, broadcast shape
    """
    w = WristParams() if wrist is None else wrist
    c = CostParams() if cost is None else cost
    own, partner, a = np.broadcast_arrays(
        np.asarray(own_bias_deg, dtype=float),
        np.asarray(partner_bias_deg, dtype=float),
        np.asarray(lam, dtype=float),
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
    noise = _noise(w, own.ravel(), partner.ravel(), np.ones(own.size))
    j = exact_cost(agent, noise, err_cost, a.ravel()[:, None])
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
    k = _finite("spring_Nm_per_rad", spring_Nm_per_rad)
    with np.errstate(divide="ignore", invalid="ignore"):
        share = np.where(kr + k > 0, kr / (kr + k), 0.0)
    return np.asarray(floor_deg + np.abs(d) * share, dtype=float)


# ------------------------------------------------------------------------------ the loop


def dyad_reference_noise_rad(
    *,
    target_rad: FloatArray,
    lagged_target_rad: FloatArray,
    offset_deg: FloatArray,
    offset_velocity_deg_s: FloatArray,
    motor_noise_Nm: FloatArray,
    stiffness_Nm_per_rad: ArrayLike,
    damping_Nms_per_rad: ArrayLike,
    inertia_kgm2: float,
) -> FloatArray:
    """The human's command as a sensing noise of an impedance-controlled handle, rad.

    :func:`soie.sim.dyad.simulate_dyad` commands each handle
    ``u = I eta_ddot - K (q - eta - nu) - D (qdot - eta_dot)`` with the true target
    ``eta``. The wrist commands ``I r_ddot - K (q - r) - D (qdot - r_dot) + zeta`` about its
    reference ``r = eta(t - ell) + o(t)`` (lagged target plus visual offset). The two are
    equal, sample by sample, for

    ``nu = (r - eta) + [D (r_dot - eta_dot) + I (r_ddot - eta_ddot) + zeta] / K``,

    which this returns (K = K_0 + kappa c > 0 always, the relaxed wrist being stiff).

    Parameters
    ----------
    target_rad : ndarray, shape (n_steps, n_trials, 3)
        True target position, velocity, acceleration (rad, rad/s, rad/s^2) on the
        control grid (last axis).
    lagged_target_rad : ndarray, shape (n_steps, n_trials, 3)
        The same at ``t - ell``.
    offset_deg, offset_velocity_deg_s : ndarray, shape (n_steps, n_trials)
        Visual offset o and its rate (:mod:`soie.sim.visual`), deg, deg/s.
    motor_noise_Nm : ndarray, shape (n_steps, n_trials)
        zeta, Nm.
    stiffness_Nm_per_rad, damping_Nms_per_rad : array_like, shape (n_trials,)
        K and D of the wrist in each trial.
    inertia_kgm2 : float
        I of the controller's feed-forward (the handle with the wrist).

    Returns
    -------
    ndarray, shape (n_steps, n_trials)
    """
    k = np.asarray(stiffness_Nm_per_rad, dtype=float)
    d = np.asarray(damping_Nms_per_rad, dtype=float)
    if np.any(k <= 0) or not np.all(np.isfinite(k)):
        raise InputError("wrist stiffness must be finite and > 0")
    dp = lagged_target_rad[..., 0] - target_rad[..., 0] + offset_deg / DEG_PER_RAD
    dv = lagged_target_rad[..., 1] - target_rad[..., 1] + offset_velocity_deg_s / DEG_PER_RAD
    da = lagged_target_rad[..., 2] - target_rad[..., 2]
    return np.asarray(dp + (d * dv + inertia_kgm2 * da + motor_noise_Nm) / k, dtype=float)


def muscle_torques(net_Nm: ArrayLike, cocontraction_Nm: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Flexor and extensor torque magnitudes for a net torque and a cocontraction, Nm.

    ``tau_f = c + max(u, 0)``, ``tau_e = c + max(-u, 0)`` (flexion positive), so that
    ``tau_f - tau_e = u`` and ``min(tau_f, tau_e) = c``.

    Parameters
    ----------
    net_Nm : array_like
        Net active wrist torque u, Nm.
    cocontraction_Nm : array_like
        c >= 0, Nm; broadcast against ``net_Nm``.

    Returns
    -------
    tau_f, tau_e : ndarray
        Magnitudes, Nm, >= 0.
    """
    u = np.asarray(net_Nm, dtype=float)
    c = np.asarray(cocontraction_Nm, dtype=float)
    if np.any(c < 0):
        raise InputError("cocontraction must be >= 0")
    return np.asarray(c + np.maximum(u, 0.0)), np.asarray(c + np.maximum(-u, 0.0))


def emg_activation(
    torque_Nm: ArrayLike,
    calibration: Calibration,
    *,
    noise_gain_mV: float = 1.0,
    baseline_mV: float = 0.005,
) -> FloatArray:
    """Activation whose expected EMG envelope is ``(tau - b) / a`` (at least the noise floor).

    Inverts :func:`soie.analysis.emg.expected_envelope`:
    ``sqrt(2/pi) sqrt((g x)^2 + s0^2) = max((tau - b) / a, sqrt(2/pi) s0)``.

    Parameters
    ----------
    torque_Nm : array_like
        Muscle torque magnitude, Nm.
    calibration : Calibration
        The muscle's true a (Nm/mV), b (Nm).
    noise_gain_mV, baseline_mV : float
        g and s0 of the EMG synthesis, mV.

    Returns
    -------
    ndarray
        Activation >= 0.
    """
    tau = np.asarray(torque_Nm, dtype=float)
    floor = _MEAN_ABS_NORMAL * baseline_mV
    env = np.maximum((tau - calibration.b) / calibration.a, floor)
    sd2 = (env / _MEAN_ABS_NORMAL) ** 2 - baseline_mV**2
    return np.asarray(np.sqrt(np.maximum(sd2, 0.0)) / noise_gain_mV)


def synthetic_muscle_emg(
    human: SimulatedHuman,
    tau_flexor_Nm: ArrayLike,
    tau_extensor_Nm: ArrayLike,
    rng: np.random.Generator,
    *,
    fs_hz: float = 100.0,
) -> tuple[FloatArray, FloatArray]:
    """Flexor and extensor EMG of a participant for given muscle torques, mV.

    Parameters
    ----------
    human : SimulatedHuman
    tau_flexor_Nm, tau_extensor_Nm : array_like, shape (..., n_samples)
        Muscle torque magnitudes, Nm.
    rng : numpy.random.Generator
        Draws the flexor's noise first, then the extensor's.
    fs_hz : float
        Sampling rate, Hz. 100 (the paper's EMG rate).

    Returns
    -------
    emg_flexor, emg_extensor : ndarray, shape (..., n_samples)
    """
    g, s0 = human.emg_noise_gain_mV, human.emg_baseline_mV
    act_f = emg_activation(tau_flexor_Nm, human.flexor, noise_gain_mV=g, baseline_mV=s0)
    act_e = emg_activation(tau_extensor_Nm, human.extensor, noise_gain_mV=g, baseline_mV=s0)
    return (
        synthetic_emg(act_f, fs_hz, rng, noise_gain=g, baseline_mV=s0),
        synthetic_emg(act_e, fs_hz, rng, noise_gain=g, baseline_mV=s0),
    )


@dataclass(frozen=True, eq=False)
class CalibrationRecording:
    """EMG of the isometric calibration (flexion then extension holds).

    Attributes
    ----------
    time_s : ndarray, shape (n,)
    emg_flexor_mV, emg_extensor_mV : ndarray, shape (n,)
    flexion_Nm, extension_Nm : ndarray, shape (n,)
        Requested torque magnitudes (0 at rest).
    produced_flexion_Nm, produced_extension_Nm : ndarray, shape (n,)
        The torques actually produced (the requested ones within the hold accuracy).
    fs_hz : float
    protocol : CalibrationProtocol
    """

    time_s: FloatArray
    emg_flexor_mV: FloatArray
    emg_extensor_mV: FloatArray
    flexion_Nm: FloatArray
    extension_Nm: FloatArray
    produced_flexion_Nm: FloatArray
    produced_extension_Nm: FloatArray
    fs_hz: float
    protocol: CalibrationProtocol


def calibration_recording(
    human: SimulatedHuman,
    rng: np.random.Generator | None = None,
    *,
    protocol: CalibrationProtocol | None = None,
    fs_hz: float = 100.0,
) -> CalibrationRecording:
    """Simulate a participant's calibration: EMG while holding 1, 2, 3, 4 Nm.

    During each hold the participant produces the requested torque times ``1 + e``,
    ``e ~ N(0, hold_accuracy^2)`` (one per hold), with the antagonist at rest.

    Parameters
    ----------
    human : SimulatedHuman
    rng : numpy.random.Generator, optional
        Default: the participant's calibration stream.
    protocol : CalibrationProtocol, optional
        The paper's (:func:`soie.analysis.emg.calibration_protocol`) by default.
    fs_hz : float
        EMG rate, Hz. 100.
    """
    proto = calibration_protocol() if protocol is None else protocol
    g = human.rng(0) if rng is None else rng
    t, flex, ext = proto.target_torques(fs_hz)
    segs = proto.segments()
    prod = {"flexion": flex.copy(), "extension": ext.copy()}
    for direction, start, stop in zip(
        segs["direction"],
        segs["start_s"].to_numpy(float),
        segs["stop_s"].to_numpy(float),
        strict=True,
    ):
        on = (t >= start) & (t < stop)
        prod[str(direction)][on] *= 1.0 + human.hold_accuracy * float(g.standard_normal())
    emg_f, emg_e = synthetic_muscle_emg(human, prod["flexion"], prod["extension"], g, fs_hz=fs_hz)
    return CalibrationRecording(
        time_s=t,
        emg_flexor_mV=emg_f,
        emg_extensor_mV=emg_e,
        flexion_Nm=flex,
        extension_Nm=ext,
        produced_flexion_Nm=prod["flexion"],
        produced_extension_Nm=prod["extension"],
        fs_hz=float(fs_hz),
        protocol=proto,
    )


def fit_muscle_calibration(recording: CalibrationRecording) -> tuple[Calibration, Calibration]:
    """Fit ``tau = a u + b`` (a, b > 0) for the flexor and the extensor of a recording.

    Envelope (:func:`soie.analysis.emg.envelope`), mean envelope per hold
    (:func:`soie.analysis.emg.hold_levels`), bounded least squares against the requested
    torques (:func:`soie.analysis.emg.fit_calibration`).

    Parameters
    ----------
    recording : CalibrationRecording
        From :func:`calibration_recording` (or a device).

    Returns
    -------
    flexor, extensor : Calibration
    """
    out = []
    pairs: tuple[tuple[FloatArray, Literal["flexion", "extension"]], ...] = (
        (recording.emg_flexor_mV, "flexion"),
        (recording.emg_extensor_mV, "extension"),
    )
    for emg, direction in pairs:
        env = envelope(emg, recording.fs_hz)
        levels, torques = hold_levels(env, recording.fs_hz, direction, recording.protocol)
        out.append(fit_calibration(levels, torques))
    return out[0], out[1]
