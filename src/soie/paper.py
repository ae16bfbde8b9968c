"""What the paper reports, each with the sentence it comes from: the one place it is written.

soie sets its results beside the paper's (``summary.json`` under ``"paper"``, the report's
"paper" column). Every number it compares with is a :class:`PaperValue` here, and every
result the paper states in words without a single number (an ordering, a p bound) is a
:class:`PaperStatement`, in soie's words as ``summary.json`` carries it. Each names the
place in the paper (``source``) and quotes the sentence(s) (``sentence``).

The paper is Cheng, Eden, Berret, Takagi and Burdet, "Interacting humans and robots can
improve sensory prediction by adapting their viscoelasticity". The sentences are quoted
from its LaTeX source with the markup written out: math as plain text (``$r=0.89$`` ->
``r=0.89``), ``\\ref`` as the figure number (``f:rr`` is Fig. 2, ``f:hrperformance``
Fig. 4), citations as ``[key]``, LaTeX comments left out, typos kept.

The entry classes are :mod:`soie.paper_entries`'s, re-exported here. Keys are dotted
names, ``<experiment>.<measure>[.<controller or condition>]``:
:func:`values` gives the entries under a prefix as a dict in the paper's order (the
layout the experiments' summaries use). Every result soie can measure is also a
:class:`~soie.claims.Claim` in :data:`CLAIMS`: the sentence, the figure, and the criterion
(a direction, an ordering, a value within the paper's printed precision, a p bound) as
data, judged by :func:`soie.claims.evaluate` on soie's measured values. The three
registries share one key space, and a key defined twice fails at import. Nothing here
imports the rest of soie but :mod:`soie.claims` (the criteria).
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import TypeVar

from soie._errors import InputError
from soie._sentences import (
    HH,
    HH_BOTH,
    HH_MODEL,
    HR,
    HR_COST,
    HR_NOISY,
    HR_NS_EFFORT,
    HR_PARTICIPANTS,
    HR_ROBOT,
    HR_SHARP,
    HR_SHARP_SIMILAR,
    RR,
    RR_DELAY,
    RR_LINE,
    RR_MAP,
    RR_MAP_SIZE,
    RR_R,
    RR_SNR,
    RR_TTEST,
    STIFF,
)
from soie.claims import Claim, Least, Order, PBound, Sign, Within, retarget
from soie.paper_entries import PaperStatement, PaperValue

__all__ = [
    "CLAIMS",
    "STATEMENTS",
    "VALUES",
    "PaperStatement",
    "PaperValue",
    "statement",
    "value",
    "values",
]


# In the order the paper gives them within each prefix: values() keeps it.
_VALUES = (
    PaperValue("robot_robot.pearson_r.soie", 0.89, "", f"{RR} (Fig. 2C)", RR_R),
    PaperValue("robot_robot.pearson_r.high", 0.14, "", f"{RR} (Fig. 2C)", RR_R),
    PaperValue("robot_robot.pearson_r.low", 0.53, "", f"{RR} (Fig. 2C)", RR_R),
    PaperValue("robot_robot.snr_db.soie", 6.99, "dB", f"{RR} (Fig. 2C)", RR_SNR),
    PaperValue("robot_robot.snr_db.high", -2.76, "dB", f"{RR} (Fig. 2C)", RR_SNR),
    PaperValue("robot_robot.snr_db.low", -0.57, "dB", f"{RR} (Fig. 2C)", RR_SNR),
    PaperValue("robot_robot.delay_s.soie", 0.24, "s", f"{RR} (Fig. 2C)", RR_DELAY),
    PaperValue("robot_robot.delay_s.high", 0.56, "s", f"{RR} (Fig. 2C)", RR_DELAY),
    PaperValue("robot_robot.delay_s.low", 0.64, "s", f"{RR} (Fig. 2C)", RR_DELAY),
    PaperValue("robot_robot.error_diff_vs_noise_diff_r.low", 0.958, "", f"{RR} (Fig. 2D)", RR_LINE),
    PaperValue(
        "robot_robot.error_diff_vs_noise_diff_r.high", 0.956, "", f"{RR} (Fig. 2D)", RR_LINE
    ),
    PaperValue(
        "human_robot.soie_stiffness_Nm_per_rad.SN", 40.93, "Nm/rad", f"{HR} (Fig. 4A)", HR_SHARP
    ),
    PaperValue(
        "human_robot.soie_stiffness_Nm_per_rad.SS", 29.12, "Nm/rad", f"{HR} (Fig. 4A)", HR_SHARP
    ),
    PaperValue(
        "human_robot.soie_stiffness_Nm_per_rad.NS", 8.74, "Nm/rad", f"{HR} (Fig. 4A)", HR_NOISY
    ),
    PaperValue(
        "human_robot.soie_stiffness_Nm_per_rad.NN", 11.20, "Nm/rad", f"{HR} (Fig. 4A)", HR_NOISY
    ),
    PaperValue(
        "human_robot.hic_stiffness_Nm_per_rad", 40.93, "Nm/rad", f"{HR} (Fig. 4A)", HR_SHARP
    ),
    PaperValue(
        "human_robot.robot_error_reduction_deg.NS", 2.08, "deg", f"{HR} (Fig. 4C)", HR_ROBOT
    ),
    PaperValue(
        "human_robot.robot_error_reduction_deg.NN", 1.52, "deg", f"{HR} (Fig. 4C)", HR_ROBOT
    ),
    PaperValue("human_robot.human_cost_p.NS", 0.024, "", f"{HR} (Fig. 4B)", HR_COST),
    PaperValue("human_robot.human_cost_p.NN", 0.019, "", f"{HR} (Fig. 4B)", HR_COST),
    PaperValue(
        "human_robot.participants",
        12,
        "",
        'Materials and Methods, "Human-robot experiment"',
        HR_PARTICIPANTS,
    ),
)

_STATEMENTS = (
    PaperStatement(
        "robot_robot.ttest",
        "effort lower with low and higher with high impedance than SOIE (p < 0.001); "
        "error larger with low and with high impedance than SOIE (p < 0.001)",
        f"{RR} (Fig. 2B)",
        RR_TTEST,
    ),
    PaperStatement(
        "human_robot.robot_error_reduction_p",
        "p < 0.001 (NS and NN, paired Wilcoxon)",
        f"{HR} (Fig. 4C)",
        HR_ROBOT,
    ),
    PaperStatement(
        "human_robot.human_cost",
        "J_h lower with SOIE than HIC in NS and NN",
        f"{HR} (Fig. 4B)",
        HR_COST,
    ),
    PaperStatement(
        "human_robot.sharp_robot",
        "error and effort similar with SOIE and HIC (p > 0.05)",
        f"{HR} (Fig. 4A)",
        HR_SHARP_SIMILAR,
    ),
    PaperStatement(
        "human_robot.NS_effort",
        "lower with SOIE (p < 0.05), error not clearly affected",
        f"{HR} (Fig. 4A)",
        HR_NS_EFFORT,
    ),
)

_KEYS: set[str] = set()
_Entry = TypeVar("_Entry", PaperValue, PaperStatement, Claim)


def _register(entries: tuple[_Entry, ...]) -> Mapping[str, _Entry]:
    """A read-only mapping of entries by key; a key used twice (in any registry) raises."""
    out: dict[str, _Entry] = {}
    for e in entries:
        if e.key in _KEYS:
            raise RuntimeError(f"soie.paper: key {e.key!r} is defined twice")
        _KEYS.add(e.key)
        out[e.key] = e
    return MappingProxyType(out)


#: Every reported number, by key, in the paper's order.
VALUES: Mapping[str, PaperValue] = _register(_VALUES)
#: Every result stated in words, by key.
STATEMENTS: Mapping[str, PaperStatement] = _register(_STATEMENTS)

# ------------------------------------------------------------------------------ the claims


def _within(key: str, title: str, measured: str, paper_key: str, printed: str) -> Claim:
    """A value claim: a number of :data:`VALUES`, within half its last printed digit."""
    v = VALUES[paper_key]
    if float(printed) != v.value or printed not in v.sentence:
        raise RuntimeError(f"soie.paper: {printed!r} is not {paper_key!r} as printed")
    unit = f" {v.unit}" if v.unit else ""
    crit = Within.printed(measured, printed)
    return Claim(key, title, crit, printed + unit, v.source, v.sentence, v.value)


_M = "human_robot.stiffness_Nm_per_rad"
_TT = "robot_robot.ttest"
_W = "human_robot.wilcoxon"
_HHP = "human_human.pattern"
_HHE = "human_human.error_pattern"
_HHDE = "human_human.dyad_error_pattern"
_F2A, _F2B, _F2C, _F2D = (f"{RR} (Fig. 2{x})" for x in "ABCD")
_F3A, _F3B = f"{HH} (Fig. 3A)", f"{HH} (Fig. 3B)"
_F4A, _F4B, _F4C = (f"{HR} (Fig. 4{x})" for x in "ABC")
_OWN = "own effect: stiffness at own bias 7 deg minus at 0 deg, mean over partner bias"
_PARTNER = "partner effect: at partner bias 7 deg minus at 0 deg, mean over own bias"
_MORE = "'influenced' read as: more noise, larger error"
_MEAN = "{} minus {}, mean over the participants"
_HOLM = "Holm-corrected p (Materials and Methods)"
_RRC = ("soie", "high", "low")


def _order(measure: str, names: str, down: bool) -> Order:
    return Order(tuple(f"robot_robot.{measure}.{c}" for c in names.split()), descending=down)


_CLAIMS: tuple[Claim, ...] = (
    *(
        Claim(
            f"map.stiffness_{w}", f"stiffness {w.replace('_', ' ')}", c, p, _F2A, RR_MAP, reading=r
        )
        for w, c, p, r in (
            (
                "falls_with_own_noise",
                Sign("map.own_effect_Nm_per_rad", False),
                "decreases with own noise",
                _OWN,
            ),
            (
                "rises_with_partner_noise",
                Sign("map.partner_effect_Nm_per_rad"),
                "increases with partner noise",
                _PARTNER,
            ),
        )
    ),
    Claim(
        "map.own_effect_larger",
        "own noise has the larger effect on stiffness",
        Order(
            ("map.own_effect_Nm_per_rad", "map.partner_effect_Nm_per_rad"),
            True,
            True,
            ("own", "partner"),
        ),
        "smaller change with haptic perturbation than with own noise",
        _F2A,
        RR_MAP_SIZE,
        reading="the magnitudes of the own and the partner effect over the 0-7 deg map",
    ),
    Claim(
        "robot_robot.effort_order",
        "effort low < SOIE < high",
        _order("effort_rms_Nm", "low soie high", False),
        "low < SOIE < high",
        _F2B,
        RR_TTEST,
        by_design="constant low / high are the least / largest lambda of the same map SOIE uses",
    ),
    Claim(
        "robot_robot.error_lowest",
        "SOIE lowest summed error",
        Least(
            "robot_robot.error_rms_deg.soie",
            tuple(f"robot_robot.error_rms_deg.{c}" for c in ("low", "high")),
        ),
        "SOIE below low and high",
        _F2B,
        RR_TTEST,
    ),
    *(
        Claim(
            f"robot_robot.{m.split('_')[0]}_p",
            f"{m.split('_')[0]} differs from SOIE, p < 0.001",
            PBound(tuple(f"{_TT}.{m}.soie_vs_{c}.p" for c in ("low", "high")), 0.001),
            "p < 0.001 (low, high; paired t-test)",
            _F2B,
            RR_TTEST,
        )
        for m in ("effort_rms_Nm", "error_rms_deg")
    ),
    Claim(
        "robot_robot.r_order",
        "decoded target r: SOIE > low > high",
        _order("pearson_r", "soie low high", True),
        "0.89 > 0.53 > 0.14",
        _F2C,
        RR_R,
    ),
    Claim(
        "robot_robot.snr_order",
        "SNR: SOIE > low > high",
        _order("snr_db", "soie low high", True),
        "6.99 > -0.57 > -2.76 dB",
        _F2C,
        RR_SNR,
    ),
    Claim(
        "robot_robot.delay_order",
        "delay: SOIE < high < low",
        _order("delay_s", "soie high low", False),
        "0.24 < 0.56 < 0.64 s",
        _F2C,
        RR_DELAY,
    ),
    *(
        _within(f"robot_robot.{short}_value.{c}", f"{what} [{c}]", k, k, f"{VALUES[k].value:.2f}")
        for name, short, what in (
            ("pearson_r", "r", "decoded target r"),
            ("snr_db", "snr", "SNR"),
            ("delay_s", "delay", "delay"),
        )
        for c in _RRC
        for k in (f"robot_robot.{name}.{c}",)
    ),
    *(
        _within(f"robot_robot.error_diff_r.{c}", f"error diff. vs noise diff. r [{c}]", k, k, t)
        for c, t in (("low", "0.958"), ("high", "0.956"))
        for k in (f"robot_robot.error_diff_vs_noise_diff_r.{c}",)
    ),
    *(
        Claim(
            f"robot_robot.error_diff_rises.{c}",
            f"error diff. rises with noise diff. [{c}]",
            Sign(f"robot_robot.error_diff_vs_noise_diff_slope.{c}"),
            "increases linearly",
            _F2D,
            RR_LINE,
            reading="the least-squares slope of the error difference on |b1 - b2|",
        )
        for c in ("low", "high")
    ),
    Claim(
        "human_human.cocontraction_falls_with_own_noise",
        "cocontraction falls with own noise",
        Sign(f"{_HHP}.own_noise_effect"),
        "decreases with own visual noise",
        _F3B,
        HH_BOTH,
        reading="own effect: mean over the own-sharp minus over the own-noisy conditions",
    ),
    Claim(
        "human_human.cocontraction_rises_with_partner_noise",
        "cocontraction rises with partner noise",
        Sign(f"{_HHP}.partner_noise_effect"),
        "increases with the partner's noise",
        _F3B,
        HH_BOTH,
        reading="partner effect: mean over the partner-noisy minus over the partner-sharp ones",
    ),
    Claim(
        "human_human.cocontraction_own_effect_larger",
        "own noise has the larger effect on cocontraction",
        Order(
            (f"{_HHP}.own_noise_effect", f"{_HHP}.partner_noise_effect"),
            True,
            True,
            ("own", "partner"),
        ),
        "own visual noise had a larger effect",
        _F3B,
        HH_BOTH,
    ),
    Claim(
        "human_human.error_rises_with_own_noise",
        "tracking error rises with own noise",
        Sign(f"{_HHE}.own_noise_effect", positive=False),
        "influenced by both sources of noise",
        _F3A,
        HH_MODEL,
        reading=_MORE + " (own-sharp minus own-noisy conditions < 0)",
    ),
    Claim(
        "human_human.error_rises_with_partner_noise",
        "tracking error rises with partner noise",
        Sign(f"{_HHE}.partner_noise_effect"),
        "influenced by both sources of noise",
        _F3A,
        HH_MODEL,
        reading=_MORE + " (partner-noisy minus partner-sharp conditions > 0)",
    ),
    *(
        _within(f"human_robot.stiffness.{c}", f"SOIE stiffness {c}", f"{_M}.{c}", k, t)
        for c, t in (("SN", "40.93"), ("SS", "29.12"), ("NS", "8.74"), ("NN", "11.20"))
        for k in (f"human_robot.soie_stiffness_Nm_per_rad.{c}",)
    ),
    Claim(
        "human_robot.stiffness_order",
        "stiffness ordering SN > SS > NN > NS",
        Order(tuple(f"{_M}.{c}" for c in ("SN", "SS", "NN", "NS"))),
        "SN > SS > NN > NS (40.93 > 29.12 > 11.20 > 8.74 Nm/rad)",
        _F4A,
        STIFF,
    ),
    *(
        Claim(
            f"human_robot.robot_error_lower.{c}",
            f"robot error lower with SOIE, {c}",
            Sign(f"human_robot.robot_error_reduction_deg.{c}"),
            "lower with SOIE",
            _F4C,
            HR_ROBOT,
            reading=_MEAN.format("HIC", "SOIE"),
        )
        for c in ("NS", "NN")
    ),
    *(
        _within(f"human_robot.robot_error_reduction.{c}", f"robot error reduction {c}", k, k, t)
        for c, t in (("NS", "2.08"), ("NN", "1.52"))
        for k in (f"human_robot.robot_error_reduction_deg.{c}",)
    ),
    Claim(
        "human_robot.robot_error_p",
        "robot error reduction p < 0.001",
        PBound((f"{_W}.robot_error_deg.NS", f"{_W}.robot_error_deg.NN"), 0.001),
        "p < 0.001 (NS, NN; paired Wilcoxon)",
        _F4C,
        HR_ROBOT,
        reading=_HOLM,
    ),
    *(
        Claim(
            f"human_robot.cost_lower.{c}",
            f"J_h lower with SOIE, {c}",
            Sign(f"human_robot.human_cost_difference.{c}", False),
            "lower with SOIE",
            _F4B,
            HR_COST,
            reading=_MEAN.format("SOIE", "HIC"),
        )
        for c in ("NS", "NN")
    ),
    Claim(
        "human_robot.cost_p",
        "J_h difference p < 0.05",
        PBound((f"{_W}.J_h.NS", f"{_W}.J_h.NN"), 0.05),
        "p = 0.024 (NS), 0.019 (NN)",
        _F4B,
        HR_COST,
        reading="significant at the 0.05 level the paper tests at; " + _HOLM,
    ),
    Claim(
        "human_robot.effort_lower.NS",
        "human effort lower with SOIE, NS",
        Sign("human_robot.effort_difference_Nm.NS", positive=False),
        "lower with SOIE",
        _F4A,
        HR_NS_EFFORT,
        reading=_MEAN.format("SOIE", "HIC"),
    ),
    Claim(
        "human_robot.effort_p.NS",
        "human effort difference p < 0.05, NS",
        PBound((f"{_W}.effort_Nm.NS",), 0.05),
        "p < 0.05 (paired Wilcoxon)",
        _F4A,
        HR_NS_EFFORT,
        reading=_HOLM,
    ),
    Claim(
        "human_robot.error_unaffected.NS",
        "human error not clearly affected, NS",
        PBound((f"{_W}.human_error_deg.NS",), 0.05, below=False),
        "p > 0.05",
        _F4A,
        HR_NS_EFFORT,
        reading=_HOLM,
    ),
    # The sentence covers both sharp-robot conditions; only SN's half follows from the
    # design (HIC is SOIE's SN impedance), so the two halves are two claims.
    Claim(
        "human_robot.sharp_robot_similar.SN",
        "sharp robot: error and effort similar, SN",
        PBound(tuple(f"{_W}.{m}.SN" for m in ("human_error_deg", "effort_Nm")), 0.05, below=False),
        "p > 0.05 (error, effort; SN)",
        _F4A,
        HR_SHARP_SIMILAR,
        reading="the human error and effort in SN; " + _HOLM,
        by_design="HIC is SOIE's SN impedance: in SN the two controllers are one",
    ),
    Claim(
        "human_robot.sharp_robot_similar.SS",
        "sharp robot: error and effort similar, SS",
        PBound(tuple(f"{_W}.{m}.SS" for m in ("human_error_deg", "effort_Nm")), 0.05, below=False),
        "p > 0.05 (error, effort; SS)",
        _F4A,
        HR_SHARP_SIMILAR,
        reading="the human error and effort in SS, where HIC (SOIE's SN impedance) differs "
        "from SOIE's; " + _HOLM,
    ),
)


# The same claims on the time-domain human-human experiment (docs/humans.md).
_CLAIMS += tuple(
    retarget(
        c,
        {_HHP: "human_human_dyad.pattern", _HHE: "human_human_dyad.error_pattern"},
        key=c.key.replace("human_human.", "human_human_dyad."),
        title=f"{c.title} (time-domain dyad)",
        reading="simulated pairs of sensing humans on the 1 kHz Hi5 (22; 4 with --quick)"
        + (f"; {c.reading}" if c.reading else ""),
    )
    for c in _CLAIMS
    if c.key.startswith(("human_human.cocontraction_", "human_human.error_rises"))
)
#: Every claim soie measures, by key, in the order of the paper's sections.
CLAIMS: Mapping[str, Claim] = _register(_CLAIMS)


def _unknown(key: str, kind: str, known: Mapping[str, object]) -> InputError:
    return InputError(f"the paper has no {kind} {key!r}: choose from {', '.join(known)}")


def value(key: str) -> float:
    """The number the paper reports under ``key``.

    Parameters
    ----------
    key : str
        A key of :data:`VALUES`.

    Returns
    -------
    float
        The value, in the unit of its :class:`PaperValue` (an ``int`` for counts).

    Raises
    ------
    InputError
        If the paper reports no such value.
    """
    if key not in VALUES:
        raise _unknown(key, "value", VALUES)
    return VALUES[key].value


def values(prefix: str) -> dict[str, float]:
    """The numbers under a dotted prefix, keyed by the rest of their key, in the paper's order.

    ``values("robot_robot.pearson_r")`` is ``{"soie": 0.89, "high": 0.14, "low": 0.53}``.

    Parameters
    ----------
    prefix : str
        A key prefix, without the final dot.

    Returns
    -------
    dict of str to float
        A new dict (the caller may change it).

    Raises
    ------
    InputError
        If no value has that prefix.
    """
    head = prefix + "."
    out = {k[len(head) :]: v.value for k, v in VALUES.items() if k.startswith(head)}
    if not out:
        raise InputError(f"the paper has no values under {prefix!r}")
    return out


def statement(key: str) -> str:
    """The text of the result the paper states in words under ``key``.

    Parameters
    ----------
    key : str
        A key of :data:`STATEMENTS`.

    Returns
    -------
    str
        The ``text`` of the :class:`PaperStatement`.

    Raises
    ------
    InputError
        If the paper states no such result.
    """
    if key not in STATEMENTS:
        raise _unknown(key, "statement", STATEMENTS)
    return STATEMENTS[key].text
