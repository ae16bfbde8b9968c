"""The paper's claims as data, and the evaluator that judges soie's measurements against them.

A :class:`Claim` is one result the paper states: its sentence (quoted), its figure or table,
what the paper prints (``paper``) and a **criterion** as data, one of

- :class:`Sign`: a measured value has a sign (a direction: "falls with", "lower with");
- :class:`Order`: measured values are strictly ordered (``a > b > c``), optionally by
  magnitude (``|a| > |b|``: "has the larger effect"); two keys make a larger-than;
- :class:`Least`: one measured value is below every other one ("lowest");
- :class:`Within`: a measured value equals a printed number within a tolerance (the paper's
  own precision: half a unit of its last printed digit);
- :class:`PBound`: p values are below a bound (significant) or above it (similar).

Each criterion reads its numbers from a **flat dict of measured values** keyed by dotted
names (``"robot_robot.effort_rms_Nm.low"``; see :mod:`soie.report.claims` for how soie's
experiment summaries are flattened into one). :func:`evaluate` is pure: the same dict and
claim give the same :class:`Verdict`, and nothing is typed by hand. :func:`evaluate_cases`
judges every claim in every case (a model reading and an experiment variant), and
:func:`summarise` counts what holds.

The claims themselves, with the sentences, are :data:`soie.paper.CLAIMS`. This module
imports nothing else of soie.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = [
    "Claim",
    "Criterion",
    "Least",
    "Order",
    "PBound",
    "Sign",
    "Verdict",
    "Within",
    "evaluate",
    "evaluate_cases",
    "retarget",
    "summarise",
    "verdict_mark",
    "verdict_word",
]


def _num(measured: Mapping[str, float], key: str) -> float:
    """The measured value under ``key`` as a float (NaN for None); KeyError names it."""
    if key not in measured:
        raise KeyError(f"no measured value {key!r}")
    v = measured[key]
    return math.nan if v is None else float(v)


def _fmt(x: float) -> str:
    """Four significant digits (``nan`` as is)."""
    return "nan" if not math.isfinite(x) else f"{x:.4g}"


def _label(key: str) -> str:
    """The last part of a dotted key (``"robot_robot.snr_db.soie"`` -> ``"soie"``)."""
    return key.rsplit(".", 1)[-1]


@dataclass(frozen=True)
class Verdict:
    """What a criterion gives on one dict of measured values.

    Attributes
    ----------
    holds : bool
        Whether the criterion is met. A NaN measurement never holds.
    measured : float
        The number the verdict rests on, in the unit of the measured keys: the value itself
        (:class:`Sign`, :class:`Within`), the smallest gap of an order (positive when it
        holds; :class:`Order`, :class:`Least`), or the p value nearest the bound
        (:class:`PBound`).
    text : str
        The measured values as the matrix and the tables print them.
    """

    holds: bool
    measured: float
    text: str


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

    def judge(self, measured: Mapping[str, float]) -> Verdict:
        """The verdict on ``measured`` (see :class:`Verdict`).

        Parameters
        ----------
        measured : mapping of str to float
            Flat measured values by dotted key.

        Returns
        -------
        Verdict
        """
        v = _num(measured, self.key)
        holds = bool(v > 0) if self.positive else bool(v < 0)
        return Verdict(holds, v, _fmt(v))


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

    def judge(self, measured: Mapping[str, float]) -> Verdict:
        """The verdict on ``measured``: its number is the smallest gap in the stated order.

        Parameters
        ----------
        measured : mapping of str to float
            Flat measured values by dotted key.

        Returns
        -------
        Verdict
        """
        vals = [_num(measured, k) for k in self.keys]
        if self.magnitude:
            vals = [abs(v) for v in vals]
        sign = 1.0 if self.descending else -1.0
        gaps = [sign * (a - b) for a, b in itertools.pairwise(vals)]
        gap = min(gaps) if all(math.isfinite(g) for g in gaps) else math.nan
        bars = "|" if self.magnitude else ""
        parts = [f"{bars}{n}{bars} {_fmt(v)}" for n, v in zip(self._names(), vals, strict=True)]
        text = parts[0]
        for (a, b), p in zip(itertools.pairwise(vals), parts[1:], strict=True):
            rel = ">" if a > b else "<" if a < b else "=" if a == b else "?"
            text += f" {rel} {p}"
        return Verdict(bool(gap > 0), gap, text)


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

    def judge(self, measured: Mapping[str, float]) -> Verdict:
        """The verdict on ``measured``: its number is ``min(others) - key``.

        Parameters
        ----------
        measured : mapping of str to float
            Flat measured values by dotted key.

        Returns
        -------
        Verdict
        """
        v = _num(measured, self.key)
        o = [_num(measured, k) for k in self.others]
        gap = min(o) - v if all(math.isfinite(x) for x in (v, *o)) else math.nan
        text = f"{_label(self.key)} {_fmt(v)}; " + ", ".join(
            f"{_label(k)} {_fmt(x)}" for k, x in zip(self.others, o, strict=True)
        )
        return Verdict(bool(gap > 0), gap, text)


@dataclass(frozen=True)
class Within:
    """A measured value equal to a printed number within a tolerance.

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

    def judge(self, measured: Mapping[str, float]) -> Verdict:
        """The verdict on ``measured``: its number is the measured value.

        Parameters
        ----------
        measured : mapping of str to float
            Flat measured values by dotted key.

        Returns
        -------
        Verdict
        """
        v = _num(measured, self.key)
        return Verdict(bool(abs(v - self.value) <= self.tolerance), v, _fmt(v))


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
    """

    keys: tuple[str, ...]
    bound: float
    below: bool = True

    kind = "p-bound"

    def reads(self) -> tuple[str, ...]:
        """The measured keys it reads."""
        return self.keys

    def describe(self) -> str:
        """The criterion in one line (``"p(a), p(b) < 0.05"``)."""
        return f"{', '.join(self.keys)} {'<' if self.below else '>'} {self.bound:g}"

    def judge(self, measured: Mapping[str, float]) -> Verdict:
        """The verdict on ``measured``: its number is the p value nearest the bound.

        Parameters
        ----------
        measured : mapping of str to float
            Flat measured values by dotted key.

        Returns
        -------
        Verdict
        """
        ps = [_num(measured, k) for k in self.keys]
        if not all(math.isfinite(p) for p in ps):
            worst = math.nan
        else:
            worst = max(ps) if self.below else min(ps)
        holds = bool(worst < self.bound) if self.below else bool(worst > self.bound)
        text = ", ".join(f"p {_fmt(p)}" for p in ps)
        return Verdict(holds, worst, text)


#: Any criterion.
Criterion = Sign | Order | Least | Within | PBound


@dataclass(frozen=True)
class Claim:
    """One result of the paper with the criterion soie's measurement is judged by.

    Attributes
    ----------
    key : str
        Dotted id, ``<experiment>.<what>[.<condition>]`` (``"robot_robot.effort_order"``),
        unique among the keys of :mod:`soie.paper`.
    title : str
        A short name (a row of the matrix).
    criterion : Criterion
        The test, as data.
    paper : str
        What the paper prints for it (``"40.93 Nm/rad"``, ``"low < SOIE < high"``).
    source : str
        Section and figure or table.
    sentence : str
        The sentence(s) it comes from, quoted.
    paper_value : float
        The paper's number when there is one (NaN otherwise).
    reading : str
        How soie reads the sentence where the words leave a choice ("" when they do not).
    """

    key: str
    title: str
    criterion: Criterion
    paper: str
    source: str
    sentence: str
    paper_value: float = math.nan
    reading: str = ""

    @property
    def experiment(self) -> str:
        """The first part of the key (``"robot_robot"``, ``"map"``, ...)."""
        return self.key.split(".", 1)[0]

    @property
    def keys(self) -> tuple[str, ...]:
        """The measured keys the criterion reads."""
        return self.criterion.reads()


def retarget(
    claim: Claim, prefixes: Mapping[str, str], *, key: str, title: str, reading: str
) -> Claim:
    """The same claim judged on other measured values: each key read is moved by prefix.

    Parameters
    ----------
    claim : Claim
        The claim to copy.
    prefixes : mapping of str to str
        ``{old prefix: new prefix}`` of the dotted keys its criterion reads.
    key, title, reading : str
        The new claim's key, title and reading.
    """

    def move(k: str) -> str:
        head, _, tail = k.rpartition(".")
        return f"{prefixes.get(head, head)}.{tail}"

    crit: Any = claim.criterion
    names = {f.name for f in dataclasses.fields(crit)}
    crit = dataclasses.replace(
        crit,
        **({"key": move(crit.key)} if "key" in names else {}),
        **({"keys": tuple(move(k) for k in crit.keys)} if "keys" in names else {}),
    )
    return dataclasses.replace(claim, key=key, title=title, reading=reading, criterion=crit)


def evaluate(claim: Claim | Criterion, measured: Mapping[str, float]) -> Verdict:
    """Judge one claim (or a bare criterion) on a dict of measured values.

    Parameters
    ----------
    claim : Claim or criterion
        What to judge.
    measured : mapping of str to float
        Flat measured values by dotted key.

    Returns
    -------
    Verdict

    Raises
    ------
    KeyError
        If a key the criterion reads is not in ``measured``.
    """
    criterion = claim.criterion if isinstance(claim, Claim) else claim
    return criterion.judge(measured)


def verdict_word(holds: bool | None) -> str:
    """``"holds"``, ``"fails"`` or ``"not modelled"``: the only place the words are written.

    Parameters
    ----------
    holds : bool or None
        ``Verdict.holds``; None where the reading does not model the experiment.

    Returns
    -------
    str
    """
    return "not modelled" if holds is None else "holds" if holds else "fails"


def verdict_mark(holds: bool | None) -> str:
    """``"✓"``, ``"✗"`` or ``"–"`` (not modelled): the mark of a verdict in tables.

    Parameters
    ----------
    holds : bool or None
        ``Verdict.holds``; None where the reading does not model the experiment.

    Returns
    -------
    str
    """
    return "–" if holds is None else "✓" if holds else "✗"


def evaluate_cases(
    claims: Iterable[Claim],
    cases: Mapping[tuple[str, str], Mapping[str, float]],
    *,
    unmodelled: Iterable[tuple[str, str]] = (),
) -> list[dict[str, Any]]:
    """Judge every claim in every case whose measurement has all its keys.

    A case is ``(reading, variant)``: the model reading that chose the impedance and the
    experiment variant (``"hand"`` / ``"no_hand"`` for the robot-robot experiment; ``""``
    where there is none). A claim is judged in each case whose dict has every key it reads;
    each reading must give it at least one case, unless ``(reading, experiment)`` is in
    ``unmodelled``: then its one row has ``holds`` None and ``measured_text``
    ``"not modelled"`` (neither held nor failed).

    Parameters
    ----------
    claims : iterable of Claim
        What to judge.
    cases : mapping of (str, str) to mapping of str to float
        The measured values of each case.
    unmodelled : iterable of (str, str)
        ``(reading, experiment)`` pairs that the reading does not model.

    Returns
    -------
    list of dict
        One row per (claim, case) in claim order, then case order: ``claim``, ``title``,
        ``experiment``, ``reading``, ``variant``, ``measured``, ``measured_text``,
        ``paper``, ``paper_value``, ``holds``, ``criterion``, ``kind``, ``source``.

    Raises
    ------
    KeyError
        If, for some reading, no case has every key a claim reads (naming the claim and the
        keys missing from that reading's cases).
    """
    readings = list(dict.fromkeys(r for r, _ in cases))
    skip = set(unmodelled)
    rows: list[dict[str, Any]] = []
    for claim in claims:
        for reading in readings:
            mine = [(v, m) for (r, v), m in cases.items() if r == reading]
            hit = [(v, m) for v, m in mine if all(k in m for k in claim.keys)]
            if (reading, claim.experiment) in skip:
                rows.append(_row(claim, reading, "", Verdict(False, math.nan, "not modelled")))
                rows[-1]["holds"] = None
                continue
            if not hit:
                have = set().union(*(set(m) for _, m in mine)) if mine else set()
                missing = [k for k in claim.keys if k not in have]
                raise KeyError(
                    f"claim {claim.key!r}: reading {reading!r} has no case with "
                    f"{', '.join(missing) or 'all its keys together'}"
                )
            rows += [_row(claim, reading, v, evaluate(claim, m)) for v, m in hit]
    return rows


def _row(claim: Claim, reading: str, variant: str, v: Verdict) -> dict[str, Any]:
    return {
        "claim": claim.key,
        "title": claim.title,
        "experiment": claim.experiment,
        "reading": reading,
        "variant": variant,
        "measured": v.measured,
        "measured_text": v.text,
        "paper": claim.paper,
        "paper_value": claim.paper_value,
        "holds": v.holds,
        "criterion": claim.criterion.describe(),
        "kind": claim.criterion.kind,
        "source": claim.source,
    }


def summarise(rows: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Claims held and failed per reading, and per variant within it.

    Parameters
    ----------
    rows : sequence of mapping
        Rows of :func:`evaluate_cases`.

    Returns
    -------
    dict
        ``{reading: {"held", "failed", "not_modelled", "variants": {variant: {...}}}}``
        (counts of rows) where a variant counts its own rows and the rows without a variant
        (``""``), so each variant's counts cover every claim once.
    """

    def count(sel: list[Mapping[str, Any]]) -> dict[str, int]:
        judged = [r["holds"] for r in sel if r["holds"] is not None]
        held = sum(bool(h) for h in judged)
        return {"held": held, "failed": len(judged) - held, "not_modelled": len(sel) - len(judged)}

    out: dict[str, dict[str, Any]] = {}
    for reading in dict.fromkeys(str(r["reading"]) for r in rows):
        mine = [r for r in rows if r["reading"] == reading]
        variants = [v for v in dict.fromkeys(str(r["variant"]) for r in mine) if v]
        per = {v: count([r for r in mine if r["variant"] in ("", v)]) for v in variants}
        out[reading] = {**count(mine), "variants": per}
    return out
