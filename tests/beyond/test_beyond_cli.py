"""The ``two-agent``, ``schedule`` and ``adapt`` commands: JSON keys, files, errors."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from soie._errors import InputError
from soie.cli import beyond_commands


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> dict[str, object]:
    parser = argparse.ArgumentParser(prog="soie")
    sub = parser.add_subparsers(dest="command", required=True)
    beyond_commands.register(sub)
    args = parser.parse_args(argv)
    assert args.handler(args) == 0
    return json.loads(capsys.readouterr().out)


def test_two_agent_json(capsys: pytest.CaptureFixture[str]) -> None:
    out = run(
        [
            "two-agent",
            "--own-bias",
            "7.01",
            "--partner-bias",
            "2.56",
            "--horizon",
            "2",
            "--partner-motor-std",
            "0.2",
            "--json",
        ],
        capsys,
    )
    for key in (
        "lambda_self",
        "lambda_partner",
        "iterations",
        "converged",
        "stiffness_self_Nm_per_rad",
        "cost_self",
        "lambda_one_agent",
    ):
        assert key in out
    assert out["converged"] is True


def test_two_agent_fixed_partner(capsys: pytest.CaptureFixture[str]) -> None:
    out = run(
        [
            "two-agent",
            "--own-bias",
            "7.01",
            "--partner-bias",
            "2.56",
            "--horizon",
            "2",
            "--fix-partner",
            "0.5",
            "--json",
        ],
        capsys,
    )
    assert out["lambda_partner"] == 0.5 and out["partner_fixed"] is True


def test_two_agent_writes_the_map(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run(
        [
            "two-agent",
            "--horizon",
            "1",
            "--partner-motor-std",
            "0.2",
            "--json",
            "--out",
            str(tmp_path),
            "--map-own-bias",
            "0:7:2",
            "--map-partner-bias",
            "0:7:2",
        ],
        capsys,
    )
    assert (tmp_path / "two_agent_map.png").stat().st_size > 0
    data = json.loads((tmp_path / "two_agent.json").read_text())
    assert len(data["map"]["lambda_self"]) == 2


def test_schedule_json_and_figure(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = run(
        [
            "schedule",
            "--own-bias",
            "7.01",
            "--partner-bias",
            "2.56",
            "--horizon",
            "2",
            "--initial-error",
            "3",
            "--knots",
            "20",
            "--json",
            "--out",
            str(tmp_path),
        ],
        capsys,
    )
    assert out["cost_time_varying"] <= out["cost_constant"]  # type: ignore[operator]
    # The optimiser's own result beside the returned one; a 3 deg initial error is a case
    # where it improves (tests/beyond/test_schedule.py), so the two agree here.
    assert out["improved"] is True and out["fallback_used"] is False
    assert out["cost_optimised"] == out["cost_time_varying"]
    assert len(out["knots_s"]) == len(out["lambda"]) == 20  # type: ignore[arg-type]
    assert (tmp_path / "schedule.png").stat().st_size > 0


def test_schedule_text_says_whether_the_optimiser_improved(
    capsys: pytest.CaptureFixture[str],
) -> None:
    common = ["--horizon", "1", "--knots", "10"]
    parser = argparse.ArgumentParser(prog="soie")
    beyond_commands.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["schedule", "--own-bias", "7.01", "--initial-error", "3", *common])
    assert args.handler(args) == 0
    assert "the optimiser improved on the constant schedule" in capsys.readouterr().out
    # No noise and no initial error: the constant lambda = 0 costs nothing, so nothing improves.
    args = parser.parse_args(
        ["schedule", "--own-std", "0", "--partner-std", "0", "--own-bias", "0", *common]
    )
    assert args.handler(args) == 0
    text = capsys.readouterr().out
    assert "did not improve" in text and "returned as a fallback" in text


def test_adapt_json_and_figure(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = run(
        [
            "adapt",
            "--own-bias",
            "7.01",
            "--partner-bias",
            "2.56",
            "--seconds",
            "3",
            "--seed",
            "2",
            "--json",
            "--out",
            str(tmp_path),
        ],
        capsys,
    )
    for key in ("lambda_final", "lambda_offline", "settling_s", "transient_cost", "cost_excess"):
        assert key in out
    assert (tmp_path / "adapt.png").stat().st_size > 0


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["two-agent", "--method", "montecarlo"], "exact moments only"),
        (["two-agent", "--fix-partner", "3"], "fix-partner"),
        (["schedule", "--knots", "1", "--horizon", "1"], "at least 2 knots"),
        (["adapt", "--partner-bias-after", "3"], "change-at"),
    ],
)
def test_bad_input_is_an_input_error(argv: list[str], match: str) -> None:
    parser = argparse.ArgumentParser(prog="soie")
    sub = parser.add_subparsers(dest="command", required=True)
    beyond_commands.register(sub)
    args = parser.parse_args(argv)
    with pytest.raises(InputError, match=match):
        args.handler(args)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["two-agent", "--relaxation", "0"], "argument --relaxation: 0 is outside (0, 1]"),
        (["schedule", "--initial-error", "nan"], "argument --initial-error: nan is outside"),
        (["adapt", "--seconds", "0"], "argument --seconds: 0 is outside (0, 3600] s"),
        (["adapt", "--rate-limit=-1"], "argument --rate-limit: -1 is outside (0, 1000] 1/s"),
    ],
)
def test_out_of_range_flags_are_refused_when_parsed(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    from soie.cli import main

    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and message in err, err


def test_main_cli_reports_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    from soie.cli import main

    assert main(["schedule", "--method", "montecarlo"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "exact moments only" in err
