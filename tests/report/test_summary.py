"""The report's first screen counts the claims table's verdicts and quotes its sections."""

from __future__ import annotations

from pathlib import Path

from soie.report.html import Comparison, ReportSection, render_report
from soie.report.summary import reading_verdicts, summary_of


def test_counts_come_from_the_verdict_column_and_split_by_experiment() -> None:
    rows = [
        {"reading": "paper", "experiment": "map", "verdict": "held", "holds": True},
        {"reading": "paper", "experiment": "map", "verdict": "failed", "holds": False},
        {"reading": "paper", "experiment": "robot_robot", "verdict": "unresolved", "holds": None},
        {"reading": "paper", "experiment": "robot_robot", "verdict": "held", "holds": True},
        {"reading": "dyad", "experiment": "human_human", "verdict": "not_modelled"},
    ]
    v = reading_verdicts(rows)
    assert list(v) == ["paper", "dyad"]
    assert v["paper"].startswith("2 held, 1 failed, 1 unresolved")
    assert "(of 4 rows)" in v["paper"]
    # Unresolved rows are not "decided": robot-robot has 1 held of 1 decided.
    assert "the impedance map 1 of 2; robot-robot 1 of 1." in v["paper"]
    assert v["dyad"] == "1 not modelled (of 1 rows)."


def test_an_older_table_with_holds_only_is_read_too() -> None:
    rows = [
        {"reading": "plant", "experiment": "map", "holds": True},
        {"reading": "plant", "experiment": "map", "holds": False},
        {"reading": "plant", "experiment": "map", "holds": None},
        {"reading": "plant", "experiment": "map", "holds": float("nan")},  # as read from CSV
    ]
    assert reading_verdicts(rows)["plant"].startswith("1 held, 1 failed, 2 not modelled")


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
