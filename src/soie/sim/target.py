"""The multisine target of the tracking experiments (eq. b_traj).

``q*(t) = A sin(alpha t*) sin(beta t*)`` with ``t* = t + t0`` and ``t0`` a zero of ``q*``
in ``[0, t0_max]`` drawn at random for each trial, so that every trial starts with the
target at 0 but at a different phase of the (non-periodic) multisine. Position, velocity
and acceleration are analytic; all functions broadcast over time and over trials.

Presets: :data:`ROBOT_ROBOT_TARGET` (alpha 2.031, beta 1.093 rad/s, 10 s trials) and
:data:`HUMAN_ROBOT_TARGET` (alpha 3.04, beta 2.51 rad/s, 20 s trials), amplitude 18.5 deg.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie._validate import check_fields, positive
from soie.model import DEG_PER_RAD

__all__ = [
    "HUMAN_ROBOT_TARGET",
    "ROBOT_ROBOT_TARGET",
    "MultisineTarget",
    "TargetSpec",
    "target_zeros",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TargetSpec:
    """Parameters of the multisine target of one experiment.

    Attributes
    ----------
    amplitude_deg : float
        A, deg. Paper: 18.5.
    alpha_rad_s, beta_rad_s : float
        The two angular frequencies, rad/s.
    duration_s : float
        Trial length T, s.
    t0_max_s : float
        Start phases t0 are zeros of q* in [0, t0_max_s], s. Paper: 10.
    """

    amplitude_deg: float = 18.5
    alpha_rad_s: float = 2.031
    beta_rad_s: float = 1.093
    duration_s: float = 10.0
    t0_max_s: float = 10.0

    def __post_init__(self) -> None:
        check_fields(self, default=positive)

    def zeros(self) -> FloatArray:
        """The candidate start phases t0 (s): zeros of q* in [0, t0_max_s], increasing."""
        return target_zeros(self.alpha_rad_s, self.beta_rad_s, self.t0_max_s)

    def draw(self, rng: np.random.Generator, size: int | None = None) -> MultisineTarget:
        """A target with t0 drawn uniformly among :meth:`zeros` by ``rng``.

        Parameters
        ----------
        rng : numpy.random.Generator
            Source of the draw (one integer per trial).
        size : int, optional
            Number of trials; None gives a scalar t0.

        Returns
        -------
        MultisineTarget
            ``t0_s`` of shape ``(size,)``, or () when ``size`` is None.
        """
        z = self.zeros()
        idx = rng.integers(0, z.size, size=size)
        return MultisineTarget(self, np.asarray(z[idx], dtype=float))

    def at(self, t0_s: ArrayLike) -> MultisineTarget:
        """A target with given start phase(s) t0 (any value, not only a zero).

        Parameters
        ----------
        t0_s : array_like, shape () or (n_trials,)
            Start phase of each trial, s; finite.

        Returns
        -------
        MultisineTarget
        """
        t0 = np.asarray(t0_s, dtype=float)
        if not np.all(np.isfinite(t0)):
            raise InputError("target start phase t0 must be finite")
        return MultisineTarget(self, t0)


#: Robot-robot experiment: alpha 2.031 rad/s, beta 1.093 rad/s, 10 s.
ROBOT_ROBOT_TARGET = TargetSpec(alpha_rad_s=2.031, beta_rad_s=1.093, duration_s=10.0)
#: Human-robot experiment: alpha 3.04 rad/s, beta 2.51 rad/s, 20 s.
HUMAN_ROBOT_TARGET = TargetSpec(alpha_rad_s=3.04, beta_rad_s=2.51, duration_s=20.0)


def target_zeros(alpha_rad_s: float, beta_rad_s: float, t_max_s: float) -> FloatArray:
    """Zeros of ``sin(alpha t) sin(beta t)`` in ``[0, t_max_s]``.

    They are ``k pi / alpha`` and ``k pi / beta`` for integers k >= 0; a zero shared by both
    factors (t = 0 always) is listed once.

    Parameters
    ----------
    alpha_rad_s, beta_rad_s : float
        The two angular frequencies, rad/s (> 0).
    t_max_s : float
        End of the interval, s (>= 0).

    Returns
    -------
    ndarray, shape (n_zeros,)
        Increasing times, s.
    """
    if not (alpha_rad_s > 0 and beta_rad_s > 0 and t_max_s >= 0):
        raise InputError("target frequencies must be > 0 and t_max >= 0")
    za = np.arange(0, math.floor(t_max_s * alpha_rad_s / math.pi) + 1) * (math.pi / alpha_rad_s)
    zb = np.arange(0, math.floor(t_max_s * beta_rad_s / math.pi) + 1) * (math.pi / beta_rad_s)
    z = np.sort(np.concatenate([za, zb]))
    keep = np.concatenate([[True], np.diff(z) > 1e-9])
    return np.asarray(z[keep], dtype=float)


@dataclass(frozen=True, eq=False)
class MultisineTarget:
    """A target of :class:`TargetSpec` with its start phase(s) fixed.

    Attributes
    ----------
    spec : TargetSpec
        Amplitude, frequencies and trial length.
    t0_s : ndarray, shape () or (n_trials,)
        Start phase of each trial, s.
    """

    spec: TargetSpec
    t0_s: FloatArray

    def _phase(self, t_s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        t = np.asarray(t_s, dtype=float)
        t0 = np.asarray(self.t0_s, dtype=float)
        ts = t + t0 if (t.ndim == 0 or t0.ndim == 0) else t[..., None] + t0
        return ts, self.spec.alpha_rad_s * ts, self.spec.beta_rad_s * ts

    def _amp_rad(self) -> float:
        return self.spec.amplitude_deg / DEG_PER_RAD

    def position_rad(self, t_s: ArrayLike) -> FloatArray:
        """q*(t), rad.

        Parameters
        ----------
        t_s : array_like, shape (n_t,) or scalar
            Trial time t (not t*), s.

        Returns
        -------
        ndarray, shape (n_t, n_trials) (or (n_t,) / (n_trials,) / () when either is scalar)
        """
        _, a, b = self._phase(t_s)
        return self._amp_rad() * np.sin(a) * np.sin(b)

    def velocity_rad_s(self, t_s: ArrayLike) -> FloatArray:
        """dq*/dt, rad/s.

        Parameters
        ----------
        t_s : array_like, shape (n_t,) or scalar
            Trial time t (not t*), s.

        Returns
        -------
        ndarray
            Shape as :meth:`position_rad`.
        """
        _, a, b = self._phase(t_s)
        al, be = self.spec.alpha_rad_s, self.spec.beta_rad_s
        return self._amp_rad() * (al * np.cos(a) * np.sin(b) + be * np.sin(a) * np.cos(b))

    def acceleration_rad_s2(self, t_s: ArrayLike) -> FloatArray:
        """d^2q*/dt^2, rad/s^2.

        Parameters
        ----------
        t_s : array_like, shape (n_t,) or scalar
            Trial time t (not t*), s.

        Returns
        -------
        ndarray
            Shape as :meth:`position_rad`.
        """
        _, a, b = self._phase(t_s)
        al, be = self.spec.alpha_rad_s, self.spec.beta_rad_s
        return self._amp_rad() * (
            -(al * al + be * be) * np.sin(a) * np.sin(b) + 2.0 * al * be * np.cos(a) * np.cos(b)
        )

    def position_deg(self, t_s: ArrayLike) -> FloatArray:
        """q*(t), deg.

        Parameters
        ----------
        t_s : array_like, shape (n_t,) or scalar
            Trial time t (not t*), s.

        Returns
        -------
        ndarray
            Shape as :meth:`position_rad`.
        """
        return self.position_rad(t_s) * DEG_PER_RAD

    def kinematics(self, t_s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Position (rad), velocity (rad/s) and acceleration (rad/s^2) at once.

        Shares the sines and cosines between the three.

        Parameters
        ----------
        t_s : array_like, shape (n_t,) or scalar
            Trial time t (not t*), s.

        Returns
        -------
        position, velocity, acceleration : ndarray
            q* (rad), dq*/dt (rad/s), d^2q*/dt^2 (rad/s^2); each shaped as
            :meth:`position_rad`.
        """
        t = np.asarray(t_s, dtype=float)
        t0 = np.asarray(self.t0_s, dtype=float)
        if t.ndim == 1 and t0.ndim == 1 and t0.size > 0:
            # Trials share start phases (the target's zeros, by trial after trial): each
            # start phase's columns once, cached; elementwise, so the same numbers as the
            # whole batch's (C-ordered like it).
            key = (t.size, float(t[0]), float(t[-1]), hash(t.tobytes()))
            cols = [_column_kinematics(self.spec, float(x), key, t) for x in t0]
            out = []
            for k in range(3):
                m = np.empty((t.size, t0.size))
                for j, c in enumerate(cols):
                    m[:, j] = c[k]
                out.append(m)
            return out[0], out[1], out[2]
        return _kinematics(self.spec, self._phase(t_s))


