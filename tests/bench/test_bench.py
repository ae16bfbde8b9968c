"""The benchmark package: its timers and the suite dispatch (the suites run in `soie bench`)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from soie._errors import InputError
from soie.bench import SUITES, run_suite
from soie.bench.timing import peak_traced_MiB, timed_median


def test_suites_by_name() -> None:
    assert list(SUITES) == ["core", "sim", "beyond", "lab"]


def test_timed_median_calls_once_more_than_it_times() -> None:
    calls = []
    t = timed_median(lambda: calls.append(1), 4)
    assert len(calls) == 5  # one warm-up call
    assert t >= 0.0
    timed_median(lambda: calls.append(1), 0)  # at least one timed call
    assert len(calls) == 7


def test_peak_traced_memory_sees_a_numpy_allocation() -> None:
    peak = peak_traced_MiB(lambda: np.ones(2**20))  # 8 MiB of float64
    assert 7.9 < peak < 9.0


@pytest.mark.parametrize(
    ("name", "repeat", "message"),
    [("gpu", None, "unknown benchmark suite"), ("core", 0, "--repeat must be >= 1")],
)
def test_bad_suite_or_repeat(name: str, repeat: int | None, message: str) -> None:
    with pytest.raises(InputError, match=message):
        run_suite(name, repeat=repeat)


def test_reproduce_keys_come_from_one_full_and_one_quick_run() -> None:
    from soie.bench.sim import TARGETS, bench_reproduce
    from soie.parallel import default_workers

    asked: list[tuple[bool, int | None]] = []

    def fake(quick: bool, workers: int | None) -> float:
        asked.append((quick, workers))
        return {(False, None): 7.0, (True, None): 2.0, (True, 1): 3.0}[(quick, workers)]

    assert bench_reproduce(fake) == {
        "reproduce_full_s": 7.0,
        "reproduce_quick_s": 2.0,
        "reproduce_quick_1proc_s": 3.0,
        "reproduce_quick_ratio": 1.5,
        "reproduce_workers": float(default_workers()),
    }
    assert asked == [(False, None), (True, None), (True, 1)]
    assert TARGETS["reproduce_full_s"] == 60.0 and TARGETS["reproduce_quick_s"] == 20.0


def test_reproduce_child_times_a_real_reproduce() -> None:
    # The child the keys run, on the map part alone (the keys run every part).
    from soie.bench.sim import reproduce_child

    t0 = time.perf_counter()
    wall = reproduce_child(True, parts=("map",))
    assert 0.0 < wall <= time.perf_counter() - t0
