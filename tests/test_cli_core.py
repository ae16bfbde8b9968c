"""`soie optimize`, `soie map`, `soie bench`: the JSON contract and clean failures."""

from __future__ import annotations

import json
import subprocess
import sys

import pandas as pd
import pytest

from soie.cli import main


def run(capsys, *argv: str) -> tuple[int, str, str]:
    try:
        rc = main(list(argv))
    except SystemExit as exc:  # argparse usage errors
        rc = int(exc.code or 0)
    out, err = capsys.readouterr()
    return rc, out, err


def test_optimize_json_has_the_contract_keys(capsys) -> None:
    rc, out, _ = run(capsys, "optimize", "--own-bias", "7.01", "--partner-bias", "2.56", "--json")
    assert rc == 0
    d = json.loads(out)
    for key in (
        "lambda",
        "stiffness_Nm_per_rad",
        "damping_Nms_per_rad",
        "cost",
        "at_bound",
        "method",
    ):
        assert key in d
    assert d["method"] == "exact"
    assert d["stiffness_Nm_per_rad"] == pytest.approx(6.30, rel=5e-3)


def test_optimize_montecarlo_is_seeded(capsys) -> None:
    args = (
        "optimize",
        "--own-bias",
        "7.01",
        "--partner-bias",
        "2.56",
        "--method",
        "montecarlo",
        "--paths",
        "50",
        "--horizon",
        "2",
        "--seed",
        "4",
        "--json",
    )
    rc1, out1, _ = run(capsys, *args)
    rc2, out2, _ = run(capsys, *args)
    assert rc1 == rc2 == 0 and out1 == out2
    assert json.loads(out1)["method"] == "montecarlo"


def test_map_writes_table_and_heatmap(capsys, tmp_path) -> None:
    rc, out, _ = run(
        capsys,
        "map",
        "--own-bias",
        "0:7:3",
        "--partner-bias",
        "0:7:4",
        "--out",
        str(tmp_path),
        "--json",
    )
    assert rc == 0
    d = json.loads(out)
    assert len(d["rows"]) == 12
    df = pd.read_parquet(tmp_path / "impedance_map.parquet")
    assert len(df) == 12 and (tmp_path / "impedance_map.png").stat().st_size > 1000


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["optimize", "--own-std", "nan"], "own_std_deg must be finite"),
        (["optimize", "--partner-std", "-1"], "partner_std_deg must be"),
        (["optimize", "--inertia", "0"], "inertia_kgm2 must be"),
        (["optimize", "--method", "euler"], "unknown method"),
        (["optimize", "--dt", "0.03"], "must divide the horizon"),
        (["optimize", "--seed", "-3"], "must be >= 0"),
        (["optimize", "--own-bias", "abc"], "invalid float value"),
        (["map", "--own-bias", "0:7", "--partner-bias", "0:7:8"], "malformed"),
        (["map", "--own-bias", "0:7:8"], "required"),
        (["bench", "--suite", "gpu"], "unknown benchmark suite"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(capsys, argv: list[str], match: str) -> None:
    rc, _, err = run(capsys, *argv)
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and match in lines[0]
    assert "Traceback" not in err


def test_console_script_exit_status_without_traceback() -> None:
    p = subprocess.run(
        [sys.executable, "-m", "soie.cli", "optimize", "--inertia", "-1"],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and "Traceback" not in p.stderr


@pytest.mark.parametrize("command", ["map", "human-human", "robot-robot"])
def test_an_output_path_that_is_a_file_is_one_line_and_exit_2(capsys, tmp_path, command) -> None:
    afile = tmp_path / "file"
    afile.write_text("keep me")
    argv = [command, "--out", str(afile / "sub" if command == "map" else afile)]
    if command == "map":
        argv += ["--own-bias", "0:7:2", "--partner-bias", "0:7:2"]
    else:
        argv += ["--quick"]
    rc, _, err = run(capsys, *argv)
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert afile.read_text() == "keep me"  # nothing already written is lost


@pytest.mark.parametrize("reading", ["paper", "plant", "dyad"])
def test_optimize_and_map_take_a_reading(capsys, reading: str) -> None:
    rc, out, _ = run(
        capsys, "optimize", "--own-bias", "3", "--partner-bias", "1", "--reading", reading, "--json"
    )
    assert rc == 0
    d = json.loads(out)
    assert d["reading"] == reading
    from soie.optimize import optimal_impedance
    from soie.params import paper_defaults

    want = optimal_impedance(
        paper_defaults().with_(own_bias_deg=3.0, partner_bias_deg=1.0), reading=reading
    )
    assert d["lambda"] == want.lambda_
    rc, out, _ = run(
        capsys, "map", "--own-bias", "0:4:2", "--partner-bias", "1", "--reading", reading, "--json"
    )
    assert rc == 0
    assert json.loads(out)["reading"] == reading


def test_an_unknown_reading_is_exit_2(capsys) -> None:
    rc, _, err = run(capsys, "optimize", "--reading", "papers")
    assert rc == 2
    assert "paper" in err and "dyad" in err
