"""soie.report.store: one run's experiments computed once and shared by reproduce's parts
and its claims part, with the results a fresh run gives."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from soie._errors import InputError
from soie.report.claims import measure
from soie.report.claims_measures import robot_robot_values
from soie.report.store import ResultStore


def test_once_computes_a_key_once_and_returns_the_same_object() -> None:
    store = ResultStore(seed=3, quick=True)
    calls: list[int] = []

    def fn() -> list[int]:
        calls.append(1)
        return [len(calls)]

    first = store.once(("a", 1), "step a", fn)
    again = store.once(("a", 1), "step a", fn)
    other = store.once(("a", 2), "step b", fn)
    assert first is again and first == [1] and other == [2]
    assert calls == [1, 1] and store.hits == 1
    assert set(store.seconds) == {"step a", "step b"}
    assert ("a", 1) in store and ("a", 3) not in store


@pytest.mark.parametrize("seed", [-1, 1.5, True])
def test_a_store_needs_a_seed_that_is_a_non_negative_integer(seed: object) -> None:
    with pytest.raises(ValueError, match="seed must be an integer >= 0"):
        ResultStore(seed=seed, quick=True)  # type: ignore[arg-type]


def test_claims_refuse_a_store_of_other_settings() -> None:
    with pytest.raises(InputError, match="the store holds the experiments of seed 1"):
        measure(("paper",), quick=True, seed=0, variants=(), store=ResultStore(1, True))
    with pytest.raises(InputError, match="quick False"):
        measure(("paper",), quick=True, seed=0, variants=(), store=ResultStore(0, False))


def _equal(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        x, y = a[k], b[k]
        if isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y, err_msg=k)
        else:
            assert x == y or (x != x and y != y), k  # NaN == NaN here


def test_reproduce_parts_leave_in_the_store_what_a_fresh_run_gives(tmp_path: Path) -> None:
    # The robot-robot and human-human parts run through the store, save their files and
    # figures from the stored results, and the claims part then reads the same objects:
    # those must be bit for bit what a fresh call of the experiment gives.
    from soie.experiments.human_human import run_human_human
    from soie.experiments.robot_robot import run_robot_robot
    from soie.report.reproduce import PARTS, _Run

    store = ResultStore(seed=0, quick=True)
    run = _Run(0, True, "paper", store)
    PARTS["robot_robot"][1](tmp_path / "robot_robot", run)
    PARTS["human_human"][1](tmp_path / "human_human", run)
    from soie.readings import DEFAULT_MOTOR_STD_NM

    assert ("robot_robot", "paper", True, DEFAULT_MOTOR_STD_NM) in store
    assert ("human_human", "paper") in store and ("dyad", "white") in store

    fresh_rr = run_robot_robot(seed=0, quick=True)
    _equal(robot_robot_values(store.robot_robot("paper")), robot_robot_values(fresh_rr))
    fresh_hh = run_human_human(seed=0, quick=True)
    shared_hh = store.human_human_with_dyad("paper")
    assert json.dumps(shared_hh.summary, sort_keys=True, default=str) == json.dumps(
        fresh_hh.summary, sort_keys=True, default=str
    )
    hits = store.hits
    # The claims part's default case under the paper reading reuses both runs.
    store.robot_robot("paper")
    store.dyad("white")
    assert store.hits == hits + 2
    # The steps reproduce leaves to its own process (not handed to others) are those
    # whose experiments these parts ran: their values come without a new run.
    from soie.report.claims_steps import Measurer
    from soie.report.reproduce import _parts_steps

    runs = set(store.seconds)
    m = Measurer(store, lambda _label: None)
    for step in sorted(_parts_steps(("robot_robot", "human_human"), "paper"), key=str):
        m.values(step)
    new = set(store.seconds) - runs
    assert {"robot_robot paper hand motor x1", "human_human paper"} <= new
    assert "human_human_dyad white" in new
    assert not [label for label in new if label.startswith("run ")]  # no experiment ran


def _timing(key: object) -> bool:
    """The fields that hold wall times (s), which differ between any two runs."""
    k = str(key)
    return (
        k in ("seconds", "total time (s)")
        or k.startswith("time of ")
        or (k.endswith(("wall_time_s", "solve_s")))
    )


def _without_timings(tree: object) -> object:
    if isinstance(tree, dict):
        return {k: _without_timings(v) for k, v in tree.items() if not _timing(k)}
    if isinstance(tree, list):
        return [_without_timings(v) for v in tree]
    return tree


@pytest.mark.slow
def test_quick_reproduce_is_the_same_with_and_without_the_shared_store(tmp_path: Path) -> None:
    # The byte comparison of the issue: every part, quick, seed 0, once sharing the store
    # with the claims' steps on two processes (run first, so that nothing is cached in this
    # one yet), and once with --no-cache (each part, and the claims part, computing its own)
    # on one process.
    from soie.report.reproduce import reproduce

    shared = reproduce(tmp_path / "shared", quick=True, seed=0, progress=False, workers=2)
    alone = reproduce(
        tmp_path / "alone", quick=True, seed=0, progress=False, no_cache=True, workers=1
    )
    assert json.dumps(_without_timings(shared.summary), sort_keys=True, default=str) == (
        json.dumps(_without_timings(alone.summary), sort_keys=True, default=str)
    )
    a = json.loads((tmp_path / "shared" / "summary.json").read_text())
    b = json.loads((tmp_path / "alone" / "summary.json").read_text())
    assert _without_timings(a) == _without_timings(b)

    def untimed(path: Path) -> list[str]:
        lines = path.read_text().splitlines()
        return [x for x in lines if not x.startswith(("- total time", "- time of "))]

    assert untimed(tmp_path / "shared" / "results.md") == untimed(tmp_path / "alone" / "results.md")
    claims = ("claims.csv", "claims.parquet")
    for name in claims:
        a = (tmp_path / "shared" / "claims" / name).read_bytes()
        b = (tmp_path / "alone" / "claims" / name).read_bytes()
        assert a == b, name
    for name in ("measured.json", "claims.json"):
        a = json.loads((tmp_path / "shared" / "claims" / name).read_text())
        b = json.loads((tmp_path / "alone" / "claims" / name).read_text())
        assert _without_timings(a) == _without_timings(b), name
    # The filter drops the wall times, not the data.
    assert _timing("human_robot.wall_time_s") and not _timing("human_robot.trials")


def test_the_command_takes_no_cache(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from soie.cli import main

    argv = ["reproduce", "--parts", "map", "--quick", "--no-progress"]
    assert main([*argv, "--out", str(tmp_path / "a"), "--no-cache"]) == 0
    assert main([*argv, "--out", str(tmp_path / "b")]) == 0
    assert "wrote" in capsys.readouterr().out
    a = json.loads((tmp_path / "a" / "summary.json").read_text())
    b = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert _without_timings(a) == _without_timings(b) and "map" in a
