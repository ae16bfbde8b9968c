"""soie.claims and soie.criteria: the criteria as data, the resolution rules, the evaluator."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from soie import paper
from soie.claims import (
    INDEPENDENT,
    VERDICTS,
    Claim,
    Least,
    Order,
    PBound,
    Sign,
    Within,
    evaluate,
    evaluate_cases,
    summarise,
    verdict_mark,
    verdict_word,
)
from soie.criteria import gap_verdict, standard_error


def test_sign_needs_its_contrast_beyond_two_se() -> None:
    # 0.2 +- 0.05: 4 SE in the stated direction; held. Reversed sign: failed.
    assert evaluate(Sign("a"), {"a": 0.2, "a:se": 0.05}).verdict == "held"
    assert evaluate(Sign("a"), {"a": -0.2, "a:se": 0.05}).verdict == "failed"
    v = evaluate(Sign("a", positive=False), {"a": -0.2, "a:se": 0.05})
    assert v.holds and v.measured == -0.2 and v.text == "-0.2"
    assert v.contrast == 0.2 and v.contrast_se == 0.05  # the claim's own direction
    # 1.5 SE either way: unresolved, holds None.
    v = evaluate(Sign("a"), {"a": 0.075, "a:se": 0.05})
    assert v.verdict == "unresolved" and v.holds is None and "within 2 SE" in v.note
    # No SE at all: unresolved, never held on the number alone.
    assert evaluate(Sign("a"), {"a": 0.2}).verdict == "unresolved"


def test_the_se_of_units_is_sd_over_root_n() -> None:
    x = np.array([1.0, 2.0, 4.0, 5.0])
    # sd (ddof 1) = sqrt(10/3), n = 4.
    assert standard_error({"a": x}, "a") == pytest.approx(math.sqrt(10 / 3) / 2)
    assert standard_error({"a": 1.0, "a_se": 0.3}, "a") == 0.3  # the summaries' spelling
    # Moves of a deterministic output: their norm.
    assert standard_error({"a": 1.0, "a:dirs": [0.3, 0.4]}, "a") == pytest.approx(0.5)


def test_order_pairs_its_units_and_judges_each_gap() -> None:
    crit = Order(("k.low", "k.soie", "k.high"), descending=False)
    base = np.array([0.0, 1.0, -1.0, 0.5])
    # Paired: every condition has low < soie < high by exactly 1, so the paired SE is 0
    # even though each value varies by far more between conditions.
    m = {"k.low": base + 1.0, "k.soie": base + 2.0, "k.high": base + 3.0}
    v = evaluate(crit, m)
    assert v.verdict == "held" and v.measured == pytest.approx(1.0) and v.contrast_se == 0.0
    assert v.text == "low 1.125 < soie 2.125 < high 3.125"
    # One gap the wrong way by far more than its SE: failed.
    m["k.low"] = base + 2.5
    assert evaluate(crit, m).verdict == "failed"
    # One gap within its 2 SE: unresolved although the other holds.
    noise = np.array([0.3, -0.3, 0.3, -0.3])
    m["k.low"] = base + 1.9 + noise
    v = evaluate(crit, m)
    assert v.verdict == "unresolved" and v.contrast == pytest.approx(0.1)
    # By magnitude: |own| > |partner| whatever their signs (independent SEs combined).
    mag = Order(("own", "partner"), magnitude=True, labels=("own", "partner"))
    assert evaluate(mag, {"own": -3.0, "own:se": 0.1, "partner": 2.0, "partner:se": 0.1}).holds
    v = evaluate(mag, {"own": -1.0, "own:se": 0.1, "partner": 2.0, "partner:se": 0.1})
    assert v.verdict == "failed" and v.contrast_se == pytest.approx(math.hypot(0.1, 0.1))
    assert mag.describe() == "|own| > |partner|"
    with pytest.raises(ValueError):
        Order(("one",))


def test_deterministic_outputs_are_paired_by_the_inputs_moved() -> None:
    # Both move together with the one input: the gap 0.1 does not move, so it holds,
    # though each value alone has an SE of 1.
    m = {"a": 1.1, "a:dirs": [1.0], "b": 1.0, "b:dirs": [1.0]}
    v = evaluate(Order(("a", "b")), m)
    assert v.verdict == "held" and v.contrast_se == 0.0
    m["b:dirs"] = [-1.0]  # opposite moves: SE of the gap 2, unresolved
    assert evaluate(Order(("a", "b")), m).verdict == "unresolved"


def test_a_gap_under_its_resolution_is_unresolved_whatever_its_se() -> None:
    # Delays of a few microseconds from a 10 ms recording: the order "holds" by 10 SE,
    # but each gap is under one sample.
    crit = Order(("d.soie", "d.high", "d.low"), descending=False)
    m = {"d.soie": -5e-6, "d.high": 3e-5, "d.low": 1.6e-4}
    m.update({f"{k}:se": 1e-7 for k in list(m)})
    assert evaluate(crit, m).verdict == "held"
    m.update({f"{k}:resolution": 0.01 for k in ("d.soie", "d.high", "d.low")})
    v = evaluate(crit, m)
    assert v.verdict == "unresolved" and "resolution" in v.note
    # A value under its resolution is never held: known only to lie within one sample of
    # 0, it cannot equal a printed number near 0 ...
    w = evaluate(Within("d.soie", 0.004, 0.005), m)
    assert w.verdict == "unresolved" and "resolution" in w.note
    # ... but it does fail against one that even the resolution cannot reach: the paper's
    # 0.24 s is at least 0.23 s from anything within one 10 ms sample of 0.
    w = evaluate(Within("d.soie", 0.24, 0.005), m)
    assert w.verdict == "failed" and "at least 0.23" in w.note
    m["d.soie:se"] = 0.2  # unless the SE is wide enough to straddle the tolerance
    assert evaluate(Within("d.soie", 0.24, 0.005), m).verdict == "unresolved"
    assert gap_verdict(0.02, 0.001, 0.01) == ("held", "")


def test_least() -> None:
    crit = Least("e.soie", ("e.low", "e.high"))
    m = {
        "e.soie": 1.0,
        "e.low": 2.0,
        "e.high": 1.5,
        **{f"e.{c}:se": 0.1 for c in ("soie", "low", "high")},
    }
    v = evaluate(crit, m)
    # gap to the least other 0.5, SE hypot(0.1, 0.1) = 0.141: 3.5 SE.
    assert v.verdict == "held" and v.measured == 0.5
    m["e.soie"] = 1.8
    assert evaluate(crit, m).verdict == "failed"
    m["e.soie"] = 1.4
    assert evaluate(crit, m).verdict == "unresolved"


def test_within_is_an_equivalence_test() -> None:
    w = Within.printed("k", "11.20")
    assert (w.value, w.tolerance) == (11.2, pytest.approx(0.005))
    assert Within.printed("k", "0.958").tolerance == pytest.approx(0.0005)
    assert Within.printed("k", "12").tolerance == 0.5
    # A deterministic value (SE 0) takes the printed tolerance as it is.
    assert evaluate(w, {"k": 11.204, "k:se": 0.0}).verdict == "held"
    assert evaluate(w, {"k": 11.21, "k:se": 0.0}).verdict == "failed"
    # |v - x| + 2 SE <= tol: held; |v - x| - 2 SE > tol: failed; between: unresolved.
    assert evaluate(w, {"k": 11.201, "k:se": 0.001}).verdict == "held"
    assert evaluate(w, {"k": 11.201, "k:se": 0.003}).verdict == "unresolved"
    assert evaluate(w, {"k": 11.3, "k:se": 0.003}).verdict == "failed"
    assert evaluate(w, {"k": 11.3, "k:se": 0.1}).verdict == "unresolved"


def test_p_bounds_floors_and_similarity() -> None:
    sig = PBound(("p1", "p2"), 0.001)
    assert evaluate(sig, {"p1": 1e-5, "p2": 1e-4}).verdict == "held"
    v = evaluate(sig, {"p1": 1e-5, "p2": 0.01})
    assert v.verdict == "failed" and v.measured == 0.01  # the p value nearest the bound
    # A design whose smallest p is 0.00195 cannot show p < 0.001: not testable.
    v = evaluate(sig, {"p1": 0.00195, "p2": 0.00195, "p1:floor": 0.00195, "p2:floor": 0.00195})
    assert v.verdict == "not_testable" and "0.00195" in v.note and v.holds is None
    # p > 0.05 is no evidence of similarity: unresolved without a margin ...
    similar = PBound(("p",), 0.05, below=False)
    assert evaluate(similar, {"p": 0.4}).verdict == "unresolved"
    # ... while p below the bound is a difference: "similar" fails, p judged as it is.
    assert evaluate(similar, {"p": 0.01}).verdict == "failed"
    # ... and an equivalence test on the paired difference with one.
    eq = PBound(("p",), 0.05, below=False, margin=0.5, effects=("d",))
    assert evaluate(eq, {"p": 0.4, "d": 0.1, "d:se": 0.1}).verdict == "held"
    assert evaluate(eq, {"p": 0.4, "d": 0.9, "d:se": 0.1}).verdict == "failed"
    assert evaluate(eq, {"p": 0.4, "d": 0.4, "d:se": 0.1}).verdict == "unresolved"


@pytest.mark.parametrize(
    "crit",
    [Sign("a"), Sign("a", False), Order(("a", "b")), Least("a", ("b",)), Within("a", 0, 1e9)],
)
def test_nan_is_never_held(crit) -> None:
    m = {"a": math.nan, "b": math.nan, "a:se": 0.1, "b:se": 0.1}
    assert evaluate(crit, m).verdict == "unresolved"
    assert evaluate(PBound(("a",), 0.05), {"a": None}).verdict == "unresolved"


def test_flags_make_a_verdict_unresolved_with_their_reason() -> None:
    m = {"k": 5.0, "k:se": 0.1}
    assert evaluate(Sign("k"), m).verdict == "held"
    v = evaluate(Sign("k"), {**m, "k:degenerate": 1.0})
    assert v.verdict == "unresolved" and "degenerate" in v.note
    v = evaluate(Sign("k"), {**m, "k:at_bound": 1.0})
    assert v.verdict == "unresolved" and "bound" in v.note


def test_a_missing_measurement_is_named() -> None:
    with pytest.raises(KeyError, match="no measured value 'b'"):
        evaluate(Least("a", ("b",)), {"a": 1.0})


def test_words_and_marks_are_distinct() -> None:
    assert (verdict_word(True), verdict_word(False)) == ("holds", "fails")
    assert (verdict_mark(True), verdict_mark(False)) == ("✓", "✗")
    assert len({verdict_mark(v) for v in VERDICTS}) == 6
    assert len({verdict_word(v) for v in VERDICTS}) == 6
    assert verdict_word(None) == "not modelled" and verdict_mark(None) == "–"
    with pytest.raises(ValueError):
        verdict_word("maybe")


def _claim(key: str, crit, **kw) -> Claim:
    return Claim(key, key, crit, "p", "src", "A sentence.", **kw)


# A fixture of every kind of row, each with its numbers (gaps, SEs, resolutions).
_KINDS = {
    "sign": (Sign("x.a"), {"x.a": 0.3, "x.a:se": 0.1}),
    "ordering": (
        Order(("x.a", "x.b", "x.c")),
        {
            "x.a": np.array([3.0, 3.2, 2.9]),
            "x.b": np.array([2.0, 2.1, 1.8]),
            "x.c": np.array([1.0, 0.9, 1.1]),
        },
    ),
    "lowest": (Least("x.a", ("x.b",)), {"x.a": 1.0, "x.a:se": 0.05, "x.b": 1.3, "x.b:se": 0.05}),
    "value": (Within("x.a", 2.0, 0.5), {"x.a": 2.1, "x.a:se": 0.1}),
    "p-bound": (PBound(("x.p",), 0.05), {"x.p": 0.01, "x.p:floor": 0.002}),
}


@pytest.mark.parametrize("kind", sorted(_KINDS))
def test_every_held_row_has_its_gap_beyond_two_se(kind: str) -> None:
    crit, m = _KINDS[kind]
    (row,) = evaluate_cases([_claim("x.k", crit)], {("paper", ""): m})
    assert row["kind"] == kind and row["verdict"] == "held" and row["holds"] is True
    if kind == "p-bound":
        assert row["measured"] < 0.05 and row["contrast"] > 0
    elif kind == "value":
        # Equivalence: |v - x| + 2 SE within the tolerance.
        assert 0.5 - row["contrast"] + 2 * row["contrast_se"] <= 0.5
    else:
        assert row["contrast"] > 2 * row["contrast_se"]
    # Widen the SE and the same numbers are unresolved.
    wide = {k: v for k, v in m.items()}
    for k in [k for k in m if ":" not in k]:
        if isinstance(m[k], np.ndarray):
            wide[k] = m[k].mean() + 40 * (m[k] - m[k].mean())
        else:
            wide[f"{k}:se"] = 10 * float(m.get(f"{k}:se", 0.1))
    if kind == "p-bound":
        wide["x.p:floor"] = 0.06  # a design that cannot reach the bound
        assert evaluate(crit, wide).verdict == "not_testable"
    else:
        assert evaluate(crit, wide).verdict == "unresolved", kind


def test_rows_carry_the_verdict_contrast_and_robustness() -> None:
    claims = [_claim("x.a", Sign("x.a")), _claim("y.b", Sign("y.b", False))]
    cases = {
        ("paper", ""): {"x.a": 1.0, "x.a:se": 0.1, "y.b": -1.0, "y.b:se": 0.1},
        ("paper", "markov"): {"y.b": 1.0, "y.b:se": 0.1},
        ("plant", ""): {"x.a": -1.0, "x.a:se": 0.1, "y.b": -1.0, "y.b:se": 0.1},
        ("plant", "markov"): {"y.b": -1.0, "y.b:se": 0.1},
    }
    rows = evaluate_cases(claims, cases)
    got = [(r["claim"], r["reading"], r["verdict"], r["robust"], r["depends_on"]) for r in rows]
    assert got == [
        ("x.a", "paper", "held", True, []),
        ("x.a", "plant", "failed", True, []),
        # Held under white, failed under markov: not robust, and it says on what.
        ("y.b", "paper", "held", False, ["markov"]),
        ("y.b", "plant", "held", True, []),
    ]
    assert rows[2]["verdicts"] == {"": "held", "markov": "failed"}
    assert rows[2]["holds"] is True and rows[2]["contrast"] == 1.0
    s = summarise(rows)
    # The non-robust held claim is not counted as held.
    assert s["paper"]["held"] == 1 and s["paper"]["held_not_robust"] == 1
    assert s["paper"]["not_robust"] == ["y.b"]
    assert s["plant"]["held"] == 1 and s["plant"]["failed"] == 1
    with pytest.raises(KeyError, match=r"claim 'z\.c': reading 'paper' has no default case"):
        evaluate_cases([_claim("z.c", Sign("z.c"))], cases)


def test_summary_counts_each_claim_once_and_the_independent_ones_apart() -> None:
    claims = [
        _claim("x.a", Sign("x.a")),
        _claim("d.e", Sign("d.e")),  # an experiment that does not use the reading
        _claim("x.f", Sign("x.a"), by_design="the design fixes it"),
        _claim("h.p", PBound(("h.p",), 0.001)),
    ]
    dyad = {"d.e": 0.5, "d.e:se": 0.1}
    base = {"x.a": 1.0, "x.a:se": 0.1, "h.p": 0.002, "h.p:floor": 0.00195}
    cases = {
        ("paper", ""): base,
        ("paper", "no_hand"): {"x.a": 2.0, "x.a:se": 0.1},
        ("plant", ""): base,
        (INDEPENDENT, ""): dyad,
        (INDEPENDENT, "markov"): {"d.e": 0.1, "d.e:se": 0.1},
    }
    rows = evaluate_cases(claims, cases, independent=["d"], unmodelled=[("plant", "h")])
    assert [(r["claim"], r["reading"]) for r in rows] == [
        ("x.a", "paper"),
        ("x.a", "plant"),
        ("d.e", INDEPENDENT),
        ("x.f", "paper"),
        ("x.f", "plant"),
        ("h.p", "paper"),
        ("h.p", "plant"),
    ]
    s = summarise(rows)
    assert set(s) == {"paper", "plant", INDEPENDENT}
    for r in ("paper", "plant"):
        c = s[r]
        assert c["claims"] == 3
        assert c["held"] + c["held_not_robust"] + sum(c[v] for v in VERDICTS[1:]) == 3
    assert s["paper"]["by_design"] == 1 and s["paper"]["not_testable"] == 1
    assert s["plant"]["not_modelled"] == 1
    # Held under white, unresolved under markov (0.1 +- 0.1): counted once, not robust.
    assert s[INDEPENDENT] == {**s[INDEPENDENT], "claims": 1, "held": 0, "held_not_robust": 1}


def test_by_design_keeps_its_numbers() -> None:
    c = _claim("x.a", Sign("x.a"), by_design="low and high are the map's extremes")
    v = evaluate(c, {"x.a": 1.0, "x.a:se": 0.1})
    assert v.verdict == "by_design" and v.contrast == 1.0 and v.holds is None
    assert v.note == "low and high are the map's extremes"


def test_the_by_design_claims_of_the_paper_each_give_a_reason() -> None:
    marked = {k: c.by_design for k, c in paper.CLAIMS.items() if c.by_design}
    assert set(marked) == {"robot_robot.effort_order", "human_robot.sharp_robot_similar.SN"}
    assert all(len(reason.splitlines()) == 1 and reason for reason in marked.values())


# ------------------------------------------------------------------------- soie.paper.CLAIMS


def test_claims_cover_the_issue_list() -> None:
    keys = set(paper.CLAIMS)
    for must in (
        *(f"human_robot.stiffness.{c}" for c in ("SN", "SS", "NS", "NN")),
        "human_robot.stiffness_order",
        "map.stiffness_falls_with_own_noise",
        "map.stiffness_rises_with_partner_noise",
        "map.own_effect_larger",
        "robot_robot.effort_order",
        "robot_robot.error_lowest",
        "robot_robot.r_order",
        "robot_robot.snr_order",
        "robot_robot.delay_order",
        "robot_robot.error_diff_r.low",
        "robot_robot.error_diff_r.high",
        "human_human.cocontraction_falls_with_own_noise",
        "human_human.cocontraction_rises_with_partner_noise",
        "human_human.cocontraction_own_effect_larger",
        "human_human.error_rises_with_own_noise",
        "human_human.error_rises_with_partner_noise",
        "human_robot.robot_error_lower.NS",
        "human_robot.robot_error_lower.NN",
        "human_robot.cost_lower.NS",
        "human_robot.cost_lower.NN",
        "human_robot.effort_lower.NS",
        "human_robot.sharp_robot_similar.SN",
        "human_robot.sharp_robot_similar.SS",
    ):
        assert must in keys, must


@pytest.mark.parametrize("key", sorted(paper.CLAIMS))
def test_each_claim_quotes_its_sentence_and_states_its_criterion(key: str) -> None:
    c = paper.CLAIMS[key]
    assert c.key == key and c.title and c.paper and c.source and c.sentence.endswith(".")
    assert re.fullmatch(
        r"(map|robot_robot|human_human|human_human_dyad|human_robot)(\.\w+)+", key
    ), key
    assert c.criterion.describe() and c.criterion.kind
    assert all(k.startswith(c.experiment + ".") for k in c.keys), (key, c.keys)
    if isinstance(c.criterion, Within):
        # A printed number of the sentence, with half its last digit as the tolerance.
        assert c.paper.split()[0] in c.sentence
        assert c.paper_value == c.criterion.value
        assert c.criterion.tolerance in (0.5, 0.05, 0.005, 0.0005)
    if isinstance(c.criterion, PBound):
        # The paper's own bound, or (where it prints a p value) a bound the reading states.
        bound = f"{c.criterion.bound:g}"
        spaced = c.sentence.replace("p<", "p < ").replace("p>", "p > ")
        assert f"p {'<' if c.criterion.below else '>'} {bound}" in spaced or bound in c.reading


def test_claims_are_frozen_and_share_the_key_space() -> None:
    c = paper.CLAIMS["robot_robot.effort_order"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.key = "x"  # type: ignore[misc]
    with pytest.raises(TypeError):
        paper.CLAIMS["x"] = c  # type: ignore[index]
    assert not set(paper.CLAIMS) & (set(paper.VALUES) | set(paper.STATEMENTS))
