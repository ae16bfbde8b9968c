"""The lab suite's console part: the 1 kHz loop with a console and a client attached."""

from __future__ import annotations

from soie.bench.lab import TARGETS, lab_loop
from soie.bench.lab_console import bench_console


def test_a_connected_client_gets_the_traces_at_least_20_times_a_second() -> None:
    d = bench_console(lab_loop, 3.0)
    assert set(d) == {
        "loop_late_fraction_with_console",
        "console_update_hz",
        "console_samples_hz",
        "console_state_hz",
    }
    # The console pushes samples every 40 ms (25 Hz) and a state every 250 ms (4 Hz); the
    # issue's floor is 20 Hz. Its samples come from a 100 Hz read of the live channel, fed
    # at 1 kHz by the loop: more than 20 a second even on a busy machine.
    assert d["console_update_hz"] >= 20.0
    assert 2.0 <= d["console_state_hz"] <= 5.0
    assert d["console_samples_hz"] > 20.0
    assert 0.0 <= d["loop_late_fraction_with_console"] <= 1.0
    assert "loop_late_fraction_with_console" in TARGETS
