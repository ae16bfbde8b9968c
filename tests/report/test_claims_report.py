"""soie claims: the measured dict, reproduce's verdicts, the README and docs/claims.csv."""

from __future__ import annotations

import copy
import json
import re
from pathlib import Path

import numpy as np
import pytest

from soie import paper
from soie.claims import INDEPENDENT, evaluate_cases, summarise
from soie.cli import main
from soie.readings import READINGS
from soie.report.claims import (
    COLUMNS,
    INDEPENDENT_PARTS,
    UNMODELLED,
    case_ids,
    flatten,
    part_verdicts,
    run_claims,
)
from soie.report.readme import (
    BEGIN,
    END,
    KEY_CLAIMS,
    read_claims,
    readme_section,
    readme_summary,
    section_of,
)

ROOT = Path(__file__).resolve().parents[2]
FIXTURE = Path(__file__).with_name("data") / "measured_quick.json"
COMMITTED = ROOT / "docs" / "claims.csv"
README = ROOT / "README.md"


def _value(v):
    if v is None:
        return np.nan
    return np.asarray(v, dtype=float) if isinstance(v, list) else v


def _cases() -> dict[tuple[str, str], dict]:
    """The measured values of a real `soie claims --quick` run (the paper reading and the
    reading-independent part, every variant; only the keys the claims read), by case."""
    raw = json.loads(FIXTURE.read_text())
    out = {}
    for name, values in raw.items():
        reading, _, variant = name.partition("/")
        out[(reading, variant)] = {k: _value(v) for k, v in values.items()}
    return out


def _evaluate(cases):
    return evaluate_cases(
        list(paper.CLAIMS.values()), cases, unmodelled=UNMODELLED, independent=INDEPENDENT_PARTS
    )


def _row(rows, claim: str, reading: str = "paper") -> dict:
    (row,) = [r for r in rows if r["claim"] == claim and r["reading"] == reading]
    return row


def test_flatten_keeps_numbers_only() -> None:
    tree = {"a": {"b": 1, "c": True, "d": "text", "e": [1, 2], "f": None}, "g": np.float64(2)}
    got = flatten(tree, "p")
    assert got.keys() == {"p.a.b", "p.a.f", "p.g"}
    assert got["p.a.b"] == 1.0 and np.isnan(got["p.a.f"]) and got["p.g"] == 2.0


def test_editing_one_measured_value_flips_its_verdict_and_no_other() -> None:
    cases = _cases()
    before = _evaluate(cases)
    assert _row(before, "robot_robot.error_lowest")["verdict"] == "held"
    edited = copy.deepcopy(cases)
    base = edited[("paper", "")]
    # SOIE's summed error moved above the constant low's in every condition.
    base["robot_robot.error_rms_deg.soie"] = base["robot_robot.error_rms_deg.low"] + 1.0
    after = _evaluate(edited)
    assert _row(after, "robot_robot.error_lowest")["verdict"] == "failed"
    changed = [a["claim"] for a, b in zip(before, after, strict=True) if a != b]
    assert changed == ["robot_robot.error_lowest"]
    # The counts follow.
    assert summarise(after)["paper"]["failed"] == summarise(before)["paper"]["failed"] + 1


def test_widening_the_se_of_a_fixture_makes_its_verdict_unresolved() -> None:
    cases = _cases()
    assert _row(_evaluate(cases), "human_robot.effort_lower.NS")["verdict"] == "held"
    edited = copy.deepcopy(cases)
    key = "human_robot.effort_difference_Nm.NS"
    d = edited[("paper", "")][key]
    # The same mean, the spread between participants 20 times wider.
    edited[("paper", "")][key] = d.mean() + 20 * (d - d.mean())
    row = _row(_evaluate(edited), "human_robot.effort_lower.NS")
    assert row["verdict"] == "unresolved" and row["contrast"] == pytest.approx(-d.mean())
    assert row["contrast_se"] == pytest.approx(20 * d.std(ddof=1) / np.sqrt(d.size))


