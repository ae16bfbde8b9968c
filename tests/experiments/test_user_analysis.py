"""``soie analyse``: a trial table analysed like the paper (soie.experiments.user_analysis).

The equality test runs a small simulated cohort, writes its trials as a user would hand
them in, runs ``soie analyse`` in a subprocess and compares every table with the run's own
analysis (the one ``soie human-robot`` writes), by exact equality.
"""

from __future__ import annotations

import filecmp
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from soie._errors import InputError
from soie._io import jsonable, write_frame
from soie.experiments.human_robot import HumanRobotResult, run_human_robot
from soie.experiments.user_analysis import (
    TABLES,
    analyse_file,
    analyse_trials,
    check_trials,
    read_trials,
)

#: The tables ``soie human-robot`` writes too.
SHARED = ("condition_means.csv", "learning_check.csv")


def _soie(*argv: str) -> tuple[int, str, str]:
    """``soie ARGV`` in a fresh interpreter, every warning shown; status, stdout, stderr."""
    env = dict(os.environ, PYTHONWARNINGS="default")
    proc = subprocess.run(
        [sys.executable, "-m", "soie", *argv],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
        check=False,
    )
    return proc.returncode, proc.stdout, proc.stderr


@pytest.fixture(scope="module")
def run() -> HumanRobotResult:
    """4 simulated participants, the full protocol (10 trials per block)."""
    return run_human_robot(participants=4, seed=0, quick=True)


@pytest.fixture(scope="module")
def handed_in(run: HumanRobotResult, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The run's trials as a user hands them in (.parquet and .csv), and its own output."""
    d = tmp_path_factory.mktemp("handed_in")
    write_frame(run.trials, d / "trials.parquet")
    write_frame(run.trials, d / "trials.csv")
    run.save(d / "human_robot")  # what `soie human-robot` writes, figures aside
    return d


def test_soie_analyse_gives_the_runs_own_tables(run: HumanRobotResult, handed_in: Path) -> None:
    out = handed_in / "analysed"
    rc, stdout, stderr = _soie(
        "analyse", "--trials", str(handed_in / "trials.parquet"), "--out", str(out), "--json"
    )
    assert (rc, stderr) == (0, "")
    report = json.loads(stdout)
    assert report == json.loads((out / "analysis.json").read_text())
    own = handed_in / "human_robot"
    for name in SHARED:  # the same files, byte for byte, and the same values read back
        assert filecmp.cmp(out / name, own / name, shallow=False), name
        pd.testing.assert_frame_equal(
            pd.read_csv(out / name), pd.read_csv(own / name), check_exact=True
        )
    a = run.analysis
    expected = {
        "condition_means.csv": a.means,
        "learning_check.csv": a.learning,
        "shapiro.csv": a.shapiro,
        "wilcoxon.csv": a.wilcoxon,
    }
    for name, frame in expected.items():  # the written text is the run's frame's, exactly
        columns = (out / name).read_text().splitlines()[0].split(",")
        assert (out / name).read_text() == frame[columns].to_csv(index=False), name
    art = pd.read_csv(out / "art_anova.csv")
    for strata, by in (("separate", a.art_separate), ("pooled", a.art_pooled)):
        for m, table in by.items():
            sub = art[(art["measure"] == m) & (art["strata"] == strata)].reset_index(drop=True)
            np.testing.assert_array_equal(sub["F"].to_numpy(), table["F"].to_numpy())
            np.testing.assert_array_equal(sub["p_val"].to_numpy(), table["p_val"].to_numpy())
            assert sub["term"].tolist() == table["term"].tolist()
    friedman = pd.read_csv(out / "friedman.csv").set_index("measure")
    for m, res in a.friedman.items():
        assert friedman.loc[m, "Q"] == res["Q"] and friedman.loc[m, "p_val"] == res["p_val"]
    # analysis.json carries the statistics summary.json of `soie human-robot` reports
    stats = report["statistics"]
    assert stats == jsonable(a.to_dict())
    summary = json.loads((own / "summary.json").read_text())
    assert stats["friedman"] == summary["friedman"]
    assert stats["art_anova"] == summary["art_anova_by_measure"]
    assert stats["art_anova_pooled"] == summary["art_anova_pooled"]
    assert stats["wilcoxon"] == summary["wilcoxon_detail"]
    assert stats["shapiro_non_normal_cells"] == summary["shapiro_non_normal_cells"]
    assert stats["learning_check"] == summary["learning_check"]
    diff = report["differences"]
    assert diff["robot_error_deg"]["HIC_minus_SOIE"] == summary["robot_error_reduction_all_deg"]
    assert diff["J_h"]["SOIE_minus_HIC"] == summary["human_cost_difference_all"]
    assert diff["effort_Nm"]["SOIE_minus_HIC"] == summary["effort_difference_Nm"]
    assert report["participants"] == 4 and report["excluded_device_fault"] == 0
    assert report["figures"] == [
        "fig4A_error_effort.png",
        "fig4B_human_cost.png",
        "fig4C_robot_error.png",
        "figS1_learning.png",
    ]
    assert list(report["figures_skipped"]) == ["fig4D_prediction"]
    for f in [*TABLES.values(), "summary.md", *report["figures"]]:
        assert (out / f).stat().st_size > 0, f
    assert "fig4D_prediction" in (out / "summary.md").read_text()


def test_csv_and_parquet_give_the_same_tables(run: HumanRobotResult, handed_in: Path) -> None:
    a = analyse_file(handed_in / "trials.parquet")
    b = analyse_file(handed_in / "trials.csv")
    for name, table in a.tables().items():
        other = b.tables()[name]
        assert table.to_csv(index=False) == other.to_csv(index=False), name
    pd.testing.assert_frame_equal(a.analysis.means, run.analysis.means, check_exact=True)
    pd.testing.assert_frame_equal(a.analysis.learning, run.analysis.learning, check_exact=True)
    pd.testing.assert_frame_equal(a.analysis.wilcoxon, run.analysis.wilcoxon, check_exact=True)
    for m, t in run.analysis.art_separate.items():
        pd.testing.assert_frame_equal(a.analysis.art_separate[m], t, check_exact=True)


def test_device_fault_trials_are_left_out(run: HumanRobotResult) -> None:
    trials = run.trials.assign(flag_device_fault=False)
    hit = trials.index[(trials["phase"] == "interaction") & (trials["trial_in_block"] == 9)][0]
    trials.loc[hit, "flag_device_fault"] = True
    ua = analyse_trials(trials)
    assert ua.excluded_device_fault == 1 and len(ua.trials) == len(trials) - 1
    bare = analyse_trials(run.trials.drop(index=hit))
    pd.testing.assert_frame_equal(ua.analysis.means, bare.analysis.means, check_exact=True)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda t: t.drop(columns=["effort_Nm"]), "trials.parquet lacks column 'effort_Nm'"),
        (lambda t: t[t["participant"] == 0], "trials.parquet has 1 participant (0)"),
        (
            lambda t: t[t["condition"] != "NN"],
            "trials.parquet has no interaction trials of condition NN under SOIE or HIC",
        ),
    ],
    ids=["lacks-column", "one-participant", "condition-without-trials"],
)
def test_bad_tables_get_one_line_and_exit_2(
    run: HumanRobotResult, tmp_path: Path, change: object, message: str
) -> None:
    path = write_frame(change(run.trials), tmp_path / "trials.parquet")  # type: ignore[operator]
    rc, stdout, stderr = _soie("analyse", "--trials", str(path), "--out", str(tmp_path / "o"))
    assert rc == 2 and stdout == ""
    assert stderr.startswith(f"soie: error: {message}") and stderr.count("\n") == 1, stderr
    assert not (tmp_path / "o").exists()


