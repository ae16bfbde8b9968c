"""soie.report.claims_steps: a claims run as steps, the same bits on one process or several."""

from __future__ import annotations

import multiprocessing

import numpy as np
import pytest

from soie._errors import InputError
from soie.report.claims import measure
from soie.report.claims_choices import VARIANTS
from soie.report.claims_steps import (
    Measurer,
    Prefetch,
    case_steps,
    plan,
    start,
    step_label,
)
from soie.report.store import ResultStore

#: Steps that are cheap under --quick (0.1-0.3 s each: two robot-robot runs of 27 trials,
#: the human-human prediction with its seeded swarm fit, a closed-form map).
CHEAP = [
    ("robot_robot", "paper", True, 1.0),
    ("robot_robot", "paper", False, 1.0),
    ("human_human", "paper"),
    ("map", "plant", 0.5),
]


def _equal(a: dict, b: dict) -> None:
    assert list(a) == list(b)
    for k in a:
        x, y = a[k], b[k]
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.tobytes() == y.tobytes(), k
        else:
            assert repr(x) == repr(y), k  # the same bits, NaN included


def test_a_default_case_runs_every_part_a_variant_only_its_own() -> None:
    assert case_steps("paper", "") == [
        ("map", "paper", 1.0),
        ("robot_robot", "paper", True, 1.0),
        ("human_human", "paper"),
        ("human_robot", "paper", "white"),
    ]
    # The human-human closed form is a one-agent model: no step under a two-agent reading.
    assert ("human_human", "dyad") not in case_steps("dyad", "")
    assert case_steps("plant", "no_hand") == [("robot_robot", "plant", False, 1.0)]
    assert case_steps("plant", "motor_double") == [
        ("map", "plant", 2.0),
        ("robot_robot", "plant", True, 2.0),
    ]
    assert case_steps("plant", "markov") == [("human_robot", "plant", "markov")]


def test_the_plan_has_each_case_once_and_the_pairs_once_per_haptic_model() -> None:
    cases = plan(("paper", "plant"), tuple(VARIANTS), "any")
    ids = [c for c, _ in cases]
    assert len(ids) == len(set(ids)) == 2 * (1 + len(VARIANTS)) + 2
    assert dict(cases)[("any", "")] == [("dyad", "white")]
    assert dict(cases)[("any", "markov")] == [("dyad", "markov")]
    assert dict(plan(("paper",), (), "any")).keys() == {("paper", ""), ("any", "")}


def test_labels_name_the_step() -> None:
    assert step_label(("map", "dyad", 0.5)) == "map dyad motor x0.5"
    assert step_label(("robot_robot", "paper", False, 2.0)) == "robot_robot paper no hand motor x2"
    assert step_label(("dyad", "markov")) == "human_human_dyad markov"
    assert step_label(("human_robot", "plant", "white")) == "human_robot plant white"


@pytest.mark.parametrize(
    "start_method",
    [
        pytest.param(
            "fork",
            marks=pytest.mark.skipif(
                "fork" not in multiprocessing.get_all_start_methods(), reason="no fork here"
            ),
        ),
        "spawn",
    ],
)
def test_steps_on_another_process_are_the_bits_of_one_process(start_method: str) -> None:
    # One other process holds one step at a time, from the front of the queue; this one
    # takes steps back from the end and computes them here. Every value is the bits of a
    # run on one process (made afterwards, so that a forked process inherits none of it).
    store = ResultStore(0, True)
    prefetch = Prefetch(store, CHEAP, workers=2, start_method=start_method)
    # The longest kinds first (by the times measured of each kind), the given order within
    # a kind.
    assert prefetch.workers == 1
    assert prefetch.steps == [CHEAP[3], CHEAP[2], CHEAP[0], CHEAP[1]]
    said: list[str] = []
    here = Measurer(store, said.append)
    prefetch.collect(here)
    # The other process had the map from the start, so this one never computed it, and it
    # computed no step twice.
    assert step_label(CHEAP[3]) not in said and len(said) == len(set(said))
    one = Measurer(ResultStore(0, True), lambda _label: None)
    for s in CHEAP:
        assert Measurer.key(s) in store
        _equal(here.values(s), one.values(s))
    # Every step has its time, whichever process computed it.
    assert set(here.seconds) == {step_label(s) for s in CHEAP}


def test_a_step_failing_on_another_process_fails_the_collect_and_names_the_step() -> None:
    bad = ("map", "no such reading", 1.0)
    store = ResultStore(0, True)
    prefetch = Prefetch(store, [bad, CHEAP[3]], workers=2)
    with pytest.raises(InputError) as err:
        prefetch.collect(Measurer(store, lambda _label: None))
    assert "map no such reading motor x1" in "".join(getattr(err.value, "__notes__", []))
    assert prefetch.workers == 1 and prefetch.steps == []  # closed


def test_one_worker_starts_nothing_and_known_steps_are_skipped() -> None:
    store = ResultStore(0, True)
    assert Prefetch(store, CHEAP, workers=1).workers == 0
    m = Measurer(store, lambda _label: None)
    m.values(CHEAP[0])
    p = start(store, ["paper"], (), workers=1)
    assert p.workers == 0 and p.steps == []
    p = Prefetch(store, [CHEAP[0], CHEAP[0]], workers=4)
    assert p.workers == 0  # the only step is in the store already


def test_measure_refuses_a_bad_worker_count_and_another_stores_prefetch() -> None:
    with pytest.raises(InputError, match="--workers must be an integer >= 1"):
        measure(("paper",), quick=True, variants=(), workers=0)
    other = Prefetch(ResultStore(0, True), [], workers=1)
    with pytest.raises(InputError, match="another store"):
        measure(("paper",), quick=True, variants=(), store=ResultStore(0, True), prefetch=other)


def test_a_stored_value_is_never_replaced() -> None:
    store = ResultStore(0, True)
    store.put(("x",), 1)
    with pytest.raises(KeyError, match="holds"):
        store.put(("x",), 2)
    assert store.get(("x",)) == 1


def test_the_parts_leave_only_their_own_steps_to_this_process() -> None:
    from soie.report.reproduce import _parts_steps

    names = ("map", "robot_robot", "human_human", "human_robot", "beyond", "claims")
    assert _parts_steps(names, "paper") == {
        ("robot_robot", "paper", True, 1.0),
        ("human_human", "paper"),
        ("dyad", "white"),
        ("human_robot", "paper", "white"),
    }
    # The human-human part shows the paper reading's closed form under a reading that
    # does not model it; parts after the claims part have not run when it measures.
    assert ("human_human", "paper") in _parts_steps(names, "dyad")
    assert _parts_steps(("claims", "robot_robot"), "paper") == set()


@pytest.mark.parametrize("argv", [["reproduce"], ["claims", "--out", "x"]])
def test_the_commands_refuse_zero_workers(
    argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    from soie.cli import main

    with pytest.raises(SystemExit) as exit_:
        main([*argv, "--workers", "0"])
    err = capsys.readouterr().err.strip().splitlines()
    assert exit_.value.code == 2
    assert err[-1].startswith("soie") and "--workers" in err[-1] and "must be >= 1" in err[-1]
    assert not any("Traceback" in line for line in err)


def test_the_default_is_the_cpus_available() -> None:
    from soie.cli import build_parser
    from soie.parallel import MAX_DEFAULT_WORKERS, available_cpus

    args = build_parser().parse_args(["reproduce"])
    assert args.workers == min(available_cpus(), MAX_DEFAULT_WORKERS) >= 1