def test_the_fixture_shows_the_issue_cases() -> None:
    rows = _evaluate(_cases())
    # Sub-sample delays: unresolved, never held.
    assert _row(rows, "robot_robot.delay_order")["verdict"] == "unresolved"
    # p < 0.001 with 4 participants over 4 conditions: not testable (floor 0.5).
    row = _row(rows, "human_robot.robot_error_p")
    assert row["verdict"] == "not_testable" and "0.5" in row["note"]
    # Design, not finding.
    assert _row(rows, "robot_robot.effort_order")["verdict"] == "by_design"
    assert _row(rows, "human_robot.sharp_robot_similar.SN")["verdict"] == "by_design"
    # SS is not the same controller twice: it is judged (a "similar" p claim with no margin
    # is unresolved unless a p is at or below 0.05, then failed).
    assert _row(rows, "human_robot.sharp_robot_similar.SS")["verdict"] in ("unresolved", "failed")
    # The time-domain human-human claims: one row each, reading-independent.
    dyad = [r for r in rows if r["experiment"] == "human_human_dyad"]
    assert len(dyad) == 5 and {r["reading"] for r in dyad} == {INDEPENDENT}
    # Every held row clears its 2 SE (the p-bound and value rows by their own rules).
    for r in rows:
        if r["verdict"] == "held" and r["kind"] in ("sign", "ordering", "lowest"):
            assert r["contrast"] > 2 * r["contrast_se"], r["claim"]


def test_a_claim_that_differs_between_white_and_markov_is_not_robust() -> None:
    cases = _cases()
    edited = copy.deepcopy(cases)
    key = "human_human_dyad.pattern.partner_noise_effect"
    # Under markov the partner effect reverses, well beyond its SE (the issue's -0.079 +- 0.021).
    edited[(INDEPENDENT, "markov")][key] = -0.079
    edited[(INDEPENDENT, "markov")][key + "_se"] = 0.021
    edited[(INDEPENDENT, "")][key] = 0.277
    edited[(INDEPENDENT, "")][key + "_se"] = 0.05
    row = _row(
        _evaluate(edited), "human_human_dyad.cocontraction_rises_with_partner_noise", INDEPENDENT
    )
    assert row["verdict"] == "held" and row["verdicts"]["markov"] == "failed"
    assert row["robust"] is False and row["depends_on"] == ["markov"]
    assert summarise(_evaluate(edited))[INDEPENDENT]["held_not_robust"] >= 1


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

    # The map's effects with their moves under the fitted input (paired): 10 vs 20 +- 1
    # holds by 10 SE, 30 fails.
    for partner, expected in ((10.0, "holds"), (30.0, "fails")):
        fake = {**summary, "partner_effect_Nm_per_rad": partner}
        monkeypatch.setattr(rc, "map_summary", lambda reading, f=fake: (small, f))
        monkeypatch.setattr(
            rc,
            "part_measures",
            lambda part, reading, s, *a, **kw: {
                "map.own_effect_Nm_per_rad:dirs": np.array([1.0]),
                "map.partner_effect_Nm_per_rad:dirs": np.array([0.0]),
            },
        )
        out = tmp_path / f"p{partner:g}"
        reproduce(out, quick=True, parts=("map",), progress=False)
        assert note((out / "results.md").read_text()) == expected
        extra = rc.part_measures("map", "paper", fake)
        verdicts = {c.key: v for c, v in part_verdicts("map", fake, measured=extra)}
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
    got = list(zip(table["claim"], table["reading"], strict=True))
    assert got == case_ids(reading_names=READINGS)
    # Each row's criterion and paper text are today's claims'.
    for r in table.to_dict(orient="records"):
        c = paper.CLAIMS[r["claim"]]
        assert (r["criterion"], r["paper"], r["title"]) == (
            c.criterion.describe(),
            c.paper,
            c.title,
        )
        if (r["reading"], c.experiment) in UNMODELLED:
            assert r["verdict"] == "not_modelled" and r["holds"] is None
        if c.by_design:
            assert r["verdict"] == "by_design"
        assert r["holds"] is {"held": True, "failed": False}.get(r["verdict"])


def test_committed_file_matches_what_todays_code_computes_cheaply() -> None:
    """The deterministic parts that take seconds: the map's effects and the human-robot
    robot gains under the one-agent readings, recomputed and compared with the file."""
    from soie.experiments.human_robot import robot_gains
    from soie.experiments.human_robot_sim import HumanRobotSettings
    from soie.report.claims import map_summary

    table = read_claims(COMMITTED)
    by = {(r["claim"], r["reading"]): r for r in table.to_dict(orient="records")}
    for reading in ("paper", "plant"):
        _, m = map_summary(reading)
        own, partner = m["own_effect_Nm_per_rad"], m["partner_effect_Nm_per_rad"]
        # The file's numbers as the run wrote them: the same bits, rtol only for the CSV.
        assert by[("map.stiffness_falls_with_own_noise", reading)]["measured"] == pytest.approx(
            own, rel=1e-12
        )
        assert by[("map.stiffness_rises_with_partner_noise", reading)]["measured"] == pytest.approx(
            partner, rel=1e-12
        )
        gains = robot_gains(HumanRobotSettings(reading=reading))
        for g in gains[gains["controller"] == "SOIE"].to_dict(orient="records"):
            row = by[(f"human_robot.stiffness.{g['condition']}", reading)]
            assert row["measured"] == pytest.approx(g["stiffness_Nm_per_rad"], rel=1e-12)


