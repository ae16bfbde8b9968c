"""soie claims: the measured dict, reproduce's verdicts, the README and docs/claims.csv."""

from __future__ import annotations

import copy
import json
import re
from pathlib import Path

import numpy as np
import pytest

from soie import paper
from soie.claims import evaluate_cases, summarise
from soie.cli import main
from soie.readings import READINGS
from soie.report.claims import (
    COLUMNS,
    UNMODELLED,
    VARIANTS,
    case_ids,
    claims_table,
    flatten,
    part_verdicts,
    run_claims,
)
from soie.report.readme import BEGIN, END, read_claims, readme_section, section_of

ROOT = Path(__file__).resolve().parents[2]
FIXTURE = Path(__file__).with_name("data") / "measured_quick.json"
COMMITTED = ROOT / "docs" / "claims.csv"
README = ROOT / "README.md"


def _cases() -> dict[tuple[str, str], dict[str, float]]:
    """The measured values of a real `soie claims --quick` run (paper reading), by case."""
    raw = json.loads(FIXTURE.read_text())
    out = {}
    for name, values in raw.items():
        reading, _, variant = name.partition("/")
        out[(reading, variant)] = {k: (np.nan if v is None else v) for k, v in values.items()}
    return out


def _verdict(rows, claim: str, reading: str = "paper", variant: str = "") -> bool:
    (row,) = [
        r
        for r in rows
        if r["claim"] == claim and r["reading"] == reading and r["variant"] == variant
    ]
    return row["holds"]


def test_flatten_keeps_numbers_only() -> None:
    tree = {"a": {"b": 1, "c": True, "d": "text", "e": [1, 2], "f": None}, "g": np.float64(2)}
    got = flatten(tree, "p")
    assert got.keys() == {"p.a.b", "p.a.f", "p.g"}
    assert got["p.a.b"] == 1.0 and np.isnan(got["p.a.f"]) and got["p.g"] == 2.0


def test_editing_one_measured_value_flips_its_verdict_and_no_other() -> None:
    cases = _cases()
    claims = list(paper.CLAIMS.values())
    before = evaluate_cases(claims, cases, unmodelled=UNMODELLED)
    assert _verdict(before, "robot_robot.effort_order", variant="hand") is True
    edited = copy.deepcopy(cases)
    hand = edited[("paper", "hand")]
    hand["robot_robot.effort_rms_Nm.low"] = hand["robot_robot.effort_rms_Nm.soie"] + 0.01
    after = evaluate_cases(claims, edited, unmodelled=UNMODELLED)
    assert _verdict(after, "robot_robot.effort_order", variant="hand") is False
    changed = [(a["claim"], a["variant"]) for a, b in zip(before, after, strict=True) if a != b]
    assert changed == [("robot_robot.effort_order", "hand")]
    # The counts follow.
    assert summarise(after)["paper"]["held"] == summarise(before)["paper"]["held"] - 1


def test_the_report_takes_its_verdict_from_the_evaluation(tmp_path, monkeypatch) -> None:
    """soie reproduce's map part: the note of a row flips with one value of its summary."""
    import soie.report.claims as rc
    from soie.impedance_map import impedance_map
    from soie.report.reproduce import reproduce

    small = impedance_map(np.arange(2.0), np.arange(2.0))
    summary = {"own_effect_Nm_per_rad": -20.0, "partner_effect_Nm_per_rad": 10.0}
    row = "| own noise has the larger effect on stiffness |"

    def note(md: str) -> str:
        (line,) = [x for x in md.splitlines() if x.startswith(row)]
        return line.rstrip(" |").rsplit("|", 1)[1].strip()

    for partner, expected in ((10.0, "holds"), (30.0, "fails")):
        fake = {**summary, "partner_effect_Nm_per_rad": partner}
        monkeypatch.setattr(rc, "map_summary", lambda reading, f=fake: (small, f))
        out = tmp_path / f"p{partner:g}"
        reproduce(out, quick=True, parts=("map",), progress=False)
        assert note((out / "results.md").read_text()) == expected
        verdicts = {c.key: v for c, v in part_verdicts("map", fake)}
        assert verdicts["map.own_effect_larger"].holds is (expected == "holds")


#: Phrases that state a verdict about the paper. Verdicts come from soie.claims only.
VERDICT_PHRASES = [
    r"\breproduc(ed|es)\b",
    r"\bnot reproduc",
    r"\bsame (direction|order|ordering|sign)\b",
    r"\bdiffers\b",
    r"\beffect is larger\b",
    r"\bis larger in\b",
    r"\bas (in )?the paper\b",
    r"\b(agrees|disagrees) with\b",
    r"\bconsistent with the paper\b",
    r"\bmoves (away|towards)\b",
    r"[\"'](fails|yes|no|same|holds)[\"']\s*(if|else)\b",
    r"\bif\b[^\n]*\belse\s+[\"'](fails|no|differs)[\"']",
]


