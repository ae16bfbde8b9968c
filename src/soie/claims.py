"""The paper's claims as data, and the evaluator that judges soie's measurements against them.

A :class:`Claim` is one result the paper states: its sentence (quoted), its figure or table,
what the paper prints (``paper``) and a **criterion** as data (:mod:`soie.criteria`), one of

- :class:`~soie.criteria.Sign`: a measured value has a sign ("falls with", "lower with");
- :class:`~soie.criteria.Order`: measured values are strictly ordered (``a > b > c``),
  optionally by magnitude ("has the larger effect"); two keys make a larger-than;
- :class:`~soie.criteria.Least`: one measured value is below every other one ("lowest");
- :class:`~soie.criteria.Within`: a measured value equals a printed number within a
  tolerance (the paper's own precision: half a unit of its last printed digit);
- :class:`~soie.criteria.PBound`: p values are below a bound (significant) or above it.

Each criterion reads its numbers, with their standard errors and resolutions, from a **flat
dict of measured values** keyed by dotted names (see :mod:`soie.criteria` and
:mod:`soie.report.claims`) and gives one of six verdicts (:data:`~soie.verdicts.VERDICTS`):
``held``, ``failed``, ``unresolved``, ``by_design``, ``not_testable``, ``not_modelled``.
:func:`evaluate` is pure: the same dict and claim give the same
:class:`~soie.verdicts.Verdict`, and nothing is typed by hand. :func:`evaluate_cases`
judges every claim in every case (a model reading and a variant of the modelling choices)
and gives one row per claim and reading, with its verdict under every variant, whether it
is ``robust`` and what it ``depends_on``; :func:`summarise` counts the verdicts, each claim
once. The rules are in ``docs/claims.md``.

The claims themselves, with the sentences, are :data:`soie.paper.CLAIMS`. This module
imports nothing else of soie but :mod:`soie.criteria`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from soie.criteria import (
    VERDICTS,
    Criterion,
    Least,
    Order,
    PBound,
    Sign,
    Verdict,
    Within,
)

__all__ = [
    "INDEPENDENT",
    "VERDICTS",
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

#: The reading of the rows of claims that do not depend on the model reading.
INDEPENDENT = "any"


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
        The paper's number when there is one (NaN otherwise), in the unit ``paper`` prints
        with it (that of the measured key).
    reading : str
        How soie reads the sentence where the words leave a choice ("" when they do not).
    by_design : str
        Why the claim's outcome follows from the experiment's design, in one line ("" when
        it does not): such a claim's verdict is ``by_design``, never a finding.
    """

    key: str
    title: str
    criterion: Criterion
    paper: str
    source: str
    sentence: str
    paper_value: float = math.nan
    reading: str = ""
    by_design: str = ""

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
        **({"others": tuple(move(k) for k in crit.others)} if "others" in names else {}),
        **({"effects": tuple(move(k) for k in crit.effects)} if "effects" in names else {}),
    )
    return dataclasses.replace(claim, key=key, title=title, reading=reading, criterion=crit)


def evaluate(claim: Claim | Criterion, measured: Mapping[str, Any]) -> Verdict:
    """Judge one claim (or a bare criterion) on a dict of measured values.

    A claim marked ``Claim.by_design`` keeps its measurement and contrast and gets the
    verdict ``by_design``, its reason as the note.

    Parameters
    ----------
    claim : Claim or criterion
        What to judge.
    measured : mapping of str to float or array
        Flat measured values by dotted key (see :mod:`soie.criteria`), each in its measure's
        own unit (named in the key where it has one, ``effort_rms_Nm``): a float, or an
        array of shape (n_units,), its value per experimental unit (a pair, a participant).

    Returns
    -------
    Verdict

    Raises
    ------
    KeyError
        If a key the criterion reads is not in ``measured``.
    """
    criterion = claim.criterion if isinstance(claim, Claim) else claim
    v = criterion.judge(measured)
    if isinstance(claim, Claim) and claim.by_design:
        return dataclasses.replace(v, verdict="by_design", note=claim.by_design)
    return v


_WORDS = {
    "held": "holds",
    "failed": "fails",
    "unresolved": "unresolved",
    "by_design": "by design",
    "not_testable": "not testable",
    "not_modelled": "not modelled",
}
_MARKS = {
    "held": "✓",
    "failed": "✗",
    "unresolved": "?",
    "by_design": "◇",
    "not_testable": "∅",
    "not_modelled": "–",
}


def _name(verdict: bool | str | None) -> str:
    if verdict is None:
        return "not_modelled"
    if isinstance(verdict, bool):
        return "held" if verdict else "failed"
    if verdict not in VERDICTS:
        raise ValueError(f"unknown verdict {verdict!r}: one of {', '.join(VERDICTS)}")
    return verdict


def verdict_word(verdict: bool | str | None) -> str:
    """The verdict in words (``"holds"``, ``"fails"``, ``"unresolved"``, ``"by design"``, ...).

    The only place the words are written.

    Parameters
    ----------
    verdict : str, bool or None
        One of :data:`~soie.verdicts.VERDICTS`; or ``Verdict.holds`` (True: held, False:
        failed, None: not modelled), as before the six verdicts.

    Returns
    -------
    str
    """
    return _WORDS[_name(verdict)]


def verdict_mark(verdict: bool | str | None) -> str:
    """The mark of a verdict in tables: ✓ held, ✗ failed, ? unresolved, ◇ by design,
    ∅ not testable, – not modelled.

    Parameters
    ----------
    verdict : str, bool or None
        As :func:`verdict_word`.

    Returns
    -------
    str
    """
    return _MARKS[_name(verdict)]


