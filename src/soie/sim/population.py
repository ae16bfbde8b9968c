"""A population of simulated participants: individual variation and seeding.

:func:`draw_humans` draws each participant's parameters (effort weight, sensing biases,
relaxed wrist, kappa, motor noise, lag, learning, EMG gains) from log-normal spreads
(:class:`HumanPopulation`) around the typical human of :mod:`soie.sim.human`, from that
participant's own seed stream (``SeedSequence(seed).spawn``), so a participant does not depend
on how many others are drawn or how trials are batched. A drawn :class:`SimulatedHuman` holds
its own random streams (``SeedSequence(seed, spawn_key=(participant, stream, ...))``), its
cocontraction over the trials of a condition, and when it is ready to start a trial.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie._validate import check_fields, nonneg, positive
from soie.analysis.emg import Calibration
from soie.sim.human import HumanHyper, LearningCurve, WristParams, cocontraction_from_lambda

__all__ = ["HumanPopulation", "SimulatedHuman", "draw_humans"]

FloatArray = NDArray[np.float64]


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
        strict = ("emg_gain_Nm_per_mV", "emg_offset_Nm", "emg_noise_gain_mV")
        check_fields(self, dict.fromkeys(strict, positive), default=nonneg, numbers_only=True)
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