def test_readme_and_claims_page_are_generated_from_the_committed_file() -> None:
    text = README.read_text(encoding="utf-8")
    page = (ROOT / "docs" / "claims.md").read_text(encoding="utf-8")
    for t in (text, page):
        assert t.count(BEGIN) == 1 and t.count(END) == 1
    validate = ROOT / "docs" / "claims_validate.json"
    figures = json.loads(validate.read_text()) if validate.is_file() else None
    table = read_claims(COMMITTED)
    hint = (
        "run `soie claims --from docs/claims.csv --readme README.md --claims-page "
        "docs/claims.md --validate docs/claims_validate.json`"
    )
    assert section_of(page) == readme_section(table, validate=figures), hint
    assert section_of(text) == readme_summary(table), hint
    # The summary names the five main claims, each under every reading.
    for key in KEY_CLAIMS:
        title = table.loc[table["claim"] == key, "title"].iloc[0]
        assert f"| {title} |" in section_of(text), key


def test_claims_cli_reads_a_table_and_rewrites_a_readme(tmp_path, capsys) -> None:
    readme = tmp_path / "README.md"
    readme.write_text(f"# x\n\n{BEGIN}\nOLD SECTION\n{END}\n\ntail\n", encoding="utf-8")
    rc = main(["claims", "--from", str(COMMITTED), "--readme", str(readme), "--json"])
    assert rc == 0
    payload = json.loads(capsys.readouterr().out)
    assert set(payload) == {"claims", "summary"}
    assert set(payload["summary"]) == {*READINGS, INDEPENDENT}
    text = readme.read_text(encoding="utf-8")
    assert "OLD SECTION" not in text and text.endswith(f"{END}\n\ntail\n")
    assert "| claim | paper |" in text and "Marks: ✓ holds, ✗ fails, ? unresolved" in text
    # With a claims page, the page gets the full section and the README its summary.
    page = tmp_path / "claims.md"
    page.write_text(f"# claims\n\n{BEGIN}\n{END}\n", encoding="utf-8")
    argv = ["claims", "--from", str(COMMITTED), "--readme", str(readme), "--claims-page"]
    assert main([*argv, str(page)]) == 0
    full, short = section_of(page.read_text()), section_of(readme.read_text())
    assert "Marks: ✓ holds" in full and "Five of the paper's main claims" in short
    assert len(short.splitlines()) < len(full.splitlines()) / 3
    assert main(["claims", "--from", str(COMMITTED), "--claims-page", str(page)]) == 2


def test_claims_cli_needs_a_source(capsys) -> None:
    assert main(["claims"]) == 2
    assert "give --out DIR" in capsys.readouterr().err


def test_matrix_figure_has_a_cell_per_row_and_a_legend_of_six_verdicts() -> None:
    from soie.figures.claims import matrix_figure

    table = read_claims(COMMITTED)
    fig = matrix_figure(table)
    ax = fig.axes[0]
    cells = [p for p in ax.patches if p.get_width() == 1]
    assert len(cells) == len(table)
    assert len(ax.get_xticklabels()) == len(READINGS) + 1  # and the reading-independent
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[:6] == [
        "✓ holds",
        "✗ fails",
        "? unresolved",
        "◇ by design",
        "∅ not testable",
        "– not modelled",
    ]


def test_a_run_writes_every_output(tmp_path, monkeypatch, capsys) -> None:
    """run_claims through the CLI on the fixture's measurements (the experiments stubbed)."""
    import soie.report.claims as rc

    cases = _cases()
    monkeypatch.setattr(
        rc, "measure", lambda names, **kw: ({k: v for k, v in cases.items()}, {"stub": 0.0})
    )
    rc_ = main(["claims", "--out", str(tmp_path), "--reading", "paper", "--json"])
    assert rc_ == 0
    payload = json.loads(capsys.readouterr().out)
    for name in ("claims.csv", "claims.parquet", "claims_matrix.png", "claims.json"):
        assert (tmp_path / name).is_file(), name
    table = read_claims(tmp_path / "claims.parquet")
    assert list(zip(table["claim"], table["reading"], strict=True)) == case_ids(
        reading_names=("paper",)
    )
    # The saved verdicts are the evaluator's on the same measurements, computed here.
    rows = _evaluate(cases)
    assert table["verdict"].tolist() == [r["verdict"] for r in rows]
    assert table["robust"].tolist() == [r["robust"] for r in rows]
    # The JSON rows carry every key, depends_on as a list.
    row = payload["claims"][0]
    for key in ("verdict", "holds", "contrast", "contrast_se", "robust", "depends_on"):
        assert key in row, key
    assert isinstance(row["depends_on"], list)
    assert set(payload["summary"]["paper"]) >= {"held", "failed", "unresolved", "by_design"}


