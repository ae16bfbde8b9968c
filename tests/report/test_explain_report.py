"""``soie explain``: its JSON contract, its labels, held-out verdicts and bad input."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
from pathlib import Path
from typing import Any

import pytest

from soie.claims import Verdict
from soie.cli import main
from soie.report.explain import FITTED_NAME, LABEL
from soie.report.explain_heldout import held_out, verdict_of

CONTRACT = ("free", "fitted", "residuals", "exact_fit", "profiles", "held_out")


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    """One quick ``soie explain --json`` of the paper reading with two free settings."""
    out = tmp_path_factory.mktemp("explain")
    argv = ["explain", "--out", str(out), "--reading", "paper", "--quick", "--json", "--no-figure"]
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main([*argv, "--free", "effort_weight,haptic_noisy_deg"])
    assert rc == 0
    return out, json.loads(buf.getvalue())


def test_json_keys_quick(quick_run: tuple[Path, dict[str, Any]]) -> None:
    # The contract's keys, the label, and the files written.
    out, payload = quick_run
    for key in CONTRACT:
        assert set(payload[key]) == {"paper"}, key
    assert payload["free"]["paper"] == ["effort_weight", "haptic_noisy_deg"]
    assert payload["exact_fit"]["paper"] is False  # the paper's four numbers: no exact fit
    fp = payload["fitted_paper"]["paper"]
    assert fp["name"] == FITTED_NAME and fp["label"] == LABEL
    assert "four printed" in LABEL and "never a default" in LABEL
    ho = payload["held_out"]["paper"]
    assert ho["score"]["fitted"]["judged"] == ho["score"]["table_i"]["judged"] > 0
    assert f"{ho['score']['fitted']['held']}/" in fp["held_out_score"]
    for name in ("explain.json", "explain.md", "fitted_paper.json"):
        assert (out / name).is_file(), name
    assert not (out / "explain_paper.png").exists()  # --no-figure
    assert "fitted-paper" in (out / "explain.md").read_text()


def test_saved_set_is_judged_without_a_refit(
    quick_run: tuple[Path, dict[str, Any]], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # The saved set is read back and judged: the same residuals and held-out verdicts.
    out, payload = quick_run
    argv = ["explain", "--out", str(tmp_path), "--settings", str(out / "fitted_paper.json")]
    assert main([*argv, "--quick", "--json"]) == 0
    back = json.loads(capsys.readouterr().out)
    for key in CONTRACT:
        assert set(back[key]) == {"paper"}, key
    assert back["fitted"] == payload["fitted"]
    res = payload["residuals"]["paper"]["Nm_per_rad"]
    for c, v in back["residuals"]["paper"]["Nm_per_rad"].items():
        assert v == pytest.approx(res[c], abs=1e-9)
    assert back["held_out"]["paper"]["claims"] == payload["held_out"]["paper"]["claims"]


def test_figure_draws_from_the_saved_json(quick_run: tuple[Path, dict[str, Any]]) -> None:
    from soie._io import write_figure
    from soie.figures.explain import explain_figure

    out, payload = quick_run
    fig = explain_figure(payload["details"]["paper"], "paper")
    assert len([a for a in fig.axes if a.axison]) == 4  # two profiles, two sweeps
    assert write_figure(fig, out / "explain_paper.png").stat().st_size > 0


def test_held_out_table_i_column_is_the_claims_run() -> None:
    # With no settings changed, both columns are the same run: every verdict equal.
    ho = held_out({}, "paper", quick=True)
    assert ho["changed"] == []
    assert all(r["table_i"] == r["fitted"] for r in ho["claims"])
    assert {r["part"] for r in ho["claims"]} == {"map", "robot_robot", "human_human"}
    # Judged with the claims run's units and SEs, not on the summary alone (which would
    # leave every sign and ordering unresolved): the map's effects carry an SE and hold.
    maps = [r["table_i"] for r in ho["claims"] if r["part"] == "map"]
    assert [m["verdict"] for m in maps] == ["held"] * 3
    assert all(m["contrast_se"] is not None and m["contrast_se"] > 0 for m in maps)
    rr = [r["table_i"] for r in ho["claims"] if r["claim"] == "robot_robot.error_lowest"]
    assert rr[0]["contrast_se"] is not None


def test_verdict_of_carries_the_evaluators_verdict() -> None:
    v = Verdict(holds=True, measured=1.0, text="x", contrast=0.5, contrast_se=0.1)
    assert verdict_of(v) == {
        "verdict": "held",
        "holds": True,
        "measured": 1.0,
        "contrast": 0.5,
        "contrast_se": 0.1,
        "note": "",
    }
    out = verdict_of(Verdict(holds=None, measured=0.2, text="x", verdict="unresolved"))
    assert out["verdict"] == "unresolved" and out["holds"] is None
    # A p value has no contrast: None, so that equal verdicts compare equal (NaN would not).
    assert out["contrast"] is None and verdict_of(v) == verdict_of(dataclasses.replace(v))


@pytest.mark.parametrize(
    "argv",
    [
        ["explain", "--out", "X", "--free", "bogus"],
        ["explain", "--out", "X", "--free", "rho_s,rho_s"],
        ["explain", "--out", "X", "--reading", "nope"],
        ["explain", "--out", "X", "--fixed", "nope=1"],
        ["explain", "--out", "X", "--fixed", "haptic_sharp_deg=abc"],
        ["explain", "--out", "X", "--fixed", "haptic_sharp_deg=50"],
        ["explain", "--out", "X", "--free", "effort_weight", "--fixed", "effort_weight=4"],
        ["explain"],
    ],
)
def test_bad_input_is_one_line_exit_2(
    argv: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [str(tmp_path / a) if a == "X" else a for a in argv]
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse's usage errors
        rc = int(exc.code or 0)
    err = capsys.readouterr().err
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_settings_that_are_not_a_fitted_set_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for i, text in enumerate(("not json", '{"paper": {"name": "paper", "free": []}}')):
        f = tmp_path / f"s{i}.json"
        f.write_text(text)
        assert main(["explain", "--out", str(tmp_path / "o"), "--settings", str(f)]) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_out_that_is_a_file_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "file"
    f.write_text("")
    assert main(["explain", "--out", str(f), "--reading", "paper", "--quick"]) == 2
    assert "not a folder" in capsys.readouterr().err


def test_the_fit_targets_are_judged_not_left_unresolved() -> None:
    from soie.experiments.explain_model import stiffness
    from soie.report.explain_heldout import in_sample

    # Table I under paper: SN 30.79 against the printed 40.93 fails beyond its SE, as in
    # the claims run; the printed values themselves, as a fitted set with SE 0, hold.
    k = dict(zip(("SN", "SS", "NS", "NN"), stiffness(None, "paper").tolist(), strict=True))
    rows = {r["claim"]: r for r in in_sample(k, table_i="paper", quick=True)}
    assert rows["human_robot.stiffness.SN"]["verdict"] == "failed"
    assert rows["human_robot.stiffness.SN"]["contrast_se"] is not None
    printed = {"SN": 40.93, "SS": 29.12, "NS": 8.74, "NN": 11.20}
    rows = {r["claim"]: r for r in in_sample(printed)}
    assert rows["human_robot.stiffness.SN"]["verdict"] == "held"
    assert rows["human_robot.stiffness_order"]["verdict"] == "held"


def test_the_docs_table_i_column_is_todays_model() -> None:
    # docs/explain.md quotes each reading's Table I stiffness: it must be what the model
    # gives today (to the two decimals printed), or the page is stale.
    import re
    from pathlib import Path

    from soie.experiments.explain_model import stiffness

    text = (Path(__file__).resolve().parents[2] / "docs" / "explain.md").read_text()
    for reading in ("paper", "plant", "dyad"):
        section = text.split(f"### Reading `{reading}`")[1].split("\n### ")[0]
        for cond, want in zip(("SN", "SS", "NS", "NN"), stiffness(None, reading), strict=True):
            m = re.search(rf"^\| {cond} \| [\d.]+ \| ([\d.]+) \|", section, re.M)
            assert m, (reading, cond)
            assert float(m.group(1)) == pytest.approx(want, abs=0.006), (reading, cond)
