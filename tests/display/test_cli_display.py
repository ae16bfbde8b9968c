"""``soie display --check`` and the display flags of ``soie session run``; the lab bench."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from soie.bench import run_suite


def _soie(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "soie", *args],
        capture_output=True,
        text=True,
        timeout=120,
        env=env or os.environ.copy(),
    )


def test_display_check_reports_the_screens_timing(xvfb: str) -> None:
    p = _soie("display", "--check", "--seconds", "1", "--window", "--json")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    for k in ("refresh_hz", "frame_interval_median_ms", "frame_interval_p99_ms"):
        assert d[k] > 0
    assert d["frames"] > 30 and 0 <= d["dropped_frames"] < d["frames"]
    # Xvfb has no vertical blank: the window paced itself to the rig's 60 Hz. 5 %: the
    # tolerance of a refresh that is reported off.
    assert d["vsync"] is False and abs(d["refresh_hz"] - 60.0) < 3.0
    assert d["frame_interval_median_ms"] == pytest.approx(1000.0 / 60.0, rel=0.05)


def test_bad_display_input_is_one_line_and_exit_2(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    for args in (
        ("display",),
        ("display", "--check", "--seconds", "0"),
        ("display", "--check", "--seconds", "1"),  # no X display here
        ("session", "run", "--participant", "P01", "--store", str(tmp_path), "--window"),
    ):
        p = _soie(*args, env=env)
        assert p.returncode == 2, (args, p.stderr)
        assert len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr, p.stderr


@pytest.mark.slow
def test_lab_bench_keys(xvfb: str) -> None:
    d = run_suite("lab")
    for k in (
        "display_frame_interval_p99_ms",
        "display_state_latency_median_ms",
        "display_state_latency_p99_ms",
        "loop_late_fraction",
        "loop_late_fraction_with_display",
    ):
        assert k in d and d[k] == d[k], k  # measured, not NaN
    assert 0 <= d["loop_late_fraction"] <= 1 and d["display_frames"] > 100
    # a flip shows a sample stamped before it
    assert d["display_state_latency_median_ms"] > 0
