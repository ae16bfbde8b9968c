"""The report's first screen counts the claims table's verdicts and quotes its sections."""

from __future__ import annotations

from pathlib import Path

from soie.report.html import Comparison, ReportSection, render_report
from soie.report.summary import reading_verdicts, summary_of


def test_counts_come_from_the_verdict_column_and_split_by_experiment() -> None:
    def row(claim: str, reading: str, exp: str, verdict: str, robust: bool = True) -> dict:
        return {
            "claim": claim,
            "reading": reading,
            "experiment": exp,
            "verdict": verdict,
            "robust": robust,
        }

    rows = [
        row("a", "paper", "map", "held"),
        row("b", "paper", "map", "failed"),
        row("c", "paper", "robot_robot", "unresolved"),
        row("d", "paper", "robot_robot", "held"),
        row("e", "paper", "robot_robot", "held", robust=False),
        row("f", "dyad", "human_human", "not_modelled"),
        row("g", "any", "human_human_dyad", "held"),
    ]
    v = reading_verdicts(rows)
    assert list(v) == ["paper", "dyad", "any"]
    assert v["paper"].startswith("2 held, 1 held but not robust, 1 failed, 1 unresolved")
    assert "(of 5 claims)" in v["paper"]
    # Unresolved rows are not decided; a held claim that is not robust is decided, not held.
    assert "the impedance map 1 of 2; robot-robot 1 of 2." in v["paper"]
    assert v["dyad"] == "1 not modelled (of 1 claims)."
    assert v["any"].startswith("1 held (of 1 claims).")


def test_an_older_table_with_holds_only_is_read_too() -> None:
    rows = [
        {"claim": "a", "reading": "plant", "experiment": "map", "holds": True},
        {"claim": "b", "reading": "plant", "experiment": "map", "holds": False},
        {"claim": "c", "reading": "plant", "experiment": "map", "holds": None},
    ]
    assert reading_verdicts(rows)["plant"].startswith("1 held, 1 failed, 1 not modelled")


def test_thumbnails_quote_printed_values_and_link_their_sections(tmp_path: Path) -> None:
    png = tmp_path / "f.png"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(100))
    hr = ReportSection(
        title="Human-robot",
        comparisons=[
            Comparison("p claim", "p < 0.001", "0.002", "fails"),
            Comparison("SOIE stiffness SN", "40.93 Nm/rad", "30.79", "fails"),
            Comparison("an ordering", "(Fig. 4A)", "", ""),
        ],
        figures=[png],
        anchor="part-human_robot",
    )
    s = summary_of({"human_robot": hr}, None)
    [t] = s.thumbnails
    assert t.label == "Fig. 4" and t.anchor == "part-human_robot"
    # The p bound and the empty value are not "printed values": only the stiffness is quoted.
    assert t.caption == "SOIE stiffness SN: paper 40.93 Nm/rad, soie 30.79"
    assert s.verdicts == {} and s.matrix is None
    page = render_report([hr], title="t", meta={"seed": 0}, summary=s)
    assert "href='#part-human_robot'" in page and "id='part-human_robot'" in page
    assert "The claims part did not run" in page
    # The run's metadata is at the end.
    assert page.index("id='run'") > page.index("id='part-human_robot'")