@pytest.mark.slow
def test_a_quick_run_has_the_committed_claim_ids(tmp_path) -> None:
    r = run_claims(quick=True)
    got = list(zip(r.table["claim"], r.table["reading"], strict=True))
    table = read_claims(COMMITTED)
    assert got == list(zip(table["claim"], table["reading"], strict=True))


def test_cli_variants_and_the_summary_line(tmp_path, monkeypatch, capsys) -> None:
    import soie.report.claims as rc
    from soie.cli.claims_commands import summary_line

    seen = []

    def fake(names, **kw):
        seen.append(kw["variants"])
        return _cases(), {"stub": 0.0}

    monkeypatch.setattr(rc, "measure", fake)
    assert main(["claims", "--out", str(tmp_path), "--reading", "paper", "--variant", "none"]) == 0
    assert main(["claims", "--out", str(tmp_path), "--reading", "paper"]) == 0
    assert seen == [(), tuple(rc.VARIANTS)]
    out = capsys.readouterr().out
    assert out.splitlines()[0].startswith("paper: ") and "reading-independent: " in out
    assert main(["claims", "--out", str(tmp_path), "--variant", "none", "markov"]) == 2
    assert "--variant none" in capsys.readouterr().err
    counts = {"held": 3, "failed": 2, "unresolved": 1, "by_design": 1, "not_testable": 0}
    line = summary_line("any", {**counts, "not_modelled": 0, "held_not_robust": 2})
    assert line == (
        "reading-independent: 3 held (robust), 2 failed, 1 unresolved, 1 by design, "
        "0 not testable; 2 held but not robust"
    )


def test_reproduce_claims_part_shows_each_verdict(tmp_path, monkeypatch) -> None:
    """soie reproduce's claims part on the fixture's measurements (experiments stubbed)."""
    import soie.report.claims as rc
    from soie.claims import verdict_word
    from soie.report.reproduce import reproduce

    monkeypatch.setattr(rc, "measure", lambda names, **kw: (_cases(), {"stub": 0.0}))
    monkeypatch.setattr(rc, "readings", lambda: ("paper",))
    reproduce(tmp_path, quick=True, parts=("claims",), progress=False)
    md = (tmp_path / "results.md").read_text()
    for r in _evaluate(_cases()):
        word = verdict_word(r["verdict"])
        assert f"| {r['title']} [{r['reading']}] |" in md, r["claim"]
        line = next(
            x for x in md.splitlines() if x.startswith(f"| {r['title']} [{r['reading']}] |")
        )
        assert word in line, (r["claim"], word, line)


def test_stiffness_moves_pair_the_conditions_input_by_input() -> None:
    # SN reads the noisy bias, SS the sharp one: the gap SN - SS moves with both, so its SE
    # is the norm over the three fitted inputs, not the difference of one shared entry.
    from soie.experiments.human_robot import robot_gains
    from soie.report.claims_human_robot import stiffness_uncertainty
    from soie.verdicts import paired_gap

    spread = {"sharp_bias_deg": 0.05, "noisy_bias_deg": 0.05, "effort_weight": 0.1}
    m = stiffness_uncertainty(robot_gains(), "paper", spread)
    k = "human_robot.stiffness_Nm_per_rad"
    sn, ss = m[f"{k}.SN:dirs"], m[f"{k}.SS:dirs"]
    assert sn.shape == ss.shape == (3,)
    assert sn[0] == 0.0 and sn[1] != 0.0  # SN: the noisy bias only
    assert ss[1] == 0.0 and ss[0] != 0.0  # SS: the sharp bias only
    measured = {f"{k}.SN": 30.0, f"{k}.SS": 24.0, f"{k}.SN:dirs": sn, f"{k}.SS:dirs": ss}
    gap, se = paired_gap(measured, f"{k}.SN", f"{k}.SS", 1.0, False)
    assert gap == pytest.approx(6.0)
    assert se == pytest.approx(np.sqrt(sn[1] ** 2 + ss[0] ** 2 + (sn[2] - ss[2]) ** 2))


