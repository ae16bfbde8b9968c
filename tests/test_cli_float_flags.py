"""Every float flag of ``schedule``, ``adapt``, ``two-agent`` and ``validate`` refuses a value
outside its physical range with one line and exit status 2, before any arithmetic.

The flags are read from the parser itself, so a float flag added later is covered. All the
command lines run through :func:`soie.cli.main` in one fresh interpreter (a subprocess, as a
user runs them, with every warning shown each time it is raised): a RuntimeWarning from an
overflow reaches the captured stderr and fails the test. One interpreter for the few hundred
command lines keeps this to seconds; each refused line stops at parsing or at the parameter
objects, before anything is computed. The command lines of every test here go to that one
interpreter together (:func:`ran`, once per module), and each test reads its own lines' results.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import pytest

from soie.cli import build_parser
from soie.cli._flags import ranged_float

COMMANDS = ("schedule", "adapt", "two-agent", "validate")
#: Very large, very large negative (very small), NaN and infinite.
BAD_VALUES = ("1e300", "-1e300", "nan", "inf", "-inf")


def _float_flags(command: str) -> list[str]:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    p = sub.choices[command]  # type: ignore[index]
    return sorted(
        a.option_strings[-1]
        for a in p._actions
        if a.option_strings and (a.type is float or isinstance(a.type, ranged_float))
    )


def _required(command: str, tmp: Path) -> list[str]:
    return ["--out", str(tmp / "v")] if command == "validate" else []


_DRIVER = textwrap.dedent(
    """
    import contextlib, io, json, sys, warnings
    from soie.cli import main

    warnings.simplefilter("always")
    results = []
    for argv in json.load(sys.stdin):
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                rc = main(argv)
            except SystemExit as exc:
                rc = exc.code
            except Exception:  # a traceback breaks the contract: report it as the user sees it
                import traceback
                traceback.print_exc(file=err)
                rc = 1
        results.append([argv, rc, err.getvalue()])
    json.dump(results, sys.__stdout__)
    """
)


def _run_all(argvs: list[list[str]]) -> list[tuple[list[str], int, str]]:
    env = dict(os.environ, PYTHONWARNINGS="always")
    proc = subprocess.run(
        [sys.executable, "-c", _DRIVER],
        input=json.dumps(argvs),
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
        check=True,
    )
    return [tuple(r) for r in json.loads(proc.stdout)]  # type: ignore[misc]


def _refusals(tmp: Path) -> list[list[str]]:
    return [
        [command, f"{flag}={value}", *_required(command, tmp), "--json"]
        for command in COMMANDS
        for flag in _float_flags(command)
        for value in BAD_VALUES
    ]


REPORTED = ["schedule", "--own-bias", "7", "--partner-bias", "2", "--initial-error", "1e300"]
EDGES = [
    # The range's edges and tiny magnitudes are values, not errors: they run, warning-free.
    (["schedule", "--initial-error=180", "--horizon=0.5", "--knots=3", "--maxiter=3"], True),
    (["schedule", "--initial-error=-1e-300", "--horizon=0.5", "--knots=3"], True),
    (["two-agent", "--tol=1e-300", "--max-iter=3", "--horizon=0.5"], True),
    (["adapt", "--seconds=0.5", "--rate-limit=1000", "--time-constant=0.001"], True),
    # Too many steps for a schedule that keeps every step: refused, not allocated.
    (["schedule", "--dt=1e-300"], False),
    (["adapt", "--seconds=1e-300"], False),
    # A filter shorter than one control period: it divided by tau^2 = 0 before.
    (["adapt", "--seconds=0.5", "--time-constant=1e-300"], False),
]


@pytest.fixture(scope="module")
def ran(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[tuple[str, ...], Any]]:
    """Every command line of this module, run in one fresh interpreter: (folder, results)."""
    tmp = tmp_path_factory.mktemp("float-flags")
    argvs = [*_refusals(tmp), [*REPORTED, "--json"], *([*a, "--json"] for a, _ in EDGES)]
    results = _run_all(argvs)
    assert [r[0] for r in results] == argvs  # one result per line, in order
    return tmp, {tuple(argv): (rc, err) for argv, rc, err in results}


def test_the_commands_have_float_flags_and_the_new_ones_are_ranged() -> None:
    # The test below would pass vacuously on a parser with no float flags.
    flags = {c: _float_flags(c) for c in COMMANDS}
    assert "--initial-error" in flags["schedule"]
    assert {"--seconds", "--rate-limit", "--time-constant"} <= set(flags["adapt"])
    assert {"--tol", "--relaxation", "--haptic-std"} <= set(flags["two-agent"])
    assert flags["validate"] == ["--motor-std"]


def test_every_float_flag_refuses_out_of_range_values_in_one_line(ran) -> None:
    tmp, results = ran
    argvs = _refusals(tmp)
    assert len(argvs) > 100
    got = [(argv, *results[tuple(argv)]) for argv in argvs]
    bad = [
        (argv, rc, err)
        for argv, rc, err in got
        if not (rc == 2 and len(err.splitlines()) == 1 and err.startswith("soie: error:"))
    ]
    assert bad == []


def test_the_reported_case_names_the_flag_and_its_range(ran) -> None:
    rc, err = ran[1][(*REPORTED, "--json")]
    assert rc == 2
    assert err.splitlines() == [
        "soie: error: argument --initial-error: 1e300 is outside [-180, 180] deg: give a "
        "finite value in that range (see `soie schedule --help`)"
    ]


@pytest.mark.parametrize(("argv", "ok"), EDGES)
def test_edges_and_tiny_values_keep_the_contract(argv: list[str], ok: bool, ran) -> None:
    rc, err = ran[1][(*argv, "--json")]
    if ok:
        assert (rc, err) == (0, "")
    else:
        assert rc == 2 and len(err.splitlines()) == 1 and err.startswith("soie: error:"), err
