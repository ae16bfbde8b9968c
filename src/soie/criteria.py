"""The criteria of the paper's claims, as data, with the rules that resolve them.

A criterion reads numbers from a **flat dict of measured values** keyed by dotted names
(``"robot_robot.effort_rms_Nm.low"``). A value is a float, or a 1-D array of the value in
each **unit** of the experiment (the 64 robot-robot conditions, the participants, the
pairs): the value is then the mean, and two arrays of one length are paired by index.
Beside a key ``k`` the dict may carry:

- ``k:se`` (or ``k_se``): the standard error of ``k``, in its unit (a deterministic output's
  uncertainty from its fitted inputs; an experiment's SE where no units are given);
- ``k:dirs``: for a deterministic output, its change (half the central difference) when
  each fitted input is moved by its spread, one entry per input: its SE is their norm, and
  two outputs moved by the same inputs are paired (the SE of a gap is the norm of the
  differences);
- ``k:resolution``: the smallest gap the measure resolves, in its unit (one sample of a
  delay; the solver's tolerance of a deterministic output); a gap below it is not counted;
- ``k:floor``: the smallest p value the design can give (``PBound`` only);
- ``k:degenerate``, ``k:at_bound`` (non-zero when set): the value rests on a degenerate
  modelled partner, or sits on a search bound.

Each criterion gives a :class:`Verdict`: one of :data:`VERDICTS` with its **contrast** (the
value in the claim's own direction: positive supports the claim) and the contrast's SE.
The rules (``docs/claims.md``):

=========  ==================================  ==================================
criterion  held                                failed
=========  ==================================  ==================================
Sign       contrast > 2 SE                     contrast < -2 SE
Order      every adjacent gap > its own 2 SE   any gap < -2 its SE
Least      every gap to the least > its 2 SE   any gap < -2 its SE
Within     ``|v - x| + 2 SE <= tolerance``     ``|v - x| - 2 SE > tolerance``
PBound     every p beyond the bound            otherwise
=========  ==================================  ==================================

and otherwise ``unresolved``. A gap smaller than its resolution is ``unresolved`` whatever
its SE (a value under its resolution too, for ``Within``), as is a value without an SE, a
NaN, a flagged value. A ``PBound`` whose design cannot reach the bound (``k:floor`` at or
above it) is ``not_testable``; a "similar" one (``below=False``) is ``unresolved`` unless
it states an equivalence ``margin`` on the paired differences it names (``effects``).

This module imports nothing of soie.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

__all__ = [
    "FLAGS",
    "VERDICTS",
    "Criterion",
    "Least",
    "Order",
    "PBound",
    "Sign",
    "Verdict",
    "VerdictName",
    "Within",
    "gap_verdict",
    "standard_error",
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


def _units(measured: Measured, key: str) -> np.ndarray | None:
    v = measured.get(key)
    if isinstance(v, np.ndarray | list | tuple):
        return np.asarray(v, dtype=float)
    return None


def _extra(measured: Measured, key: str, what: str, default: float = math.nan) -> float:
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
    a = _units(measured, key)
    if a is not None:
        return _se_units(a)
    d = _dirs(measured, key)
    return float(np.sqrt(np.sum(d * d))) if d is not None else _extra(measured, key, "se")


def _dirs(measured: Measured, key: str) -> np.ndarray | None:
    v = measured.get(f"{key}:dirs")
    return None if v is None else np.asarray(v, dtype=float)


def _resolution(measured: Measured, *keys: str) -> float:
    return max(_extra(measured, k, "resolution", 0.0) for k in keys)


def _flag(measured: Measured, keys: Sequence[str]) -> str:
    """The reason of the first flag set on any key ("" when none)."""
    for k in keys:
        for name, reason in FLAGS.items():
            v = measured.get(f"{k}:{name}")
            if v is not None and float(v) != 0.0:
                return reason
    return ""


def _gap(measured: Measured, a: str, b: str, sign: float, magnitude: bool) -> tuple[float, float]:
    """``sign * (a - b)`` (of magnitudes when asked) and its SE, paired when both have units."""
    va, vb = value_of(measured, a), value_of(measured, b)
    sa = math.copysign(1.0, va) if magnitude and math.isfinite(va) else 1.0
    sb = math.copysign(1.0, vb) if magnitude and math.isfinite(vb) else 1.0
    gap = sign * (sa * va - sb * vb)
    ua, ub = _units(measured, a), _units(measured, b)
    if ua is not None and ub is not None and ua.size == ub.size:
        return gap, _se_units(sign * (sa * ua - sb * ub))
    da, db = _dirs(measured, a), _dirs(measured, b)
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
        (:class:`Sign`, :class:`Within`), the smallest gap in the stated order
        (:class:`Order`, :class:`Least`), or the p value nearest the bound (:class:`PBound`).
    text : str
        The measured values as the matrix and the tables print them.
    verdict : str
        One of :data:`VERDICTS`.
    contrast : float
        The measurement in the claim's own direction (positive supports it), in the unit
        of the keys: the signed value, the smallest gap, ``tolerance - |v - x|``, or
        ``bound - p`` (``p - bound`` for "similar").
    contrast_se : float
        Its standard error (NaN where there is none, as for p values).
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
        The contrast (positive supports the claim).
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


def _combine(outcomes: Sequence[tuple[str, str]]) -> tuple[str, str]:
    """All held: held; any failed: failed; else unresolved with the first reason."""
    if outcomes and all(v == "held" for v, _ in outcomes):
        return "held", ""
    if any(v == "failed" for v, _ in outcomes):
        return "failed", ""
    return "unresolved", next((n for v, n in outcomes if v == "unresolved"), "")


def _fmt(x: float) -> str:
    """Four significant digits (``nan`` as is)."""
    return "nan" if not math.isfinite(x) else f"{x:.4g}"


def _label(key: str) -> str:
    """The last part of a dotted key (``"robot_robot.snr_db.soie"`` -> ``"soie"``)."""
    return key.rsplit(".", 1)[-1]


def _gaps_verdict(
    measured: Measured, pairs: Sequence[tuple[str, str]], sign: float, magnitude: bool
) -> tuple[str, str, float, float]:
    """The verdict of a set of gaps ``sign * (a - b)``: each must clear its own 2 SE."""
    gaps = [_gap(measured, a, b, sign, magnitude) for a, b in pairs]
    outs = [
        gap_verdict(g, s, _resolution(measured, a, b))
        for (g, s), (a, b) in zip(gaps, pairs, strict=True)
    ]
    word, note = _combine(outs)
    finite = [(g, s) for g, s in gaps if math.isfinite(g)]
    if len(finite) < len(gaps):
        return word, note, math.nan, math.nan
    g, s = min(finite, key=lambda x: x[0])
    return word, note, g, s


def _flagged(measured: Measured, keys: Sequence[str], word: str, note: str) -> tuple[str, str]:
    reason = _flag(measured, keys)
    return ("unresolved", reason) if reason else (word, note)


@dataclass(frozen=True)
class Sign:
    """A measured value is positive (``positive=True``) or negative.

    Attributes
    ----------
    key : str
        The measured key.
    positive : bool
        The sign the claim states.
    """

    key: str
    positive: bool = True

    kind = "sign"

    def reads(self) -> tuple[str, ...]:
        """The measured keys it reads."""
        return (self.key,)

    def describe(self) -> str:
        """The criterion in one line (``"robot_robot.x > 0"``)."""
        return f"{self.key} {'>' if self.positive else '<'} 0"

    def judge(self, measured: Measured) -> Verdict:
        """The verdict on ``measured``: the signed value against 2 SE (see the module).

        Parameters
        ----------
        measured : mapping
            Flat measured values by dotted key.

        Returns
        -------
        Verdict
        """
        v = value_of(measured, self.key)
        c = v if self.positive else -v
        s = standard_error(measured, self.key)
        word, note = gap_verdict(c, s, _resolution(measured, self.key))
        word, note = _flagged(measured, self.reads(), word, note)
        return Verdict(None, v, _fmt(v), word, c, s, note)


@dataclass(frozen=True)
class Order:
    """Measured values in a strict order: ``keys[0] > keys[1] > ...`` (or ``<``).

    Attributes
    ----------
    keys : tuple of str
        The measured keys, in the order the claim states (two or more).
    descending : bool
        ``>`` between neighbours (True) or ``<``.
    magnitude : bool
        Compare absolute values (an effect size regardless of its sign).
    labels : tuple of str, optional
        Names of the keys in the text (default: the last part of each key).
    """

    keys: tuple[str, ...]
    descending: bool = True
    magnitude: bool = False
    labels: tuple[str, ...] = ()

    kind = "ordering"

    def __post_init__(self) -> None:
        if len(self.keys) < 2:
            raise ValueError("an Order needs two keys or more")
        if self.labels and len(self.labels) != len(self.keys):
            raise ValueError("an Order needs one label per key")

    def reads(self) -> tuple[str, ...]:
        """The measured keys it reads."""
        return self.keys

    def _names(self) -> tuple[str, ...]:
        return self.labels or tuple(_label(k) for k in self.keys)

    def describe(self) -> str:
        """The criterion in one line (``"|own| > |partner|"``)."""
        rel = " > " if self.descending else " < "
        wrap = (lambda s: f"|{s}|") if self.magnitude else (lambda s: s)
        return rel.join(wrap(k) for k in self.keys)

    def judge(self, measured: Measured) -> Verdict:
        """The verdict on ``measured``: each adjacent paired gap against its own 2 SE.

        Parameters
        ----------
        measured : mapping
            Flat measured values by dotted key.

        Returns
        -------
        Verdict
            Its number and contrast are the smallest gap in the stated order.
        """
        vals = [value_of(measured, k) for k in self.keys]
        if self.magnitude:
            vals = [abs(v) for v in vals]
        sign = 1.0 if self.descending else -1.0
        pairs = list(itertools.pairwise(self.keys))
        word, note, gap, se = _gaps_verdict(measured, pairs, sign, self.magnitude)
        word, note = _flagged(measured, self.keys, word, note)
        bars = "|" if self.magnitude else ""
        parts = [f"{bars}{n}{bars} {_fmt(v)}" for n, v in zip(self._names(), vals, strict=True)]
        text = parts[0]
        for (a, b), p in zip(itertools.pairwise(vals), parts[1:], strict=True):
            rel = ">" if a > b else "<" if a < b else "=" if a == b else "?"
            text += f" {rel} {p}"
        return Verdict(None, gap, text, word, gap, se, note)


@dataclass(frozen=True)
class Least:
    """One measured value below every other one (``key < min(others)``).

    Attributes
    ----------
    key : str
        The value stated to be lowest.
    others : tuple of str
        The values it must be below.
    """

    key: str
    others: tuple[str, ...]

    kind = "lowest"

    def reads(self) -> tuple[str, ...]:
        """The measured keys it reads."""
        return (self.key, *self.others)

    def describe(self) -> str:
        """The criterion in one line (``"a < min(b, c)"``)."""
        return f"{self.key} < min({', '.join(self.others)})"

    def judge(self, measured: Measured) -> Verdict:
        """The verdict on ``measured``: each paired gap ``other - key`` against its 2 SE.

        Parameters
        ----------
        measured : mapping
            Flat measured values by dotted key.

        Returns
        -------
        Verdict
            Its number and contrast are the smallest gap, ``min(others) - key``.
        """
        v = value_of(measured, self.key)
        o = [value_of(measured, k) for k in self.others]
        pairs = [(k, self.key) for k in self.others]
        word, note, gap, se = _gaps_verdict(measured, pairs, 1.0, False)
        word, note = _flagged(measured, self.reads(), word, note)
        text = f"{_label(self.key)} {_fmt(v)}; " + ", ".join(
            f"{_label(k)} {_fmt(x)}" for k, x in zip(self.others, o, strict=True)
        )
        return Verdict(None, gap, text, word, gap, se, note)


@dataclass(frozen=True)
class Within:
    """A measured value equal to a printed number within a tolerance (an equivalence test).

    Attributes
    ----------
    key : str
        The measured key.
    value : float
        The paper's number.
    tolerance : float
        The largest accepted ``|measured - value|``, in the same unit; by default half a
        unit of the last digit the paper prints (:meth:`printed`).
    """

    key: str
    value: float
    tolerance: float

    kind = "value"

    @classmethod
    def printed(cls, key: str, text: str) -> Within:
        """The criterion for a number as printed: its value, and half its last digit.

        ``Within.printed(k, "11.20")`` is ``Within(k, 11.2, 0.005)``.

        Parameters
        ----------
        key : str
            The measured key.
        text : str
            The number as the paper prints it (``"-2.76"``, ``"0.958"``, ``"12"``).

        Returns
        -------
        Within
        """
        decimals = len(text.split(".", 1)[1]) if "." in text else 0
        return cls(key, float(text), 0.5 * 10.0**-decimals)

    def reads(self) -> tuple[str, ...]:
        """The measured keys it reads."""
        return (self.key,)

    def describe(self) -> str:
        """The criterion in one line (``"k = 40.93 +- 0.005"``)."""
        return f"{self.key} = {self.value:g} +- {self.tolerance:g}"

    def judge(self, measured: Measured) -> Verdict:
        """The verdict on ``measured``: held when ``|v - x| + 2 SE <= tolerance``.

        Failed when ``|v - x| - 2 SE > tolerance``; unresolved between, when the value is
        under its resolution (a measure finer than its sampling), or without an SE.

        Parameters
        ----------
        measured : mapping
            Flat measured values by dotted key.

        Returns
        -------
        Verdict
            Its number is the measured value; its contrast ``tolerance - |v - x|``.
        """
        v = value_of(measured, self.key)
        s = standard_error(measured, self.key)
        res = _resolution(measured, self.key)
        d = abs(v - self.value)
        c = self.tolerance - d
        if not math.isfinite(v):
            word, note = "unresolved", "no finite value"
        elif res > 0 and abs(v) < res:
            word, note = "unresolved", f"value {v:.3g} under the resolution {res:.3g}"
        elif not math.isfinite(s):
            word, note = "unresolved", "no standard error"
        elif d + N_SE * s <= self.tolerance:
            word, note = "held", ""
        elif d - N_SE * s > self.tolerance:
            word, note = "failed", ""
        else:
            word, note = "unresolved", f"|v - x| {d:.3g} +- 2 SE straddles {self.tolerance:g}"
        word, note = _flagged(measured, self.reads(), word, note)
        return Verdict(None, v, _fmt(v), word, c, s, note)


@dataclass(frozen=True)
class PBound:
    """Every p value below a bound (``below=True``: significant) or above it (similar).

    Attributes
    ----------
    keys : tuple of str
        The measured p values.
    bound : float
        The paper's bound (0.001, 0.05).
    below : bool
        ``p < bound`` for every key (True) or ``p > bound``.
    margin : float
        For a "similar" claim: the equivalence margin on each paired difference of
        ``effects``, in their unit (NaN: none stated, and the claim is ``unresolved``).
    effects : tuple of str
        The paired differences the equivalence test reads (with ``margin``).
    """

    keys: tuple[str, ...]
    bound: float
    below: bool = True
    margin: float = math.nan
    effects: tuple[str, ...] = ()

    kind = "p-bound"

    def reads(self) -> tuple[str, ...]:
        """The measured keys it reads."""
        return self.keys + self.effects

    def describe(self) -> str:
        """The criterion in one line (``"p(a), p(b) < 0.05"``)."""
        return f"{', '.join(self.keys)} {'<' if self.below else '>'} {self.bound:g}"

    def floor(self, measured: Measured) -> float:
        """The largest design floor of p among the keys (``key:floor``; 0 when none given).

        Parameters
        ----------
        measured : mapping
            Flat measured values.

        Returns
        -------
        float
        """
        return max(_extra(measured, k, "floor", 0.0) for k in self.keys)

    def judge(self, measured: Measured) -> Verdict:
        """The verdict on ``measured`` (p as it is; see the module for the floor and margin).

        Parameters
        ----------
        measured : mapping
            Flat measured values by dotted key.

        Returns
        -------
        Verdict
            Its number is the p value nearest the bound; its contrast ``bound - p``
            (``p - bound`` for "similar"), no SE.
        """
        ps = [value_of(measured, k) for k in self.keys]
        text = ", ".join(f"p {_fmt(p)}" for p in ps)
        if not all(math.isfinite(p) for p in ps):
            return Verdict(None, math.nan, text, "unresolved", note="no finite p")
        worst = max(ps) if self.below else min(ps)
        c = self.bound - worst if self.below else worst - self.bound
        if self.below:
            fl = self.floor(measured)
            if fl >= self.bound:
                note = f"the design's smallest p is {fl:.3g}, not below {self.bound:g}"
                return Verdict(None, worst, text, "not_testable", c, math.nan, note)
            word = "held" if worst < self.bound else "failed"
            return Verdict(None, worst, text, word, c, math.nan, "")
        if not math.isfinite(self.margin) or not self.effects:
            note = "p above a bound shows no difference, not similarity: no margin stated"
            return Verdict(None, worst, text, "unresolved", c, math.nan, note)
        outs = []
        for k in self.effects:
            d, s = abs(value_of(measured, k)), standard_error(measured, k)
            if not (math.isfinite(d) and math.isfinite(s)):
                outs.append(("unresolved", f"{k}: no value or SE"))
            elif d + N_SE * s <= self.margin:
                outs.append(("held", ""))
            elif d - N_SE * s > self.margin:
                outs.append(("failed", ""))
            else:
                outs.append(("unresolved", f"{k}: |d| +- 2 SE straddles {self.margin:g}"))
        word, note = _combine(outs)
        return Verdict(None, worst, text, word, c, math.nan, note)


#: Any criterion.
Criterion = Sign | Order | Least | Within | PBound
