"""Visual feedback of the target for a human: the sharp disk and the cloud of 8 dots.

The human-robot experiment (Methods, "Experiment protocol and procedure") shows the target
either as an 8 mm disk (*sharp*) or as a *cloud* of eight dots around it (*noisy*). Each dot
is drawn from three independent Gaussians: a vertical offset ``N(0, (15 mm)^2)``, an
angular offset ``N(0, (7.01 deg)^2)`` and an angular velocity ``N(0, (10.01 deg/s)^2)``;
one dot is replaced every 100 ms, in turn, so each dot lives 800 ms.

What a person perceives is modelled here as an offset ``o(t)`` of the perceived target from
the true target ``q*(t)``, in degrees of wrist angle:

- **cloud**: each dot sits at ``q*(t) + a + w (t - s)`` (``a`` its angular offset, ``w`` its
  angular velocity, ``s`` the time it appeared: every dot drifts with its own velocity
  away from where it was drawn). The perceived target is the mean angle of the eight
  visible dots, the best unweighted estimate a person could make from one frame, so
  ``o(t) = mean_i [a_i + w_i (t - s_i)]``. It is piecewise linear in time, jumps when a dot
  is replaced, and has zero mean and variance
  ``(sigma_a^2 + sigma_w^2 E[age^2]) / 8`` with ages uniform on [0, 0.8) s, so
  ``E[age^2] = 0.8^2 / 3`` and the RMS offset is about 2.97 deg
  (:func:`cloud_offset_rms_deg`). The vertical offset moves a dot off the wrist's circle;
  it does not change the angle a person reads, so it is kept (for drawing the cloud) but
  does not enter ``o(t)``.
- **disk**: the 8 mm disk is seen where it is; the only error is a small constant
  perceptual bias per trial, ``o(t) = b``, ``b ~ N(0, bias_std_deg^2)`` (0.5 deg by
  default, our choice: the paper gives no value).

At the start of a trial the cloud is already running: the eight dots visible at t = 0
appeared at ``-0.7, -0.6, ..., 0`` s, so their ages are spread as at any other time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie._validate import check_fields, nonneg, positive

__all__ = [
    "CloudTrials",
    "DiskTrials",
    "DotCloud",
    "SharpDisk",
    "cloud_offset_rms_deg",
    "draw_visual",
]

FloatArray = NDArray[np.float64]


# ------------------------------------------------------------------------------ the disk


@dataclass(frozen=True)
class SharpDisk:
    """The sharp feedback: an 8 mm disk on the target.

    Attributes
    ----------
    diameter_mm : float
        Disk diameter, mm. Paper: 8.
    bias_std_deg : float
        Std of the constant perceptual bias of one trial, deg. Default 0.5 (our choice).
    """

    diameter_mm: float = 8.0
    bias_std_deg: float = 0.5

    def __post_init__(self) -> None:
        check_fields(self, {"diameter_mm": positive, "bias_std_deg": nonneg})

    def draw(
        self, rng: np.random.Generator | Sequence[np.random.Generator], n_trials: int = 1
    ) -> DiskTrials:
        """Draw the bias of each trial.

        Parameters
        ----------
        rng : numpy.random.Generator or sequence of them
            One generator for the batch, or one per trial (then ``n_trials`` is their
            number and trial n draws from ``rng[n]`` alone).
        n_trials : int
            Number of trials when one generator is given.

        Returns
        -------
        DiskTrials
        """
        gens = _generators(rng, n_trials)
        if isinstance(gens, np.random.Generator):
            bias = gens.normal(0.0, 1.0, size=n_trials) * self.bias_std_deg
        else:
            bias = np.array([g.normal(0.0, 1.0) for g in gens]) * self.bias_std_deg
        return DiskTrials(self, np.asarray(bias, dtype=float))


@dataclass(frozen=True, eq=False)
class DiskTrials:
    """Sharp-disk trials: a constant perceptual bias per trial.

    Attributes
    ----------
    spec : SharpDisk
    bias_deg : ndarray, shape (n_trials,)
    """

    spec: SharpDisk
    bias_deg: FloatArray

    @property
    def n_trials(self) -> int:
        """Number of trials."""
        return int(self.bias_deg.size)

    def offset_deg(self, t_s: ArrayLike) -> FloatArray:
        """The bias, constant in time, deg.

        Parameters
        ----------
        t_s : array_like
            Trial times, s.

        Returns
        -------
        ndarray, shape (*t.shape, n_trials)
        """
        t = np.asarray(t_s, dtype=float)
        return np.broadcast_to(self.bias_deg, (*t.shape, self.n_trials)).copy()

    def offset_velocity_deg_s(self, t_s: ArrayLike) -> FloatArray:
        """Zero, deg/s.

        Parameters
        ----------
        t_s : array_like
            Trial times, s.

        Returns
        -------
        ndarray, shape (*t.shape, n_trials)
        """
        t = np.asarray(t_s, dtype=float)
        return np.zeros((*t.shape, self.n_trials))


# ------------------------------------------------------------------------------ the cloud


@dataclass(frozen=True)
class DotCloud:
    """The noisy feedback: a cloud of dots around the target (the paper's three Gaussians).

    Attributes
    ----------
    n_dots : int
        Dots visible at any time. Paper: 8.
    vertical_std_mm : float
        Std of a dot's vertical offset, mm. Paper: 15.
    angular_std_deg : float
        Std of a dot's angular offset from the target when it appears, deg. Paper: 7.01.
    angular_velocity_std_deg_s : float
        Std of a dot's angular velocity relative to the target, deg/s. Paper: 10.01.
    replace_period_s : float
        One dot is replaced every this many seconds, in turn, s. Paper: 0.1.
    """

    n_dots: int = 8
    vertical_std_mm: float = 15.0
    angular_std_deg: float = 7.01
    angular_velocity_std_deg_s: float = 10.01
    replace_period_s: float = 0.1

    def __post_init__(self) -> None:
        if isinstance(self.n_dots, bool) or not isinstance(self.n_dots, int) or self.n_dots < 1:
            raise InputError(f"n_dots must be an integer >= 1, got {self.n_dots!r}")
        rules = dict.fromkeys(
            ("vertical_std_mm", "angular_std_deg", "angular_velocity_std_deg_s"), nonneg
        )
        check_fields(self, {**rules, "replace_period_s": positive}, default=None)

    @property
    def lifetime_s(self) -> float:
        """How long each dot stays, s (n_dots x replace_period_s: 0.8 s)."""
        return self.n_dots * self.replace_period_s

    def n_spawns(self, duration_s: float) -> int:
        """Dots drawn for a trial: the 8 visible at 0 plus one per period.

        Parameters
        ----------
        duration_s : float
            Trial length, s.
        """
        d = nonneg("duration_s", duration_s)
        return self.n_dots + math.floor(d / self.replace_period_s + 1e-9) + 1

    def draw(
        self,
        rng: np.random.Generator | Sequence[np.random.Generator],
        n_trials: int = 1,
        *,
        duration_s: float = 20.0,
    ) -> CloudTrials:
        """Draw every dot of a batch of trials.

        Parameters
        ----------
        rng : numpy.random.Generator or sequence of them
            One generator for the batch, or one per trial (trial n draws from ``rng[n]``
            alone, so its cloud does not depend on the rest of the batch).
        n_trials : int
            Number of trials when one generator is given.
        duration_s : float
            Trial length, s; dots are drawn to cover ``[0, duration_s]``.

        Returns
        -------
        CloudTrials
        """
        gens = _generators(rng, n_trials)
        m = self.n_spawns(duration_s)
        if isinstance(gens, np.random.Generator):
            z = gens.standard_normal((n_trials, 3, m))
        else:
            z = np.stack([g.standard_normal((3, m)) for g in gens]) if gens else np.zeros((0, 3, m))
        return CloudTrials(
            spec=self,
            angle_deg=z[:, 0, :] * self.angular_std_deg,
            velocity_deg_s=z[:, 1, :] * self.angular_velocity_std_deg_s,
            vertical_mm=z[:, 2, :] * self.vertical_std_mm,
            duration_s=float(duration_s),
        )


@dataclass(frozen=True, eq=False)
class CloudTrials:
    """Every dot of a batch of cloud trials.

    Dot (spawn) ``s`` appears at ``spawn_time_s[s] = (s - n_dots + 1) replace_period_s``
    and is replaced ``n_dots`` periods later; at time t the visible dots are spawns
    ``floor(t / period) .. floor(t / period) + n_dots - 1``.

    Attributes
    ----------
    spec : DotCloud
    angle_deg : ndarray, shape (n_trials, n_spawns)
        Angular offset of each dot from the target when it appears, deg.
    velocity_deg_s : ndarray, shape (n_trials, n_spawns)
        Angular velocity of each dot relative to the target, deg/s.
    vertical_mm : ndarray, shape (n_trials, n_spawns)
        Vertical offset of each dot, mm (drawing only).
    duration_s : float
        The trial length the dots cover, s.
    """

    spec: DotCloud
    angle_deg: FloatArray
    velocity_deg_s: FloatArray
    vertical_mm: FloatArray
    duration_s: float

    @property
    def n_trials(self) -> int:
        """Number of trials."""
        return int(self.angle_deg.shape[0])

    @property
    def spawn_time_s(self) -> FloatArray:
        """Time each dot appears, s; shape (n_spawns,)."""
        n = self.spec.n_dots
        s = np.arange(self.angle_deg.shape[1])
        return np.asarray((s - n + 1) * self.spec.replace_period_s, dtype=float)

    def _first_visible(self, t: FloatArray) -> NDArray[np.intp]:
        if np.any(t < 0) or np.any(t > self.duration_s + 1e-9) or not np.all(np.isfinite(t)):
            raise InputError(
                f"cloud times must lie in [0, {self.duration_s:g}] s, the span its dots cover"
            )
        first = np.floor(t / self.spec.replace_period_s + 1e-9).astype(np.intp)
        return np.minimum(first, self.angle_deg.shape[1] - self.spec.n_dots)

    def dots(self, t_s: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The visible dots at one time.

        Parameters
        ----------
        t_s : float
            Trial time, s.

        Returns
        -------
        angle_deg : ndarray, shape (n_trials, n_dots)
            Angular offset of each visible dot from the target, deg.
        vertical_mm : ndarray, shape (n_trials, n_dots)
            Vertical offset, mm.
        age_s : ndarray, shape (n_dots,)
            Time since each dot appeared, s.
        """
        t = np.asarray(float(t_s))
        i0 = int(self._first_visible(t))
        idx = np.arange(i0, i0 + self.spec.n_dots)
        age = float(t) - self.spawn_time_s[idx]
        ang = self.angle_deg[:, idx] + self.velocity_deg_s[:, idx] * age
        return ang, self.vertical_mm[:, idx].copy(), age

    @cached_property
    def _cumulative(self) -> tuple[FloatArray, FloatArray]:
        """Running sums over spawns of ``a - w s`` and of ``w``, a leading 0; (n, m + 1)."""
        zero = np.zeros((self.n_trials, 1))
        drift = self.angle_deg - self.velocity_deg_s * self.spawn_time_s
        return (
            np.concatenate([zero, np.cumsum(drift, axis=1)], axis=1),
            np.concatenate([zero, np.cumsum(self.velocity_deg_s, axis=1)], axis=1),
        )

    def _window_sums(self, t: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Sums over the visible dots of ``a - w s`` and of ``w``; shape (*t.shape, n)."""
        n = self.spec.n_dots
        c_a, c_w = self._cumulative
        i0 = self._first_visible(t)
        sa = np.moveaxis(c_a[:, i0 + n] - c_a[:, i0], 0, -1)
        sw = np.moveaxis(c_w[:, i0 + n] - c_w[:, i0], 0, -1)
        return np.asarray(sa), np.asarray(sw)

    def offset_deg(self, t_s: ArrayLike) -> FloatArray:
        """Mean angle of the visible dots minus the target, deg.

        Parameters
        ----------
        t_s : array_like
            Trial times in ``[0, duration_s]``, s.

        Returns
        -------
        ndarray, shape (*t.shape, n_trials)
        """
        t = np.asarray(t_s, dtype=float)
        sa, sw = self._window_sums(t)
        return np.asarray((sa + t[..., None] * sw) / self.spec.n_dots)

    def offset_velocity_deg_s(self, t_s: ArrayLike) -> FloatArray:
        """Mean angular velocity of the visible dots, deg/s.

        The derivative of :meth:`offset_deg` between replacements (it jumps at them).

        Parameters
        ----------
        t_s : array_like
            Trial times in ``[0, duration_s]``, s.

        Returns
        -------
        ndarray, shape (*t.shape, n_trials)
        """
        t = np.asarray(t_s, dtype=float)
        _, sw = self._window_sums(t)
        return np.asarray(sw / self.spec.n_dots)


def cloud_offset_rms_deg(cloud: DotCloud | None = None) -> float:
    """RMS of the cloud's perceived-target offset over time and trials, deg.

    ``sqrt((sigma_a^2 + sigma_w^2 T_life^2 / 3) / n_dots)``: the mean of n independent dots,
    each with variance ``sigma_a^2 + sigma_w^2 age^2``, ages uniform on ``[0, T_life)`` with
    ``T_life = n_dots * replace_period_s``. For the paper's cloud, 2.97 deg.

    Parameters
    ----------
    cloud : DotCloud, optional
        The cloud (the paper's by default).
    """
    c = DotCloud() if cloud is None else cloud
    var = c.angular_std_deg**2 + c.angular_velocity_std_deg_s**2 * c.lifetime_s**2 / 3.0
    return math.sqrt(var / c.n_dots)


# ------------------------------------------------------------------------------ factory


def draw_visual(
    kind: Literal["sharp", "noisy"],
    rng: np.random.Generator | Sequence[np.random.Generator],
    n_trials: int = 1,
    *,
    duration_s: float = 20.0,
    disk: SharpDisk | None = None,
    cloud: DotCloud | None = None,
) -> DiskTrials | CloudTrials:
    """The visual feedback of a batch of trials: ``"sharp"`` (disk) or ``"noisy"`` (cloud).

    Parameters
    ----------
    kind : {"sharp", "noisy"}
    rng : numpy.random.Generator or sequence of them
        See :meth:`DotCloud.draw`.
    n_trials : int
        Number of trials when one generator is given.
    duration_s : float
        Trial length, s.
    disk, cloud : SharpDisk, DotCloud, optional
        The feedback's parameters (paper defaults).

    Returns
    -------
    DiskTrials or CloudTrials
    """
    if kind == "sharp":
        return (SharpDisk() if disk is None else disk).draw(rng, n_trials)
    if kind == "noisy":
        return (DotCloud() if cloud is None else cloud).draw(rng, n_trials, duration_s=duration_s)
    raise InputError(f"visual feedback must be 'sharp' or 'noisy', got {kind!r}")


def _generators(
    rng: np.random.Generator | Sequence[np.random.Generator], n_trials: int
) -> np.random.Generator | list[np.random.Generator]:
    if isinstance(rng, np.random.Generator):
        if isinstance(n_trials, bool) or not isinstance(n_trials, int | np.integer) or n_trials < 0:
            raise InputError(f"n_trials must be an integer >= 0, got {n_trials!r}")
        return rng
    gens = list(rng)
    if not all(isinstance(g, np.random.Generator) for g in gens):
        raise InputError("rng must be a numpy Generator or a sequence of them (one per trial)")
    return gens
