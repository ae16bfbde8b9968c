"""soie.claims: the criteria as data and the pure evaluator; soie.paper.CLAIMS."""

from __future__ import annotations

import dataclasses
import math
import re

import pytest

from soie import paper
from soie.claims import (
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


def test_sign() -> None:
    assert evaluate(Sign("a"), {"a": 0.2}).holds
    assert not evaluate(Sign("a"), {"a": -0.2}).holds
    v = evaluate(Sign("a", positive=False), {"a": -0.2})
    assert v.holds and v.measured == -0.2 and v.text == "-0.2"
    assert not evaluate(Sign("a"), {"a": 0.0}).holds  # a direction needs a non-zero effect


def test_order_and_its_gap() -> None:
    crit = Order(("k.low", "k.soie", "k.high"), descending=False)
    v = evaluate(crit, {"k.low": 1.0, "k.soie": 2.0, "k.high": 5.0})
    assert v.holds and v.measured == pytest.approx(1.0)
    assert v.text == "low 1 < soie 2 < high 5"
    v = evaluate(crit, {"k.low": 3.0, "k.soie": 2.0, "k.high": 5.0})
    assert not v.holds and v.measured == pytest.approx(-1.0)
    assert v.text == "low 3 > soie 2 < high 5"
    # By magnitude: |own| > |partner| whatever their signs.
    mag = Order(("own", "partner"), magnitude=True, labels=("own", "partner"))
    assert evaluate(mag, {"own": -3.0, "partner": 2.0}).holds
    assert not evaluate(mag, {"own": -1.0, "partner": 2.0}).holds
    assert mag.describe() == "|own| > |partner|"
    with pytest.raises(ValueError):
        Order(("one",))


def test_least() -> None:
    crit = Least("e.soie", ("e.low", "e.high"))
    assert evaluate(crit, {"e.soie": 1.0, "e.low": 2.0, "e.high": 1.5}).measured == 0.5
    assert not evaluate(crit, {"e.soie": 1.6, "e.low": 2.0, "e.high": 1.5}).holds


def test_within_takes_the_printed_precision() -> None:
    w = Within.printed("k", "11.20")
    assert (w.value, w.tolerance) == (11.2, pytest.approx(0.005))
    assert Within.printed("k", "0.958").tolerance == pytest.approx(0.0005)
    assert Within.printed("k", "12").tolerance == 0.5
    assert evaluate(w, {"k": 11.204}).holds
    assert not evaluate(w, {"k": 11.21}).holds


def test_p_bounds_both_ways() -> None:
    sig = PBound(("p1", "p2"), 0.001)
    assert evaluate(sig, {"p1": 1e-5, "p2": 1e-4}).holds
    v = evaluate(sig, {"p1": 1e-5, "p2": 0.01})
    assert not v.holds and v.measured == 0.01  # the p value nearest the bound
    similar = PBound(("p",), 0.05, below=False)
    assert evaluate(similar, {"p": 0.4}).holds
    assert not evaluate(similar, {"p": 0.01}).holds


@pytest.mark.parametrize(
    "crit",
    [Sign("a"), Sign("a", False), Order(("a", "b")), Least("a", ("b",)), Within("a", 0, 1e9)],
)
def test_nan_never_holds(crit) -> None:
    assert not evaluate(crit, {"a": math.nan, "b": math.nan}).holds
    assert not evaluate(PBound(("a",), 0.05), {"a": None}).holds


def test_a_missing_measurement_is_named() -> None:
    with pytest.raises(KeyError, match="no measured value 'b'"):
        evaluate(Least("a", ("b",)), {"a": 1.0})


def test_words_and_marks() -> None:
    assert (verdict_word(True), verdict_word(False)) == ("holds", "fails")
    assert (verdict_mark(True), verdict_mark(False)) == ("✓", "✗")


def _claim(key: str, crit) -> Claim:
    return Claim(key, key, crit, "p", "src", "A sentence.")


def test_cases_judge_each_claim_where_its_keys_are() -> None:
    claims = [_claim("x.a", Sign("x.a")), _claim("y.b", Sign("y.b", False))]
    cases = {
        ("paper", ""): {"x.a": 1.0},
        ("paper", "hand"): {"y.b": -1.0},
        ("paper", "no_hand"): {"y.b": 2.0},
        ("plant", ""): {"x.a": -1.0},
        ("plant", "hand"): {"y.b": -1.0},
    }
    rows = evaluate_cases(claims, cases)
    got = [(r["claim"], r["reading"], r["variant"], r["holds"]) for r in rows]
    assert got == [
        ("x.a", "paper", "", True),
        ("x.a", "plant", "", False),
        ("y.b", "paper", "hand", True),
        ("y.b", "paper", "no_hand", False),
        ("y.b", "plant", "hand", True),
    ]
    s = summarise(rows)
    assert s["paper"] == {
        "held": 2,
        "failed": 1,
        "not_modelled": 0,
        "variants": {
            "hand": {"held": 2, "failed": 0, "not_modelled": 0},
            "no_hand": {"held": 1, "failed": 1, "not_modelled": 0},
        },
    }
    assert s["plant"]["held"] == 1 and s["plant"]["failed"] == 1
    # A reading that does not model an experiment: one row, neither held nor failed.
    rows = evaluate_cases(claims, cases, unmodelled=[("plant", "y")])
    (row,) = [r for r in rows if r["claim"] == "y.b" and r["reading"] == "plant"]
    assert row["holds"] is None and row["measured_text"] == "not modelled"
    assert summarise(rows)["plant"] == {
        "held": 0,
        "failed": 1,
        "not_modelled": 1,
        "variants": {},
    }
    assert verdict_word(None) == "not modelled" and verdict_mark(None) == "–"
    with pytest.raises(KeyError, match=r"claim 'z\.c': reading 'paper' has no case with z\.c"):
        evaluate_cases([_claim("z.c", Sign("z.c"))], cases)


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
        "human_robot.sharp_robot_similar",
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