def test_a_missing_file_gets_one_line(tmp_path: Path) -> None:
    rc, _, stderr = _soie("analyse", "--trials", str(tmp_path / "no.csv"), "--out", str(tmp_path))
    assert rc == 2 and stderr == f"soie: error: --trials {tmp_path / 'no.csv'}: no such file\n"


def _nan_first(col: str) -> object:
    def change(t: pd.DataFrame) -> pd.DataFrame:
        t = t.copy()
        t.loc[t.index[t["phase"] == "interaction"][0], col] = np.nan
        return t

    return change


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda t: t.assign(phase=t["phase"].replace("solo", "practice")), "phase 'practice'"),
        (
            lambda t: t.assign(controller=t["controller"].replace("HIC", "PD")),
            "controller 'PD' of an interaction trial is not one of SOIE, HIC",
        ),
        (
            lambda t: t.assign(condition=t["condition"].replace("SS", "XX")),
            "condition 'XX'",
        ),
        (lambda t: t.assign(trial_in_block=t["trial_in_block"] + 0.5), "must be an integer"),
        (lambda t: t.assign(effort_Nm=np.nan), "'effort_Nm' has no value in any interaction"),
        (_nan_first("human_error_deg"), "'human_error_deg' is missing or not a finite number"),
        (
            lambda t: t[
                ~((t["participant"] == 2) & (t["controller"] == "HIC") & (t["condition"] == "SS"))
            ],
            "participant 2 has no interaction trials of HIC in condition SS",
        ),
        (
            lambda t: t.assign(trial_in_block=t["trial_in_block"].clip(upper=8)),
            "two trials with the same trial_in_block",
        ),
        (lambda t: t.assign(flag_device_fault="maybe"), "flag_device_fault must be True/False"),
        (lambda t: t.iloc[:0], "has no rows"),
        (lambda t: t[t["phase"] == "solo"], "has no interaction trials"),
    ],
)
def test_check_trials_names_the_problem(
    run: HumanRobotResult, change: object, message: str
) -> None:
    with pytest.raises(InputError) as info:
        check_trials(change(run.trials), source="t.csv")  # type: ignore[operator]
    text = str(info.value)
    assert message in text and "\n" not in text, text