def test_a_map_effect_read_at_a_search_bound_is_unresolved() -> None:
    # With twice the default motor noise part of the map sits at lambda_max (the doubled
    # robustness variant): the effects read those cells, so they are bounds, not values.
    from soie import paper
    from soie.claims import evaluate
    from soie.readings import DEFAULT_MOTOR_STD_NM
    from soie.report.claims_measures import map_values

    spread = {"effort_weight": 0.05}
    _, ok = map_values("paper", DEFAULT_MOTOR_STD_NM, spread)
    assert ok["map.own_effect_Nm_per_rad:at_bound"] == 0.0
    claim = paper.CLAIMS["map.stiffness_falls_with_own_noise"]
    assert evaluate(claim, ok).verdict == "held"
    imap, bounded = map_values("paper", 2 * DEFAULT_MOTOR_STD_NM, spread)
    assert np.any(imap.at_bound)
    assert bounded["map.own_effect_Nm_per_rad:at_bound"] == 1.0
    v = evaluate(claim, bounded)
    assert v.verdict == "unresolved" and "bound" in v.note


def test_every_committed_verdict_is_what_todays_evaluator_gives_on_the_committed_values() -> None:
    # docs/claims_measured.json is the measured dict of the run that wrote docs/claims.csv
    # (its measured.json): judging it again with today's rules must give every committed
    # verdict and robustness, so a change of a rule cannot leave the table stale.
    import math

    from soie.claims import evaluate_cases
    from soie.report.claims import INDEPENDENT_PARTS, UNMODELLED

    raw = json.loads((ROOT / "docs" / "claims_measured.json").read_text())

    def back(v):  # JSON's null is NaN; lists are units or moves
        if v is None:
            return math.nan
        if isinstance(v, list):
            return np.asarray([math.nan if x is None else x for x in v], dtype=float)
        return v

    cases = {
        tuple(k.partition("/")[::2]): {kk: back(vv) for kk, vv in d.items()} for k, d in raw.items()
    }
    rows = evaluate_cases(
        paper.CLAIMS.values(), cases, unmodelled=UNMODELLED, independent=INDEPENDENT_PARTS
    )
    table = read_claims(COMMITTED)
    committed = {(r["claim"], r["reading"]): r for r in table.to_dict(orient="records")}
    assert len(rows) == len(committed)
    for r in rows:
        c = committed[(r["claim"], r["reading"])]
        assert (r["verdict"], str(r["robust"])) == (c["verdict"], str(c["robust"])), r["claim"]


def test_the_stiffness_uncertainty_of_the_same_gains_is_computed_once() -> None:
    # The white and markov runs of a reading choose the same robot gains: the second gets
    # a copy of the first's values (equal bits), and changing it changes nothing stored.
    import soie.report.claims_human_robot as chr_
    from soie.experiments.human_robot import robot_gains
    from soie.experiments.human_robot_sim import HumanRobotSettings

    spread = {"sharp_bias_deg": 0.1, "noisy_bias_deg": 0.2, "effort_weight": 1e-3}
    white = robot_gains(HumanRobotSettings(reading="plant"))
    markov = robot_gains(HumanRobotSettings(reading="plant", haptic="markov"))
    first = chr_.stiffness_uncertainty(white, "plant", spread)
    calls: list[int] = []
    real = chr_._stiffness_uncertainty
    try:
        chr_._stiffness_uncertainty = lambda *a: calls.append(1) or real(*a)  # type: ignore[assignment]
        again = chr_.stiffness_uncertainty(markov, "plant", spread)
        other = chr_.stiffness_uncertainty(white, "plant", {**spread, "effort_weight": 2e-3})
    finally:
        chr_._stiffness_uncertainty = real  # type: ignore[assignment]
    assert calls == [1]  # the moved spread only
    # The kept values are those a fresh computation of the markov gains gives.
    fresh = real(markov[markov["controller"] == "SOIE"], "plant", spread)
    assert first.keys() == again.keys() == fresh.keys()
    for k, v in fresh.items():
        assert np.asarray(v).tobytes() == np.asarray(again[k]).tobytes(), k
    key = next(k for k, v in again.items() if isinstance(v, np.ndarray))
    again[key][:] = 99.0
    assert not np.any(chr_.stiffness_uncertainty(white, "plant", spread)[key] == 99.0)
    assert other.keys() == first.keys()
    # Other gains are another key: one SOIE row moved.
    moved = white.copy()
    row = moved.index[moved["controller"] == "SOIE"][0]
    moved.loc[row, "lambda"] = float(moved.loc[row, "lambda"]) * (1 + 1e-12)
    key_of = lambda g: repr(  # noqa: E731
        ("plant", sorted(spread.items()), g[g["controller"] == "SOIE"].to_dict(orient="records"))
    )
    assert key_of(moved) != key_of(white)
