"""Tests of soie.paper: the paper's reported values, each with the sentence it comes from."""

from __future__ import annotations

import ast
import dataclasses
import re
from pathlib import Path

import pytest

import soie.paper as paper
from soie._errors import InputError

#: The paper's numbers as SPEC.md quotes them (§2 table "paper" column; §4 robot-robot and
#: human-robot paragraphs; §4 "12 participants"): the values the tests compared with before
#: they lived in soie.paper.
SPEC = {
    "human_robot.soie_stiffness_Nm_per_rad.SN": 40.93,
    "human_robot.soie_stiffness_Nm_per_rad.SS": 29.12,
    "human_robot.soie_stiffness_Nm_per_rad.NS": 8.74,
    "human_robot.soie_stiffness_Nm_per_rad.NN": 11.20,
    "human_robot.hic_stiffness_Nm_per_rad": 40.93,
    "human_robot.robot_error_reduction_deg.NS": 2.08,
    "human_robot.robot_error_reduction_deg.NN": 1.52,
    "human_robot.human_cost_p.NS": 0.024,
    "human_robot.human_cost_p.NN": 0.019,
    "human_robot.participants": 12,
    "robot_robot.pearson_r.soie": 0.89,
    "robot_robot.pearson_r.high": 0.14,
    "robot_robot.pearson_r.low": 0.53,
    "robot_robot.snr_db.soie": 6.99,
    "robot_robot.snr_db.high": -2.76,
    "robot_robot.snr_db.low": -0.57,
    "robot_robot.delay_s.soie": 0.24,
    "robot_robot.delay_s.high": 0.56,
    "robot_robot.delay_s.low": 0.64,
    "robot_robot.error_diff_vs_noise_diff_r.low": 0.958,
    "robot_robot.error_diff_vs_noise_diff_r.high": 0.956,
}

_WORDS = {"twelve": 12}


def _numbers(sentence: str) -> list[float]:
    found = [float(x) for x in re.findall(r"-?\d+(?:\.\d+)?", sentence)]
    found += [v for w, v in _WORDS.items() if w in sentence.lower()]
    return found


def test_values_are_the_numbers_spec_quotes() -> None:
    assert {k: v.value for k, v in paper.VALUES.items()} == SPEC
    # Exact: these are the printed decimals, not results of a computation.
    assert paper.value("human_robot.soie_stiffness_Nm_per_rad.NN") == 11.20
    assert isinstance(paper.value("human_robot.participants"), int)


@pytest.mark.parametrize("key", sorted(paper.VALUES))
def test_each_value_is_printed_in_its_sentence(key: str) -> None:
    v = paper.VALUES[key]
    assert v.key == key
    assert v.value in _numbers(v.sentence), (key, v.sentence)
    assert v.source and v.sentence.endswith(".")
    assert v.unit in ("", "Nm/rad", "deg", "dB", "s")


@pytest.mark.parametrize("key", sorted(paper.STATEMENTS))
def test_each_statement_quotes_a_sentence(key: str) -> None:
    s = paper.STATEMENTS[key]
    assert s.key == key and s.text and s.source and s.sentence.endswith(".")
    assert paper.statement(key) == s.text
    # A p bound in soie's words is the paper's own bound.
    for bound in re.findall(r"p [<>] [\d.]+", s.text):
        assert bound.replace(" ", "") in s.sentence.replace(" ", ""), (key, bound)


def test_values_under_a_prefix_keep_the_paper_order() -> None:
    assert paper.values("robot_robot.pearson_r") == {"soie": 0.89, "high": 0.14, "low": 0.53}
    assert list(paper.values("human_robot.soie_stiffness_Nm_per_rad")) == [
        "SN",
        "SS",
        "NS",
        "NN",
    ]
    assert list(paper.values("robot_robot.error_diff_vs_noise_diff_r")) == ["low", "high"]
    # A new dict each time: changing it changes nothing in soie.paper.
    d = paper.values("robot_robot.snr_db")
    d["soie"] = 0.0
    assert paper.value("robot_robot.snr_db.soie") == 6.99


def test_entries_are_frozen_and_keys_are_one_space() -> None:
    v = paper.VALUES["robot_robot.delay_s.soie"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        v.value = 0.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        paper.VALUES["x"] = v  # type: ignore[index]
    assert not set(paper.VALUES) & set(paper.STATEMENTS)
    for key in (*paper.VALUES, *paper.STATEMENTS):
        assert re.fullmatch(r"(robot_robot|human_robot)(\.\w+)+", key), key


def test_unknown_keys_say_what_exists() -> None:
    with pytest.raises(InputError, match=r"no value 'robot_robot\.r'.*pearson_r"):
        paper.value("robot_robot.r")
    with pytest.raises(InputError, match="no values under 'human_human'"):
        paper.values("human_human")
    with pytest.raises(InputError, match="no statement 'x'"):
        paper.statement("x")


def test_paper_is_core_it_imports_only_private_helpers() -> None:
    import soie.claims
    import soie.criteria
    import soie.verdicts

    tree = ast.parse(Path(soie.claims.__file__).read_text(encoding="utf-8"))
    assert [
        n.module
        for n in ast.walk(tree)
        if isinstance(n, ast.ImportFrom) and (n.module or "")[:4] == "soie"
    ] == ["soie.criteria"], "soie.claims imports nothing of soie but its criteria"
    tree = ast.parse(Path(soie.verdicts.__file__).read_text(encoding="utf-8"))
    assert not [
        n
        for n in ast.walk(tree)
        if isinstance(n, ast.ImportFrom) and (n.module or "")[:4] == "soie"
    ], "soie.verdicts imports nothing of soie"
    tree = ast.parse(Path(soie.criteria.__file__).read_text(encoding="utf-8"))
    assert [
        n.module
        for n in ast.walk(tree)
        if isinstance(n, ast.ImportFrom) and (n.module or "")[:4] == "soie"
    ] == ["soie.verdicts"], "soie.criteria imports nothing of soie but the verdict rules"
    tree = ast.parse(Path(paper.__file__).read_text(encoding="utf-8"))
    imported = {
        n.module
        for n in ast.walk(tree)
        if isinstance(n, ast.ImportFrom) and n.module and n.module.startswith("soie")
    }
    imported |= {
        a.name
        for n in ast.walk(tree)
        if isinstance(n, ast.Import)
        for a in n.names
        if a.name.startswith("soie")
    }
    # The quoted sentences and the criteria of the claims are core modules too.
    assert imported <= {"soie._errors", "soie.paper_entries", "soie._sentences", "soie.claims"}


def test_entry_classes_live_in_their_public_module() -> None:
    # No __module__ reassignment: the classes say where they are defined.
    from soie import paper_entries

    assert paper.PaperValue is paper_entries.PaperValue
    assert paper.PaperValue.__module__ == "soie.paper_entries"
    assert paper.PaperStatement.__module__ == "soie.paper_entries"
    assert "__module__" not in Path(paper.__file__).read_text(encoding="utf-8")
