"""Verdicts, and the rules that turn a measured gap and its uncertainty into one.

The measured values a criterion of :mod:`soie.criteria` reads are a flat dict keyed by
dotted names. A value is a float, or a 1-D array of the value in each unit of the
experiment (its mean is the value; two arrays of one length are paired by index). Beside a
key ``k`` the dict may carry ``k:se`` (or ``k_se``), ``k:dirs``, ``k:resolution``,
``k:floor`` and the flags ``k:degenerate`` / ``k:at_bound``; their meaning is in
:mod:`soie.criteria`. This module reads them (:func:`value_of`, :func:`standard_error`,
:func:`paired_gap`, :func:`resolution`, :func:`flag_reason`), judges one gap
(:func:`gap_verdict`: held beyond 2 SE and beyond the resolution, failed beyond them the
other way, unresolved otherwise) and combines several (:func:`combine`). It imports
nothing of soie.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

__all__ = [
    "FLAGS",
    "N_SE",
    "VERDICTS",
    "Verdict",
    "VerdictName",
    "combine",
    "extra",
    "flag_reason",
    "gap_verdict",
    "moves_of",
    "paired_gap",
    "resolution",
    "standard_error",
    "units_of",
    "value_of",
]

#: The six verdicts, in the order the tables count them.
VERDICTS: tuple[str, ...] = (
    "held",
    "failed",
    "unresolved",
    "by_design",
    "not_testable",
    "not_modelled",
)
VerdictName = Literal["held", "failed", "unresolved", "by_design", "not_testable", "not_modelled"]
#: The flags a value may carry (``key:flag``), with the reason each gives.
FLAGS: dict[str, str] = {
    "degenerate": "the modelled partner is degenerate (its lambda at a bound, or an undamped pair)",
    "at_bound": "the value is at a bound of the search",
}
#: How many standard errors a gap must clear.
N_SE = 2.0

Measured = Mapping[str, Any]


def _lookup(measured: Measured, key: str) -> Any:
    if key not in measured:
        raise KeyError(f"no measured value {key!r}")
    return measured[key]


def value_of(measured: Measured, key: str) -> float:
    """The measured value under ``key``: a float, or the mean of its units (NaN for None).

    Parameters
    ----------
    measured : mapping
        Flat measured values by dotted key.
    key : str
        The key.

    Returns
    -------
    float

    Raises
    ------
    KeyError
        If ``key`` is not in ``measured``.
    """
    v = _lookup(measured, key)
    if v is None:
        return math.nan
    if isinstance(v, np.ndarray | list | tuple):
        a = np.asarray(v, dtype=float)
        return float(a.mean()) if a.size else math.nan
    return float(v)


def units_of(measured: Measured, key: str) -> np.ndarray | None:
    """The value under ``key`` as an array over its units, or None when it has none.

    Parameters
    ----------
    measured : mapping
        Flat measured values.
    key : str
        The key.

    Returns
    -------
    ndarray or None
        Shape (n,), in the value's unit.
    """
    v = measured.get(key)
    if isinstance(v, np.ndarray | list | tuple):
        return np.asarray(v, dtype=float)
    return None


def extra(measured: Measured, key: str, what: str, default: float = math.nan) -> float:
    """The number stored beside ``key`` as ``key:what`` (or ``key_what``).

    Parameters
    ----------
    measured : mapping
        Flat measured values.
    key : str
        The key.
    what : str
        ``"se"``, ``"resolution"``, ``"floor"``.
    default : float
        When there is none, in the value's unit (a p value for ``"floor"``).

    Returns
    -------
    float
        In the value's unit (a p value for ``"floor"``).
    """
    for k in (f"{key}:{what}", f"{key}_{what}"):
        v = measured.get(k)
        if v is not None and not isinstance(v, np.ndarray | list | tuple):
            return float(v)
    return default


def _se_units(a: np.ndarray) -> float:
    return float(a.std(ddof=1) / math.sqrt(a.size)) if a.size >= 2 else math.nan


def standard_error(measured: Measured, key: str) -> float:
    """The SE of a measured value: over its units, else ``key:se`` (``key_se``), else NaN.

    Parameters
    ----------
    measured : mapping
        Flat measured values.
    key : str
        The key.

    Returns
    -------
    float
        In the unit of the value.
    """
    a = units_of(measured, key)
    if a is not None:
        return _se_units(a)
    d = moves_of(measured, key)
    return float(np.sqrt(np.sum(d * d))) if d is not None else extra(measured, key, "se")


def moves_of(measured: Measured, key: str) -> np.ndarray | None:
    """The moves ``key:dirs`` of a deterministic output, one per fitted input moved.

    Parameters
    ----------
    measured : mapping
        Flat measured values.
    key : str
        The key.

    Returns
    -------
    ndarray or None
        Shape (inputs,), in the value's unit; None when it has none.
    """
    v = measured.get(f"{key}:dirs")
    return None if v is None else np.asarray(v, dtype=float)


def resolution(measured: Measured, keys: Sequence[str]) -> float:
    """The largest resolution (``key:resolution``) of the keys, 0 when none is given.

    Parameters
    ----------
    measured : mapping
        Flat measured values.
    keys : sequence of str
        The keys a gap reads.

    Returns
    -------
    float
        In the keys' unit.
    """
    return max(extra(measured, k, "resolution", 0.0) for k in keys)


def flag_reason(measured: Measured, keys: Sequence[str]) -> str:
    """The reason of the first flag (:data:`FLAGS`) set on any of the keys.

    Parameters
    ----------
    measured : mapping
        Flat measured values.
    keys : sequence of str
        The keys a criterion reads.

    Returns
    -------
    str
        "" when none is set.
    """
    for k in keys:
        for name, reason in FLAGS.items():
            v = measured.get(f"{k}:{name}")
            if v is not None and float(v) != 0.0:
                return reason
    return ""


def paired_gap(
    measured: Measured, a: str, b: str, sign: float, magnitude: bool
) -> tuple[float, float]:
    """``sign * (a - b)`` (of magnitudes when asked) and its SE, paired where it can be.

    Paired over the units when both have units of one length; over the fitted inputs when
    both have moves of one length; else the SEs are combined as independent.

    Parameters
    ----------
    measured : mapping
        Flat measured values.
    a, b : str
        The keys.
    sign : float
        +1 or -1 (dimensionless): the claim's direction.
    magnitude : bool
        Compare ``|a|`` and ``|b|``.

    Returns
    -------
    (float, float)
        The gap and its SE, in the keys' unit.
    """
    va, vb = value_of(measured, a), value_of(measured, b)
    sa = math.copysign(1.0, va) if magnitude and math.isfinite(va) else 1.0
    sb = math.copysign(1.0, vb) if magnitude and math.isfinite(vb) else 1.0
    gap = sign * (sa * va - sb * vb)
    ua, ub = units_of(measured, a), units_of(measured, b)
    if ua is not None and ub is not None and ua.size == ub.size:
        return gap, _se_units(sign * (sa * ua - sb * ub))
    da, db = moves_of(measured, a), moves_of(measured, b)
    if da is not None and db is not None and da.size == db.size:
        return gap, float(np.sqrt(np.sum((sa * da - sb * db) ** 2)))
    ea, eb = standard_error(measured, a), standard_error(measured, b)
    return gap, math.hypot(ea, eb)


@dataclass(frozen=True)
class Verdict:
    """What a criterion gives on one dict of measured values.

    Attributes
    ----------
    holds : bool or None
        True for ``held``, False for ``failed``, None for every other verdict.
    measured : float
        The number the verdict rests on, in the unit of the measured keys: the value
        (:class:`~soie.criteria.Sign`, :class:`~soie.criteria.Within`), the smallest gap in
        the stated order (:class:`~soie.criteria.Order`, :class:`~soie.criteria.Least`), or
        the p value nearest the bound (:class:`~soie.criteria.PBound`).
    text : str
        The measured values as the matrix and the tables print them.
    verdict : str
        One of :data:`VERDICTS`.
    contrast : float
        The measurement in the claim's own direction (positive supports it), in the unit
        of the keys: the signed value, the smallest gap, ``tolerance - |v - x|``, or
        ``bound - p`` (``p - bound`` for "similar").
    contrast_se : float
        Its standard error, in the same unit (NaN where there is none, as for p values).
    note : str
        Why a verdict is ``unresolved`` or ``not_testable`` ("" otherwise).
    """

    holds: bool | None
    measured: float
    text: str
    verdict: str = ""
    contrast: float = math.nan
    contrast_se: float = math.nan
    note: str = ""

    def __post_init__(self) -> None:
        if not self.verdict:
            word = "unresolved" if self.holds is None else "held" if self.holds else "failed"
            object.__setattr__(self, "verdict", word)
        if self.verdict not in VERDICTS:
            raise ValueError(f"unknown verdict {self.verdict!r}")
        holds = {"held": True, "failed": False}.get(self.verdict)
        object.__setattr__(self, "holds", holds)


def gap_verdict(gap: float, se: float, resolution: float = 0.0) -> tuple[str, str]:
    """The verdict of one gap in the claim's direction, and why when unresolved.

    Held when ``gap > max(2 se, resolution)``, failed when ``gap < -max(2 se,
    resolution)``; unresolved when the gap is under its resolution (whatever its SE), when
    either is NaN, or when it lies within 2 SE of 0.

    Parameters
    ----------
    gap : float
        The contrast (positive supports the claim), in the unit of the measured keys.
    se : float
        Its standard error, same unit.
    resolution : float
        The smallest gap counted, same unit (0: any).

    Returns
    -------
    (str, str)
        ``("held" | "failed" | "unresolved", note)``.
    """
    if not math.isfinite(gap):
        return "unresolved", "no finite value"
    if resolution > 0 and abs(gap) < resolution:
        return "unresolved", f"gap {gap:.3g} under the resolution {resolution:.3g}"
    if not math.isfinite(se):
        return "unresolved", "no standard error"
    if gap > N_SE * se:
        return "held", ""
    if gap < -N_SE * se:
        return "failed", ""
    return "unresolved", f"gap {gap:.3g} within 2 SE ({N_SE * se:.3g})"


def combine(outcomes: Sequence[tuple[str, str]]) -> tuple[str, str]:
    """Several gaps' verdicts as one: all held, held; any failed, failed; else unresolved.

    Parameters
    ----------
    outcomes : sequence of (str, str)
        ``(verdict, note)`` of each gap (:func:`gap_verdict`).

    Returns
    -------
    (str, str)
        The verdict, and the first unresolved gap's note.
    """
    if outcomes and all(v == "held" for v, _ in outcomes):
        return "held", ""
    if any(v == "failed" for v, _ in outcomes):
        return "failed", ""
    return "unresolved", next((n for v, n in outcomes if v == "unresolved"), "")
