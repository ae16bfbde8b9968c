"""The ``fit-human``, ``human-human`` and ``human-robot`` commands."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from soie.cli import human_commands
from soie.data import dataset_path

HEADER = "condition,cocontraction_mean_Nm,cocontraction_sd_Nm,error_mean_deg,error_sd_deg\n"


def _main(argv: list[str]) -> int:
    """The package's main(), which wires this module's register()."""
    from soie.cli import main

    return int(main(argv))


def _csv(tmp_path: Path, text: str, name: str = "data.csv") -> str:
    p = tmp_path / name
    p.write_text(text)
    return str(p)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('condition,a\n"SN,1\n', "not a readable CSV"),
        ("condition,cocontraction_mean_Nm\nSN,1\nSS,2\n", "lacks column"),
        (HEADER + "SN,1,0.1,0.3,0.1\nXX,1,0.1,0.3,0.1\n", "unknown condition"),
        (HEADER + "SN,1,0.1,0.3,0.1\nSS,one,0.1,0.3,0.1\n", "not a finite number"),
        ("", "not a readable CSV"),
    ],
)
def test_fit_human_bad_csv_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, message: str
) -> None:
    rc = _main(["fit-human", "--data", _csv(tmp_path, text), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2
    assert message in err and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_fit_human_missing_file_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = _main(["fit-human", "--data", str(tmp_path / "nope.csv"), "--out", str(tmp_path)])
    assert rc == 2
    assert "does not exist" in capsys.readouterr().err


def test_fit_human_on_the_shipped_csv(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "fit"
    rc = _main(
        [
            "fit-human",
            "--data",
            dataset_path("synthetic_human_human"),
            "--out",
            str(out),
            "--seed",
            "1",
            "--quick",
            "--json",
        ]
    )
    assert rc == 0
    s = json.loads(capsys.readouterr().out)
    assert s["synthetic_data"] is True
    assert {"swarm", "polished", "seed_spread", "identifiability"} <= set(s)
    assert s["fit"]["swarm"] == s["swarm"] and isinstance(s["polished"]["improved"], bool)
    assert len(s["seed_spread"]["seeds"]) == 5
    assert set(s["identifiability"]["verdict"]) == {
        "sharp_bias_deg",
        "noisy_bias_deg",
        "effort_weight",
    }
    # Swarm plus least squares on exact model output: see test_human_human for the tolerance.
    assert s["fit"]["noisy_bias_deg"] == pytest.approx(3.67, rel=1e-3)
    assert {p.name for p in out.iterdir()} >= {
        "summary.json",
        "fig3_synthetic.png",
        "prediction.csv",
        "profiles.png",
    }


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--free", "bogus"], "unknown parameter 'bogus'"),
        (["--free", "effort_weight,kappa", "--kappa", "5"], "--kappa fixes kappa"),
        (["--kappa", "0"], "--kappa must be"),
    ],
)
def test_fit_human_bad_free_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    data = dataset_path("synthetic_human_human")
    rc = _main(["fit-human", "--data", str(data), "--out", str(tmp_path / "o"), *argv])
    err = capsys.readouterr().err
    assert rc == 2 and message in err and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_human_human_default_data(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = _main(["human-human", "--out", str(tmp_path), "--quick"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "SYNTHETIC" in text and "pattern" in text
    assert "swarm alone" in text and "after least-squares polish" in text
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["truth"]["effort_weight"] == 4.02
    assert s["fit"]["polished"]["objective"] <= s["fit"]["swarm"]["objective"]


def test_human_robot_flags(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert _main(["human-robot", "--out", str(tmp_path), "--participants", "1"]) == 2
    assert "--participants must be >= 2" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        _main(["human-robot", "--out", str(tmp_path), "--seed", "-1"])
    assert exc.value.code == 2
    parser = argparse.ArgumentParser(prog="soie")
    human_commands.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["human-robot", "--out", "x", "--quick", "--hic", "map_max"])
    assert args.participants == 12 and args.quick and args.hic == "map_max" and args.seed == 0


@pytest.mark.slow
def test_human_robot_quick_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert _main(["human-robot", "--out", str(tmp_path), "--quick", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["participants"] == 4 and (tmp_path / "trials.parquet").exists()