def test_read_trials_refuses_other_files(tmp_path: Path) -> None:
    (tmp_path / "t.xlsx").write_text("x")
    with pytest.raises(InputError, match=r"use a \.parquet or \.csv"):
        read_trials(tmp_path / "t.xlsx")
    (tmp_path / "t.parquet").write_text("not parquet")
    with pytest.raises(InputError, match="cannot read it as parquet"):
        read_trials(tmp_path / "t.parquet")


@pytest.mark.slow
def test_a_session_export_of_12_participants_gives_the_human_robot_tables(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """12 simulated sessions -> export -> ``soie analyse``: the human-robot pipeline's tables.

    Exactly the tables the pipeline of ``soie human-robot`` gives for the exported trials;
    and, to rounding, those of ``run_human_robot`` on the same cohort and protocol (the
    session simulates trial by trial, the run in batches: the trial measures agree to
    about 1e-13).
    """
    import dataclasses

    from soie.cli import main
    from soie.experiments.human_analysis import analyse
    from soie.experiments.human_robot_sim import HumanRobotSettings
    from soie.experiments.protocol import ProtocolSpec
    from soie.session import QUICK
    from soie.sim.target import HUMAN_ROBOT_TARGET

    store, export = tmp_path / "store", tmp_path / "export"
    for n in range(1, 13):
        argv = ["session", "run", "--participant", f"P{n:02d}", "--store", str(store)]
        assert main([*argv, "--cohort", "12", "--quick", "--speed", "0"]) == 0
    assert main(["session", "export", "--store", str(store), "--out", str(export)]) == 0
    capsys.readouterr()
    trials = pd.read_parquet(export / "trials.parquet")
    assert trials["participant"].nunique() == 12
    own = analyse(trials)  # what `soie human-robot` runs on its trials
    want = tmp_path / "human_robot"
    write_frame(own.means, want / "condition_means.csv")
    write_frame(own.learning, want / "learning_check.csv")
    outs = {}
    for suffix in ("parquet", "csv"):
        out = tmp_path / f"analysed_{suffix}"
        rc, stdout, stderr = _soie(
            "analyse", "--trials", str(export / f"trials.{suffix}"), "--out", str(out), "--json"
        )
        assert (rc, stderr) == (0, "")
        assert json.loads(stdout)["statistics"] == jsonable(own.to_dict())
        for name in SHARED:
            assert filecmp.cmp(out / name, want / name, shallow=False), (suffix, name)
        outs[suffix] = out
    assert filecmp.cmp(export / "condition_means.csv", want / "condition_means.csv", shallow=False)
    for name in TABLES.values():
        assert filecmp.cmp(outs["parquet"] / name, outs["csv"] / name, shallow=False), name

    settings = HumanRobotSettings(
        target=dataclasses.replace(HUMAN_ROBOT_TARGET, duration_s=QUICK["trial_s"])
    )
    spec = ProtocolSpec(
        trial_s=QUICK["trial_s"], rest_s=QUICK["rest_s"], countdown_s=QUICK["countdown_s"]
    )
    sim = run_human_robot(participants=12, seed=0, settings=settings, protocol=spec).analysis
    got = pd.read_csv(outs["parquet"] / "condition_means.csv")
    ref = sim.means
    assert got["condition"].tolist() == ref["condition"].tolist()
    for col in ("human_error_deg", "effort_Nm", "robot_error_deg", "J_h"):
        np.testing.assert_allclose(got[col], ref[col], rtol=1e-9, atol=1e-12)
    for m, res in sim.friedman.items():
        np.testing.assert_allclose(own.friedman[m]["p_val"], res["p_val"], rtol=1e-9)
    for m, table in sim.art_separate.items():
        np.testing.assert_allclose(own.art_separate[m]["F"], table["F"], rtol=1e-9)
    np.testing.assert_allclose(own.wilcoxon["p_corr"], sim.wilcoxon["p_corr"], rtol=1e-9)
