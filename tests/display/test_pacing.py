"""The self-paced window's flips keep to the expected refresh's grid, on a simulated clock.

Under Xvfb the flips' timing is the machine's load as much as the code's; here the clock
only moves when the window sleeps or draws, so the grid itself is checked exactly.
"""

from __future__ import annotations

import collections
import itertools
import math

import pytest

from soie.display import window as window_mod
from soie.display.geometry import ScreenGeometry
from soie.display.window import ParticipantWindow

PERIOD = 1.0 / 60.0


class _Clock:
    def __init__(self) -> None:
        self.t = 100.0
        self.flips: list[float] = []

    def perf_counter(self) -> float:
        return self.t

    def sleep(self, s: float) -> None:
        # a sleep overshoots by 0.3 ms, as an OS's does; sleep(0) still passes time
        self.t += max(s, 0.0) + 3e-4


class _Win:
    def __init__(self, clock: _Clock) -> None:
        self.clock = clock

    def flip(self) -> None:
        self.clock.flips.append(self.clock.t)


@pytest.fixture
def paced(monkeypatch: pytest.MonkeyPatch) -> tuple[ParticipantWindow, _Clock]:
    clock = _Clock()
    monkeypatch.setattr(window_mod.time, "perf_counter", clock.perf_counter)
    monkeypatch.setattr(window_mod.time, "sleep", clock.sleep)
    monkeypatch.setattr(window_mod, "clock_s", lambda: clock.t)
    w = object.__new__(ParticipantWindow)  # the pacing only: no pyglet window
    w.win = _Win(clock)
    w.geometry = ScreenGeometry()  # 60 Hz expected
    w.vsync = False
    w._period = PERIOD
    w._deadline = clock.t
    w._last_flip = clock.t
    w._woke = 0.0
    w._draws = collections.deque(maxlen=60)
    return w, clock


def test_flips_keep_to_the_grid_and_a_late_one_waits_for_the_next_deadline(paced) -> None:
    w, clock = paced
    t0 = clock.t
    # draw times, s: short ones, then one over a period (a missed deadline), then short
    draws = [0.002] * 5 + [0.025] + [0.003] * 5 + [0.04] + [0.001] * 3
    for d in draws:
        w.wait_to_draw(PERIOD)
        clock.t += d
        w.flip()
    slots = [(f - t0) / PERIOD for f in clock.flips]
    # each flip waits for its deadline and leaves at most the sleep's overshoot behind
    for s in slots:
        assert s - math.floor(s) < 0.3e-3 / PERIOD + 1e-9, slots
    k = [math.floor(s) for s in slots]
    gaps = [b - a for a, b in itertools.pairwise(k)]
    # One period between flips, except where a draw ends past its deadline: it flips on the
    # first deadline not yet past. The 25 ms draw starts 4 ms before its deadline (the lead
    # kept for a 2 ms draw) and ends 21 ms after it, past the next one too: 3 periods. From
    # then on the lead is 90 % of a period (1.5 times the slowest draw, capped), so a 3 ms
    # draw makes its deadline, and the 40 ms one ends 2.5 periods on: 3 periods.
    assert gaps == [1] * 4 + [3] + [1] * 5 + [3] + [1] * 3, gaps


def test_the_paced_refresh_is_the_grids(paced, monkeypatch: pytest.MonkeyPatch) -> None:
    # Flipping unpaced takes 1 ms: the window paces itself and reports the grid's 60 Hz.
    # Then every draw takes 20 ms, as on a machine too loaded to keep up: each flip waits
    # for the second deadline, and a median of those flips would say 30 Hz.
    w, clock = paced
    w.vsync = True
    w.events = lambda: None
    draws = iter([0.001] * 71 + [0.02] * 200)
    w.draw = lambda sc: setattr(clock, "t", clock.t + next(draws))
    timing = w.measure_refresh()
    assert w.vsync is False and timing.refresh_hz == pytest.approx(60.0, rel=1e-12)
