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

Each criterion gives a :class:`~soie.verdicts.Verdict`: one of
:data:`~soie.verdicts.VERDICTS` with its **contrast** (the value in the claim's own
direction: positive supports the claim) and the contrast's SE.
The rules (``docs/claims.md``):

=========  ==================================  ==================================
criterion  held                                failed
=========  ==================================  ==================================
Sign       contrast > 2 SE                     contrast < -2 SE
Order      every adjacent gap > its own 2 SE   any gap < -2 its SE
Least      every gap to the least > its 2 SE   any gap < -2 its SE
Within     ``|v - x| + 2 SE <= tolerance``     ``|v - x| - 2 SE > tolerance``
PBound     every p below the bound             any p at or above it
=========  ==================================  ==================================

and otherwise ``unresolved``. A gap smaller than its resolution is ``unresolved`` whatever
its SE (a value under its resolution, for ``Within``, is never held, and fails only when
even ``max(0, |x| - r)`` is out of tolerance beyond 2 SE), as is a value without an SE, a
NaN, a flagged value. A ``PBound`` whose design cannot reach the bound (``k:floor`` at or
above it) is ``not_testable``. A "similar" one (``below=False``) fails when a p is at or
below the bound (p judged as it is); above it, it is ``unresolved`` unless it states an
equivalence ``margin`` on the paired differences it names (``effects``).

This module imports nothing of soie but :mod:`soie.verdicts` (the verdicts, their rules).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from soie.verdicts import (
    FLAGS,
    N_SE,
    VERDICTS,
    Verdict,
    VerdictName,
    combine,
    extra,
    flag_reason,
    gap_verdict,
    paired_gap,
    resolution,
    standard_error,
    value_of,
)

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

Measured = Mapping[str, Any]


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
    gaps = [paired_gap(measured, a, b, sign, magnitude) for a, b in pairs]
    outs = [
        gap_verdict(g, s, resolution(measured, (a, b)))
        for (g, s), (a, b) in zip(gaps, pairs, strict=True)
    ]
    word, note = combine(outs)
    finite = [(g, s) for g, s in gaps if math.isfinite(g)]
    if len(finite) < len(gaps):
        return word, note, math.nan, math.nan
    g, s = min(finite, key=lambda x: x[0])
    return word, note, g, s


def _flagged(measured: Measured, keys: Sequence[str], word: str, note: str) -> tuple[str, str]:
    reason = flag_reason(measured, keys)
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
        word, note = gap_verdict(c, s, resolution(measured, (self.key,)))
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
        The paper's number, in the unit of the measured key.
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

        Failed when ``|v - x| - 2 SE > tolerance``; unresolved between, or without an SE.
        A value under its resolution r (a measure finer than its sampling) is never held:
        it is known only to lie in ``[-r, r]``, so it fails only when even the nearest
        value there is out of tolerance, ``max(0, |x| - r) - 2 SE > tolerance``, and is
        unresolved otherwise.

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
        res = resolution(measured, (self.key,))
        d = abs(v - self.value)
        c = self.tolerance - d
        if not math.isfinite(v):
            word, note = "unresolved", "no finite value"
        elif res > 0 and abs(v) < res:
            # Known only to lie within +-res of 0: never held, but failed when even the
            # nearest value that the resolution allows is out of tolerance beyond 2 SE.
            near = max(0.0, abs(self.value) - res)
            if math.isfinite(s) and near - N_SE * s > self.tolerance:
                word = "failed"
                note = (
                    f"value {v:.3g} under the resolution {res:.3g}, at least {near:.3g} "
                    f"from {self.value:g}"
                )
            else:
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
        return max(extra(measured, k, "floor", 0.0) for k in self.keys)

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
        if worst <= self.bound:
            return Verdict(None, worst, text, "failed", c, math.nan, "")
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
        word, note = combine(outs)
        return Verdict(None, worst, text, word, c, math.nan, note)


#: Any criterion.
Criterion = Sign | Order | Least | Within | PBound
