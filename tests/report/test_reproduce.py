"""soie.report.reproduce compares with the paper's values of soie.paper."""

from __future__ import annotations

import json
from pathlib import Path

from soie import paper
from soie.report.reproduce import PAPER, reproduce


def test_paper_block_is_soie_paper_in_the_report_layout() -> None:
    assert PAPER == {
        "soie_stiffness_Nm_per_rad": {"SN": 40.93, "SS": 29.12, "NS": 8.74, "NN": 11.20},
        "robot_robot": {
            "pearson_r": paper.values("robot_robot.pearson_r"),
            "snr_db": paper.values("robot_robot.snr_db"),
            "delay_s": paper.values("robot_robot.delay_s"),
            "error_diff_vs_noise_diff_r": {"low": 0.958, "high": 0.956},
        },
        "human_robot": {
            "robot_error_reduction_deg": {"NS": 2.08, "NN": 1.52},
            "human_cost_p": paper.values("human_robot.human_cost_p"),
        },
    }


def test_map_part_sets_the_paper_beside_soie(tmp_path: Path) -> None:
    reproduce(tmp_path, quick=True, parts=("map",), progress=False)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["paper"] == PAPER
    md = (tmp_path / "results.md").read_text()
    # The paper's column is the claim's paper text; the note is the evaluator's verdict.
    from soie.claims import verdict_word
    from soie.report.claims import part_measures, part_verdicts

    extra = part_measures("map", "paper", summary["map"], quick=True)
    verdicts = part_verdicts("map", summary["map"], measured=extra)
    assert [c.key for c, _ in verdicts] == [
        "map.stiffness_falls_with_own_noise",
        "map.stiffness_rises_with_partner_noise",
        "map.own_effect_larger",
    ]
    for c, v in verdicts:
        text = v.text.replace("|", "\\|")
        assert f"| {c.title} | {c.paper} | {text} | {verdict_word(v.verdict)} |" in md