def evaluate_cases(
    claims: Iterable[Claim],
    cases: Mapping[tuple[str, str], Mapping[str, Any]],
    *,
    unmodelled: Iterable[tuple[str, str]] = (),
    independent: Iterable[str] = (),
) -> list[dict[str, Any]]:
    """Judge every claim per reading, under the default choices and under each variant.

    A case is ``(reading, variant)``: the model reading and a variant of the modelling
    choices (``""``: the defaults; ``"no_hand"``, ``"markov"``, ... each one choice
    changed). Each reading's default case must have every key a claim reads; a variant
    case judges the claims whose keys it has (the experiments the choice applies to). A
    claim is **robust** when its verdict is the same in every case that judges it;
    ``depends_on`` lists the variants whose verdict differs from the default.

    ``(reading, experiment)`` pairs in ``unmodelled`` give one row ``not_modelled``. A
    claim whose experiment is in ``independent`` does not depend on the reading: it is
    judged once, in the cases of the reading :data:`INDEPENDENT`, and its row has that
    reading.

    Parameters
    ----------
    claims : iterable of Claim
        What to judge.
    cases : mapping of (str, str) to mapping
        The measured values of each case.
    unmodelled : iterable of (str, str)
        ``(reading, experiment)`` pairs that the reading does not model.
    independent : iterable of str
        Experiments that do not depend on the reading.

    Returns
    -------
    list of dict
        One row per (claim, reading) in claim order, then reading order: ``claim``,
        ``title``, ``experiment``, ``reading``, ``measured``, ``measured_text``,
        ``paper``, ``paper_value``, ``verdict``, ``holds`` (True held, False failed, None
        otherwise), ``contrast``, ``contrast_se``, ``robust``, ``depends_on`` (list),
        ``verdicts`` (``{variant: verdict}``, the default under ``""``), ``note``,
        ``criterion``, ``kind``, ``source``.

    Raises
    ------
    KeyError
        If a reading's default case lacks a key a claim reads (naming both).
    """
    readings = list(dict.fromkeys(r for r, _ in cases))
    skip = set(unmodelled)
    alone = set(independent)
    rows: list[dict[str, Any]] = []
    for claim in claims:
        mine = [INDEPENDENT] if claim.experiment in alone else readings
        for reading in (r for r in mine if r != INDEPENDENT or claim.experiment in alone):
            if (reading, claim.experiment) in skip:
                v = Verdict(None, math.nan, "not modelled", "not_modelled")
                rows.append(_row(claim, reading, v, {"": v.verdict}))
                continue
            default = cases.get((reading, ""))
            missing = [k for k in claim.keys if default is None or k not in default]
            if default is None or missing:
                raise KeyError(
                    f"claim {claim.key!r}: reading {reading!r} has no default case with "
                    f"{', '.join(missing) or 'all its keys'}"
                )
            v0 = evaluate(claim, default)
            verdicts = {"": v0.verdict}
            for (r, variant), m in cases.items():
                if r == reading and variant and all(k in m for k in claim.keys):
                    verdicts[variant] = evaluate(claim, m).verdict
            rows.append(_row(claim, reading, v0, verdicts))
    return rows


def _row(claim: Claim, reading: str, v: Verdict, verdicts: dict[str, str]) -> dict[str, Any]:
    depends = [k for k, w in verdicts.items() if k and w != v.verdict]
    return {
        "claim": claim.key,
        "title": claim.title,
        "experiment": claim.experiment,
        "reading": reading,
        "measured": v.measured,
        "measured_text": v.text,
        "paper": claim.paper,
        "paper_value": claim.paper_value,
        "verdict": v.verdict,
        "holds": v.holds,
        "contrast": v.contrast,
        "contrast_se": v.contrast_se,
        "robust": not depends,
        "depends_on": depends,
        "verdicts": verdicts,
        "note": v.note,
        "criterion": claim.criterion.describe(),
        "kind": claim.criterion.kind,
        "source": claim.source,
    }


def summarise(rows: Sequence[Mapping[Any, Any]]) -> dict[str, dict[str, Any]]:
    """Each claim counted once per reading, by verdict; held only when robust.

    Parameters
    ----------
    rows : sequence of mapping
        Rows of :func:`evaluate_cases` (``verdict``, ``robust``; rows of an older table
        with only ``holds`` count True as held, False as failed, None as not modelled).

    Returns
    -------
    dict
        ``{reading: {"claims", "held", "held_not_robust", "failed", "unresolved",
        "by_design", "not_testable", "not_modelled", "not_robust"}}``: counts of claims,
        where ``held`` counts the robust held claims and ``held_not_robust`` the others;
        ``not_robust`` lists the claims whose verdict depends on a modelling choice. The
        reading-independent claims are under :data:`INDEPENDENT`.
    """
    out: dict[str, dict[str, Any]] = {}
    for reading in dict.fromkeys(str(r["reading"]) for r in rows):
        mine = [r for r in rows if str(r["reading"]) == reading]
        counts: dict[str, Any] = {"claims": len(mine), "held_not_robust": 0}
        counts.update({v: 0 for v in VERDICTS})
        counts["not_robust"] = []
        for r in mine:
            word = _name(r["verdict"]) if r.get("verdict") else _name(r.get("holds"))
            robust = bool(r.get("robust", True))
            if word == "held" and not robust:
                counts["held_not_robust"] += 1
            else:
                counts[word] += 1
            if not robust:
                counts["not_robust"].append(str(r["claim"]))
        out[reading] = counts
    return out
