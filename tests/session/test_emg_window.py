"""A trial's EMG window waits for the samples stamped before its end (no LSL needed: the
reader thread's chunks are fed by hand, as it would append them)."""

from __future__ import annotations

import threading
import time
import types

import numpy as np

from soie.session import lsl_link
from soie.session.lsl_link import LslSession

FS = 1000.0


def _chunk(k0: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Samples k0 .. k0 + n - 1, stamped k / FS s."""
    ts = (k0 + np.arange(n)) / FS
    return ts, np.column_stack([ts, -ts])  # values that name their own stamps


def _feed(link: LslSession, chunk: tuple[np.ndarray, np.ndarray], after_s: float) -> None:
    def run() -> None:
        time.sleep(after_s)
        with link._lock:
            link._chunks.append(chunk)

    threading.Thread(target=run, daemon=True).start()


def test_a_window_waits_for_emg_that_a_loaded_reader_gets_late() -> None:
    link = LslSession("S1", outlets=False)
    link._chunks.append(_chunk(10_000, 700))  # 10.0 .. 10.699 s came in time
    # The rest of the 1 s trial and the first sample after it reach the reader 0.3 s after
    # the trial's end (a loaded machine): the window still holds all of the trial.
    lag_s = 0.3
    assert lag_s < lsl_link._SETTLE_S
    t = time.monotonic()  # before the feed starts its clock: the wait is at least lag_s
    _feed(link, _chunk(10_700, 310), lag_s)
    w = link.emg_window(10.0, 11.0)
    waited = time.monotonic() - t
    np.testing.assert_array_equal(w["lsl_time_s"], (10_000 + np.arange(1000)) / FS)
    np.testing.assert_array_equal(w["emg_flexor_mV"], w["lsl_time_s"])
    assert lag_s <= waited < lsl_link._SETTLE_S + 1.0  # up to the first sample past the end
    # The samples at or after the end are kept for the next window.
    w2 = link.emg_window(11.0, 11.005)
    np.testing.assert_array_equal(w2["lsl_time_s"], (11_000 + np.arange(5)) / FS)


def test_a_window_does_not_wait_once_a_sample_past_its_end_is_in(monkeypatch) -> None:
    link = LslSession("S1", outlets=False)
    link._chunks.append(_chunk(10_000, 1001))
    sleeps: list[float] = []
    clock = types.SimpleNamespace(monotonic=time.monotonic, sleep=sleeps.append)
    monkeypatch.setattr(lsl_link, "time", clock)  # this module's time only
    w = link.emg_window(10.0, 11.0)
    assert len(w) == 1000 and sleeps == []