def test_no_string_in_report_states_a_verdict() -> None:
    found = []
    for path in sorted((ROOT / "src" / "soie" / "report").glob("*.py")):
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            for pat in VERDICT_PHRASES:
                if re.search(pat, line, flags=re.IGNORECASE):
                    found.append(f"{path.name}:{n}: {line.strip()}")
    assert found == []


def test_the_verdict_phrases_catch_what_report_used_to_type() -> None:
    for old in (
        '"reproduced",',
        '"same direction" if dj[c] < 0 else "differs",',
        'f"directions as the paper; the {larger} effect is larger in the model"',
        '"yes" if pat["falls_with_own_noise"] else "no",',
        '"moves away from the paper"',
    ):
        assert any(re.search(p, old, flags=re.IGNORECASE) for p in VERDICT_PHRASES), old


# ------------------------------------------------------------------ the committed claims file


def test_committed_file_has_the_rows_a_run_gives() -> None:
    table = read_claims(COMMITTED)
    assert list(table.columns) == list(COLUMNS)
    got = list(zip(table["claim"], table["reading"], table["variant"], strict=True))
    assert got == case_ids(reading_names=READINGS, variants=VARIANTS)
    # Each row's criterion and paper text are today's claims'.
    for r in table.to_dict(orient="records"):
        c = paper.CLAIMS[r["claim"]]
        assert (r["criterion"], r["paper"], r["title"]) == (
            c.criterion.describe(),
            c.paper,
            c.title,
        )
        if (r["reading"], c.experiment) in UNMODELLED:
            assert r["holds"] is None


def test_readme_section_is_generated_from_the_committed_file() -> None:
    text = README.read_text(encoding="utf-8")
    assert text.count(BEGIN) == 1 and text.count(END) == 1
    validate = ROOT / "docs" / "claims_validate.json"
    figures = json.loads(validate.read_text()) if validate.is_file() else None
    expected = readme_section(read_claims(COMMITTED), validate=figures)
    assert section_of(text) == expected, (
        "README.md and docs/claims.csv disagree: run "
        "`soie claims --from docs/claims.csv --readme README.md "
        "--validate docs/claims_validate.json`"
    )


def test_claims_cli_reads_a_table_and_rewrites_a_readme(tmp_path, capsys) -> None:
    readme = tmp_path / "README.md"
    readme.write_text(f"# x\n\n{BEGIN}\nold\n{END}\n\ntail\n", encoding="utf-8")
    rc = main(["claims", "--from", str(COMMITTED), "--readme", str(readme), "--json"])
    assert rc == 0
    payload = json.loads(capsys.readouterr().out)
    assert set(payload) == {"claims", "summary"}
    assert set(payload["summary"]) == set(READINGS)
    text = readme.read_text(encoding="utf-8")
    assert "old" not in text and text.endswith(f"{END}\n\ntail\n")
    assert "| claim | paper |" in text


def test_claims_cli_needs_a_source(capsys) -> None:
    assert main(["claims"]) == 2
    assert "give --out DIR" in capsys.readouterr().err


def test_matrix_figure_has_a_cell_per_row() -> None:
    from soie.figures.claims import matrix_figure

    table = read_claims(COMMITTED)
    fig = matrix_figure(table)
    ax = fig.axes[0]
    assert len(ax.patches) == len(table)
    assert len(ax.get_xticklabels()) == len(READINGS)


def test_a_run_writes_every_output(tmp_path, monkeypatch) -> None:
    """run_claims through the CLI on the fixture's measurements (the experiments stubbed)."""
    import soie.report.claims as rc

    cases = _cases()
    monkeypatch.setattr(
        rc, "measure", lambda names, **kw: ({k: v for k, v in cases.items()}, {"stub": 0.0})
    )
    rc_ = main(["claims", "--out", str(tmp_path), "--reading", "paper", "--json"])
    assert rc_ == 0
    for name in ("claims.csv", "claims.parquet", "claims_matrix.png", "claims.json"):
        assert (tmp_path / name).is_file(), name
    table = read_claims(tmp_path / "claims.parquet")
    assert list(zip(table["claim"], table["reading"], table["variant"], strict=True)) == (
        case_ids(reading_names=("paper",))
    )
    assert (
        table["holds"].tolist() == claims_table(table.to_dict(orient="records"))["holds"].tolist()
    )


@pytest.mark.slow
def test_a_quick_run_has_the_committed_claim_ids(tmp_path) -> None:
    r = run_claims(quick=True)
    got = list(zip(r.table["claim"], r.table["reading"], r.table["variant"], strict=True))
    table = read_claims(COMMITTED)
    assert got == list(zip(table["claim"], table["reading"], table["variant"], strict=True))
