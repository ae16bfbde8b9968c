"""What a simulated human senses, and how it learns its impedance from it across trials.

The human of :mod:`soie.sim.human` picks its cocontraction by SOIE. Here the noise it puts
into its SOIE model comes from what it can sense, each choice stated before any result:

What it sees (own channel)
    The stimulus of :mod:`soie.sim.visual`: the sharp 8 mm disk, or the cloud of 8 dots
    (one replaced every 100 ms, each living 800 ms). Its visual estimate of the target is
    the centroid of the visible dots (the disk's centre when sharp). Its own perceptual
    bias is not observable to it, so its estimate of that bias is **0**
    (``VisualSense.bias_deg``). With an own bias of 0 the ``paper`` and ``plant``
    readings of :mod:`soie.readings` coincide for the human: they differ only in the sign
    of the own bias against the partner's (the cost is even in a common sign flip).

    The centroid's error is zero-mean and correlated over hundreds of ms, not SOIE's
    (bias, white std). It enters the model as a Gauss-Markov disturbance on the own
    channel (:class:`soie.disturbance.GaussMarkov`) with

    - std = the angular spread of one dot over its life divided by sqrt(8):
      :func:`soie.sim.visual.cloud_offset_rms_deg`, 2.97 deg for the paper's cloud (the
      dots' 7.01 deg offsets and their 10.01 deg/s drift over ages uniform on [0, 0.8) s);
    - time constant = the centroid error's integral time scale, the tau whose
      ``exp(-Delta / tau)`` has the same integral over Delta > 0 as the centroid's
      autocorrelation (:func:`cloud_correlation_time_s`). Two instants Delta apart share a
      fraction ``1 - Delta / L`` of their dots (L = 0.8 s, the dots' life), and a shared dot
      has drifted ``w u`` and ``w (u + Delta)``, so the integral is
      ``(sigma_a^2 L / 2 + sigma_w^2 L^3 / 8) / (sigma_a^2 + sigma_w^2 L^2 / 3)``: half a
      dot's life (0.4 s) without drift, 0.370 s with the paper's 10.01 deg/s drift.

    Both come from the stimulus; neither is fitted. The disk adds no disturbance; both
    feedbacks keep the model's white sensing std (Table I's 0.05 deg).

What it feels (haptic channel)
    The interaction torque tau on its hand through the spring k: ``tau / k`` is the
    partner's angle relative to its own hand (the first, exact, step of the robot's
    :class:`soie.control.adaptive.NoiseEstimator`). Over the previous trial the human takes
    its mean as the haptic bias and its standard deviation as the haptic std, white per
    step, as SOIE models the haptic channel (:func:`felt_haptics`). The robot's estimator
    goes further: it corrects ``tau / k`` for the partner's known control law (stiffness,
    viscosity, inertia) and refers it to its own sensed target. A human does not know its
    partner's control law, so that correction does not apply here, and the slow part of
    ``tau / k`` (tracking differences correlated over the target's period) is counted in
    the white std: a stated simplification.

How it learns
    Within a block of one condition, the estimate after j trials is the running mean of
    the j trials' measurements, weight 1/j (:class:`RunningMean`). Before the first trial
    of a block it has felt nothing of this partner and uses the prior of a perfect
    partner: bias 0 and Table I's 0.05 deg std. Blocks start afresh, so no curve of the
    paper is matched and the blocks of a participant are independent.

The former choice, a haptic bias computed by formula from the robot's bias and stiffness
(:func:`soie.sim.human.effective_partner_bias_deg`), survives only as the labelled
comparison ``human="formula"`` of the human-robot experiment.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie._validate import check_fields, finite, nonneg, positive
from soie.model import DEG_PER_RAD
from soie.params import CostParams
from soie.sim.human import WristParams, soie_lambda
from soie.sim.visual import DotCloud, cloud_offset_rms_deg

__all__ = [
    "PRIOR_TAU_S",
    "HapticSense",
    "RunningMean",
    "VisualSense",
    "cloud_correlation_time_s",
    "felt_haptics",
    "partner_offset_deg",
    "sensed_lambda",
    "visual_sense",
]

FloatArray = NDArray[np.float64]

#: The prior time scale of the haptic fluctuation, s: a perfect partner's (std 0.05 deg) has
#: none that matters; the first felt trial replaces it (weight 1/j).
PRIOR_TAU_S = 0.1


@dataclass(frozen=True)
class VisualSense:
    """The own-channel noise a human's SOIE model takes from its visual feedback.

    Attributes
    ----------
    bias_deg : float
        Estimated own bias, deg: 0 (the own bias is not observable).
    white_std_deg : float
        White sensing std per step, deg (Table I: 0.05).
    cloud_std_deg : float
        Stationary std of the cloud centroid's error, deg; 0 for the disk.
    cloud_tau_s : float
        Its time constant, s; :func:`visual_sense` gives :func:`cloud_correlation_time_s`
        (0.370 s for the paper's cloud; the default 0.4 s is the value without drift).
    """

    bias_deg: float = 0.0
    white_std_deg: float = 0.05
    cloud_std_deg: float = 0.0
    cloud_tau_s: float = 0.4

    def __post_init__(self) -> None:
        check_fields(
            self,
            {"cloud_tau_s": positive, "bias_deg": finite},
            default=nonneg,
            numbers_only=True,
        )


def cloud_correlation_time_s(cloud: DotCloud | None = None) -> float:
    """Integral time scale of the cloud centroid's error, s (module docstring).

    ``(sigma_a^2 L / 2 + sigma_w^2 L^3 / 8) / (sigma_a^2 + sigma_w^2 L^2 / 3)`` with the
    dots' angular std sigma_a (deg), drift std sigma_w (deg/s) and life L (s).

    Parameters
    ----------
    cloud : DotCloud, optional
        The cloud (the paper's by default: 0.370 s).
    """
    c = DotCloud() if cloud is None else cloud
    a2, w2, L = c.angular_std_deg**2, c.angular_velocity_std_deg_s**2, c.lifetime_s
    return (a2 * L / 2.0 + w2 * L**3 / 8.0) / (a2 + w2 * L**2 / 3.0)


def visual_sense(
    noisy: bool, *, cloud: DotCloud | None = None, white_std_deg: float = 0.05
) -> VisualSense:
    """The own-channel noise of the disk (``noisy=False``) or of the cloud.

    Parameters
    ----------
    noisy : bool
        True for the cloud of dots.
    cloud : DotCloud, optional
        The cloud (the paper's by default).
    white_std_deg : float
        White sensing std, deg (Table I: 0.05).

    Returns
    -------
    VisualSense
        Bias 0; for the cloud, std :func:`~soie.sim.visual.cloud_offset_rms_deg` and
        time constant :func:`cloud_correlation_time_s`.
    """
    c = DotCloud() if cloud is None else cloud
    if not noisy:
        return VisualSense(white_std_deg=white_std_deg, cloud_tau_s=cloud_correlation_time_s(c))
    return VisualSense(
        white_std_deg=white_std_deg,
        cloud_std_deg=cloud_offset_rms_deg(c),
        cloud_tau_s=cloud_correlation_time_s(c),
    )


@dataclass(frozen=True, eq=False)
class HapticSense:
    """Haptic bias, std and correlation time, one per trial (or per estimate).

    Attributes
    ----------
    bias_deg : ndarray, shape (n,)
        Mean of ``tau / k``: the partner's mean angle relative to the own hand, deg.
    std_deg : ndarray, shape (n,)
        Its standard deviation, deg.
    tau_s : ndarray, shape (n,)
        Its integral time scale, s: the sum of its autocorrelation up to the first lag where
        it is no longer positive, times the sample interval (used by ``haptic="markov"``).
    """

    bias_deg: FloatArray
    std_deg: FloatArray
    tau_s: FloatArray


def partner_offset_deg(interaction_torque_Nm: ArrayLike, spring_Nm_per_rad: float) -> FloatArray:
    """The partner's angle relative to the own hand, ``tau / k``, deg.

    The exact first step of what a hand (or the robot's
    :class:`soie.control.adaptive.NoiseEstimator`) decodes from the spring's torque.

    Parameters
    ----------
    interaction_torque_Nm : array_like
        The spring's torque on this hand, ``k (q_partner - q_own)``, Nm.
    spring_Nm_per_rad : float
        k, Nm/rad (> 0).
    """
    k = positive("spring stiffness", spring_Nm_per_rad)
    return np.asarray(interaction_torque_Nm, dtype=float) / k * DEG_PER_RAD


def _integral_time(x: FloatArray, dt_s: float) -> FloatArray:
    """Integral time scale of each column (mean removed, NaN as 0), s."""
    x = np.where(np.isfinite(x), x - np.nanmean(x, axis=0), 0.0)
    n = x.shape[0]
    # One transform per column: the FFT of several columns at once takes a vectorised path
    # whose last digits differ from a single column's, and a trial's result must not
    # depend on the trials beside it.
    acf = np.empty(x.shape)
    for j in range(x.shape[1]):
        f = np.fft.rfft(x[:, j], 2 * n)
        acf[:, j] = np.fft.irfft(f * np.conj(f))[:n]
    with np.errstate(invalid="ignore", divide="ignore"):
        acf = acf / acf[0]
    out = np.empty(x.shape[1])
    for j in range(x.shape[1]):
        a = acf[:, j]
        if not np.isfinite(a[0]):
            out[j] = dt_s  # a constant signal: no correlation to speak of
            continue
        stop = int(np.argmax(a <= 0)) if np.any(a <= 0) else n
        out[j] = dt_s * max(0.5, float(a[:stop].sum()) - 0.5)  # trapezoid from lag 0
    return out


def felt_haptics(
    interaction_torque_Nm: ArrayLike, spring_Nm_per_rad: float, *, dt_s: float = 0.01
) -> HapticSense:
    """What a hand feels of its partner over a trial: mean, std, time scale of ``tau / k``.

    Samples that are NaN are left out (a torque sensor's dropped samples).

    Parameters
    ----------
    interaction_torque_Nm : array_like, shape (n_samples, n_trials)
        The spring's torque on this hand, ``k (q_partner - q_own)``, Nm.
    spring_Nm_per_rad : float
        k, Nm/rad (> 0).
    dt_s : float
        Sample interval, s (0.01: the 100 Hz record).

    Returns
    -------
    HapticSense
        Per trial: deg, deg and s.
    """
    tau = np.asarray(interaction_torque_Nm, dtype=float)
    if tau.ndim == 1:
        tau = tau[:, None]
    if tau.ndim != 2 or tau.shape[0] < 2:
        raise InputError("interaction torque must have shape (n_samples >= 2, n_trials)")
    offset = partner_offset_deg(tau, spring_Nm_per_rad)
    ok = np.isfinite(offset)
    if not np.all(ok.sum(axis=0) >= 2):
        raise InputError("every trial needs at least 2 finite torque samples")
    with np.errstate(invalid="ignore"):
        mean = np.nanmean(offset, axis=0)
        std = np.nanstd(offset, axis=0)
    return HapticSense(
        bias_deg=np.asarray(mean),
        std_deg=np.asarray(std),
        tau_s=_integral_time(offset, positive("sample interval", dt_s)),
    )


class RunningMean:
    """The learning rule: a running mean of per-trial estimates, weight 1/j.

    ``x_hat_j = x_hat_{j-1} + (x_j - x_hat_{j-1}) / j`` after the j-th measurement, i.e. the
    plain mean of the j measurements so far; before any, the prior.

    Parameters
    ----------
    prior : array_like, shape (n, m)
        The estimate before any measurement (n learners, m quantities).
    """

    def __init__(self, prior: ArrayLike) -> None:
        p = np.array(prior, dtype=float, ndmin=2)
        if not np.all(np.isfinite(p)):
            raise InputError("the prior must be finite")
        self.value: FloatArray = p.copy()
        self.count = np.zeros(p.shape[0], dtype=int)

    def update(self, measurement: ArrayLike, learners: ArrayLike | None = None) -> None:
        """Fold one measurement of each learner in ``learners`` (all by default).

        Parameters
        ----------
        measurement : array_like, shape (len(learners), m)
            This trial's measurements; a row with a NaN is skipped (nothing was felt).
        learners : array_like of int, shape (k,), optional
            Which learners measured: row indices of the prior's n learners (all n by
            default).
        """
        idx = np.arange(self.value.shape[0]) if learners is None else np.asarray(learners)
        x = np.array(measurement, dtype=float, ndmin=2)
        if x.shape != (idx.size, self.value.shape[1]):
            raise InputError(
                f"measurement must have shape ({idx.size}, {self.value.shape[1]}), got {x.shape}"
            )
        ok = np.all(np.isfinite(x), axis=1)
        idx, x = idx[ok], x[ok]
        self.count[idx] += 1
        self.value[idx] += (x - self.value[idx]) / self.count[idx, None]


def sensed_lambda(
    visual: VisualSense | list[VisualSense],
    haptic_bias_deg: ArrayLike,
    haptic_std_deg: ArrayLike,
    effort_weight: ArrayLike,
    *,
    wrist: WristParams | Sequence[WristParams] | None = None,
    cost: CostParams | None = None,
    haptic_tau_s: ArrayLike | None = None,
) -> FloatArray:
    """lambda* of a human from what it senses, batched.

    The human's SOIE model (:func:`soie.sim.human.soie_lambda`) with own bias
    ``visual.bias_deg`` (0), own white std ``visual.white_std_deg`` plus the cloud's
    Gauss-Markov disturbance, and the haptic bias and std it felt. The reading is ``paper``;
    with an own bias of 0 the ``plant`` reading gives the same lambda (module docstring).

    Parameters
    ----------
    visual : VisualSense or list of VisualSense
        One for all, or one per condition.
    haptic_bias_deg, haptic_std_deg : array_like, shape (n,)
        The haptic estimate, deg.
    effort_weight : array_like, shape (n,)
        R of each human (dimensionless, > 0).
    wrist : WristParams or sequence of WristParams, optional
        The SOIE agent (K_0, D_0, H, rho); or one per condition (one batched optimisation,
        :func:`soie.sim.human.soie_lambda`).
    cost : CostParams, optional
        Q, horizon and grid.
    haptic_tau_s : array_like, shape (n,), optional
        None (default, ``haptic="white"``): the felt std is a white std per step, as SOIE
        models the haptic channel. Given (``haptic="markov"``): the felt fluctuation is a
        Gauss-Markov disturbance of that std and this time scale (s) on the haptic channel,
        beside Table I's white 0.05 deg.

    Returns
    -------
    ndarray, shape (n,)
    """
    bias = np.atleast_1d(np.asarray(haptic_bias_deg, dtype=float))
    std = np.atleast_1d(np.asarray(haptic_std_deg, dtype=float))
    r = np.broadcast_to(np.asarray(effort_weight, dtype=float), bias.shape)
    vs = [visual] * bias.size if isinstance(visual, VisualSense) else list(visual)
    if len(vs) != bias.size or std.shape != bias.shape:
        raise InputError("give one visual sense, haptic bias and std per condition")
    markov: dict[str, Any] = {}
    if haptic_tau_s is not None:
        tau = np.broadcast_to(np.asarray(haptic_tau_s, dtype=float), bias.shape)
        markov = {"partner_cloud_std_deg": std, "partner_cloud_tau_s": tau}
        # The white part stays the wrist's Table I std (the model's haptic channel).
        first = wrist[0] if isinstance(wrist, Sequence) else (wrist or WristParams())
        std = np.full(bias.shape, first.partner_std_deg)
    return soie_lambda(
        np.array([v.bias_deg for v in vs]),
        bias,
        r,
        wrist=wrist,
        cost=cost,
        own_std_deg=np.array([v.white_std_deg for v in vs]),
        partner_std_deg=std,
        own_cloud_std_deg=np.array([v.cloud_std_deg for v in vs]),
        own_cloud_tau_s=np.array([v.cloud_tau_s for v in vs]),
        **markov,
    )
