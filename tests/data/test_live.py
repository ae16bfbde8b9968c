"""The live session-state channel (soie.data.live): no torn reads across processes, latency."""

from __future__ import annotations

import itertools
import math
import multiprocessing as mp
import time

import numpy as np
import pytest

from soie import InputError
from soie.data.live import (
    PHASES,
    STATE_DTYPE,
    LiveReader,
    LiveWriter,
    phase_code,
    phase_name,
    state_name,
)

_FLOATS = [k for k in STATE_DTYPE.names or () if STATE_DTYPE[k].kind == "f"]


def _write_many(name: str, n: int, go: mp.synchronize.Event) -> None:
    ch = LiveReader(name)  # writes the state slot from this process, as a session would
    go.wait(5.0)
    for k in range(n):
        ch.state.write({"cycle": k, **dict.fromkeys(_FLOATS, float(k))})
    ch.close()


def test_state_round_trip_and_defaults() -> None:
    w = LiveWriter()
    r = LiveReader(w.name)
    try:
        s = r.state_sample()
        assert s["trial"] == -1 and s["cycle"] == -1 and math.isnan(s["target_deg"])
        w.publish(target_deg=3.5, phase="countdown", countdown_s=1.25, trial=4)
        w.publish(human_deg=-2.0)  # the other fields stay as last published
        s = r.state_sample()
        assert (s["target_deg"], s["human_deg"], s["trial"]) == (3.5, -2.0, 4)
        assert phase_name(s["phase"]) == "countdown" and s["countdown_s"] == 1.25
        assert r.trial_dots() is None
        w.publish_dots(4, np.arange(3.0), np.ones(3), -np.arange(3.0), 20.0)
        d = r.trial_dots()
        assert d is not None and d["trial"] == 4 and d["duration_s"] == 20.0
        np.testing.assert_array_equal(d["vertical_mm"], [0.0, -1.0, -2.0])
        r.request_pause()
        r.request_pause()
        r.report(frames=10, refresh_hz=60.0)
        b = w.back_sample()
        assert (b["pause_requests"], b["frames"], b["refresh_hz"]) == (2, 10, 60.0)
    finally:
        r.close()
        w.close()
    with pytest.raises(InputError, match="no live session channel"):
        LiveReader(w.name)  # the writer unlinked it


def test_names_and_codes() -> None:
    assert [phase_name(phase_code(p)) for p in PHASES] == list(PHASES)
    assert phase_name(99) == "?" and state_name(2) == "paused" and state_name(-1) == "?"
    with pytest.raises(InputError, match="unknown phase"):
        phase_code("controller")
    assert not any("controller" in n or "soie" in n for n in STATE_DTYPE.names or ())


def test_reader_never_sees_a_torn_sample_from_another_process() -> None:
    """A writer process hammers the state; every sample read has all its fields equal."""
    w = LiveWriter()
    r = LiveReader(w.name)
    ctx = mp.get_context("spawn")
    go = ctx.Event()
    n = 200_000
    proc = ctx.Process(target=_write_many, args=(w.name, n, go))
    proc.start()
    seen: list[int] = []
    try:
        time.sleep(0.05)
        go.set()
        deadline = time.monotonic() + 60.0
        while proc.is_alive() and time.monotonic() < deadline:
            rec, _ = r.state.read()
            k = int(rec["cycle"][0])
            vals = np.array([rec[f][0] for f in _FLOATS])
            if k >= 0:
                # A torn read mixes two cycles: some fields k, others k +- 1.
                assert np.all(vals == float(k)), (k, vals)
                seen.append(k)
        proc.join(10.0)
    finally:
        r.close()
        w.close()
    assert proc.exitcode == 0
    # The reader saw the writer at many different places (it was really concurrent) and
    # never went backwards.
    assert len(set(seen)) > 20, len(set(seen))
    assert all(b >= a for a, b in itertools.pairwise(seen))