def _kinematics(
    spec: TargetSpec, phase: tuple[FloatArray, FloatArray, FloatArray]
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Position, velocity and acceleration from the phases of :meth:`MultisineTarget._phase`."""
    _, a, b = phase
    al, be = spec.alpha_rad_s, spec.beta_rad_s
    amp = spec.amplitude_deg / DEG_PER_RAD
    sa, ca, sb, cb = np.sin(a), np.cos(a), np.sin(b), np.cos(b)
    pos = amp * sa * sb
    vel = amp * (al * ca * sb + be * sa * cb)
    acc = amp * (-(al * al + be * be) * sa * sb + 2.0 * al * be * ca * cb)
    return pos, vel, acc


#: Columns computed by :meth:`MultisineTarget.kinematics`, oldest first, at most
#: :data:`_CACHE_BYTES` of them.
_COLUMNS: collections.OrderedDict[tuple[object, ...], tuple[FloatArray, FloatArray, FloatArray]]
_COLUMNS = collections.OrderedDict()
_CACHE_BYTES = 128 * 2**20
_cached_bytes = [0]


def _column_kinematics(
    spec: TargetSpec, t0: float, key: tuple[int, float, float, int], t: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`_kinematics` of one start phase over the times ``t`` (identified by ``key``)."""
    k = (spec, t0, key)
    hit = _COLUMNS.get(k)
    if hit is not None:
        _COLUMNS.move_to_end(k)
        return hit
    ts = t + t0
    out = _kinematics(spec, (ts, spec.alpha_rad_s * ts, spec.beta_rad_s * ts))
    for x in out:
        x.setflags(write=False)
    _COLUMNS[k] = out
    _cached_bytes[0] += 3 * t.nbytes
    while _cached_bytes[0] > _CACHE_BYTES and len(_COLUMNS) > 1:
        _, old = _COLUMNS.popitem(last=False)
        _cached_bytes[0] -= sum(x.nbytes for x in old)
    return out
