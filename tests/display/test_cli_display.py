"""``soie display --check`` and the display flags of ``soie session run``; the lab bench."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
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
    # Xvfb has no vertical blank: the window paced itself to the rig's 60 Hz, and that is the
    # refresh it reports (the grid itself is checked on a simulated clock, test_pacing.py).
    # Paced, it cannot flip more often than the grid's deadlines in the second of flips.
    period_ms = 1000.0 / 60.0
    assert d["vsync"] is False and d["refresh_hz"] == pytest.approx(60.0, rel=1e-12)
    assert d["frames"] <= 60 * 1 + 2
    # Unpaced, a flip under Xvfb takes about 1 ms: a median under the period less 5 % (the
    # tolerance of a refresh reported off) means no pacing. On a loaded machine flips come
    # late by varying amounts and some miss their deadline (two periods); with a fifth of the
    # intervals dropped, the median is a higher quantile of the jittered one-period ones:
    # 18.1 ms with 11 of 51 dropped beside 8 busy processes on 2 cores, 18.9 ms once in CI.
    # Only most frames dropped would take it past 1.5 periods.
    assert 0.95 * period_ms <= d["frame_interval_median_ms"] < 1.5 * period_ms, d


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


def test_every_flip_is_published_on_the_soie_display_stream(xvfb: str, tmp_path: Path) -> None:
    """The screen's process publishes each flip on LSL, stamped on LSL's clock."""
    from soie.device.lsl import configure_lsl, liblsl_problem

    if liblsl_problem() is not None:
        pytest.skip(f"liblsl cannot load: {liblsl_problem()}")
    import pylsl

    from soie.data.frames import DISPLAY_CHANNELS, read_frames
    from soie.data.live import LiveWriter, clock_s

    configure_lsl(known_peers=["127.0.0.1"], resolve_scope="machine")
    w = LiveWriter()
    spool = tmp_path / "frames.bin"
    cmd = [sys.executable, "-m", "soie.display", "--channel", w.name, "--window"]
    proc = subprocess.Popen([*cmd, "--spool", str(spool)], stdout=subprocess.PIPE)
    try:
        w.publish(stamp_s=clock_s(), phase="trial", trial=0, target_deg=2.0, human_deg=1.0)
        found: list = []
        end = time.monotonic() + 30.0
        while not found and time.monotonic() < end:
            streams = pylsl.resolve_byprop("source_id", w.name, 1, 2.0)
            found = [s for s in streams if s.type() == "Display"]
        assert found, "no soie-display stream"
        assert found[0].name() == "soie-display"
        assert found[0].channel_count() == len(DISPLAY_CHANNELS)
        inlet = pylsl.StreamInlet(found[0])
        x, ts = [], []
        end = time.monotonic() + 30.0
        while len(ts) < 30 and time.monotonic() < end:  # capped: a dead screen fails, not hangs
            chunk, stamps = inlet.pull_chunk(timeout=1.0)
            x += chunk
            ts += stamps
    finally:
        w.publish(display_stop=1)
        proc.wait(20.0)
        w.close()
    assert len(ts) >= 30, "the screen stopped flipping"
    x_ = np.asarray(x)
    frames = x_[:, DISPLAY_CHANNELS.index("frame")]
    assert np.all(np.diff(frames) == 1)  # one sample per flip, none missing
    assert np.allclose(x_[:, DISPLAY_CHANNELS.index("target_shown_deg")], 2.0)
    recs, _ = read_frames(spool)  # the spool holds the same flips with the same stamps
    by_frame = dict(zip(recs["frame"].tolist(), recs["flip_time_s"].tolist(), strict=True))
    for f, t in zip(frames, ts, strict=True):
        assert by_frame[int(f)] == pytest.approx(t, abs=1e-9)
