"""A recorded calibration: LabRecorder's XDF file, or a table, as EMG and its holds.

``soie emg calibrate`` reads a recording of the isometric calibration holds with
:func:`read_xdf` or :func:`read_emg_table`, then fits it with :mod:`soie.data.calibration`.

XDF (read with ``pyxdf``, the ``lsl`` extra)
    The EMG stream is found by name (or, without one, as the file's only stream of type
    ``EMG``), its flexor and extensor by label or index (:mod:`soie.data.streams`), values in
    mV from the channels' units; the holds by the ``hold_start`` / ``hold_end`` markers of
    the marker stream (by name, by default :data:`soie.data.streams.MARKER_STREAM_NAME`).
    Where the markers hold ``calibration_start`` / ``calibration_end`` phases, the holds of
    the last phase are used (a recalibration supersedes the one before). Timestamps are
    pyxdf's: clocks synchronised, jitter removed within each run of samples without a gap
    (a gap: consecutive samples more than ``gap_s`` apart). pyxdf's warnings go into the
    recording's notes, not to stderr.
A table (``--csv FILE`` / ``--parquet FILE``), one row per EMG sample
    ``time_s`` (s, increasing), ``flexor_mV``, ``extensor_mV`` (mV); optionally
    ``direction`` (``flexion`` / ``extension``, empty at rest) and ``level_Nm`` (the requested
    torque magnitude, Nm): a run of rows with the same direction and level is one hold.
    Without a ``direction`` column the holds are those of the paper's protocol
    (:func:`soie.analysis.emg.calibration_protocol`), timed from the first row.

The XDF container (github.com/sccn/xdf): the magic ``XDF:``, then chunks, each
``[NumLengthBytes: 1, 4 or 8][Length: that many bytes, little-endian, counting the tag and
the content][Tag: uint16][Content]``. Tags: 1 FileHeader (XML), 2 StreamHeader (StreamID
uint32, XML ``<info>`` with ``name``, ``type``, ``channel_count``, ``nominal_srate``,
``channel_format``, ``desc``), 3 Samples (StreamID, a variable-length sample count, then per
sample a timestamp byte count, 0 or 8, the float64 timestamp, and the values), 4 ClockOffset
(StreamID, collection time and offset, float64), 5 Boundary, 6 StreamFooter (StreamID, XML).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from soie._errors import InputError
from soie.analysis.emg import calibration_protocol
from soie.data.streams import (
    DEFAULT_EMG_CHANNELS,
    DIRECTIONS,
    MARKER_STREAM_NAME,
    decode_marker,
    emg_unit_scale,
    select_emg_channels,
)

__all__ = ["EmgRecording", "read_emg_table", "read_xdf"]

FloatArray = NDArray[np.float64]

_HOLD_COLUMNS = ["direction", "level_Nm", "start_s", "stop_s"]


@dataclass(frozen=True)
class EmgRecording:
    """The flexor and extensor EMG of a calibration and its holds.

    Attributes
    ----------
    time_s : ndarray, shape (n,)
        Sample times, s (increasing; the recording's own clock).
    emg_mV : ndarray, shape (n, 2)
        Flexor and extensor EMG, mV.
    fs_hz : float
        Sampling rate, Hz.
    holds : pandas.DataFrame
        One row per hold: ``direction``, ``level_Nm`` (Nm), ``start_s``, ``stop_s`` (s).
    source : dict
        Where it came from: ``file``, ``format``, stream names, channels (plain values).
    notes : list of str
        What the reader noticed (pyxdf's warnings, superseded calibration phases).
    """

    time_s: FloatArray
    emg_mV: FloatArray
    fs_hz: float
    holds: pd.DataFrame
    source: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def _names(streams: list[dict[str, Any]]) -> str:
    return ", ".join(f"{_info(s, 'name')!r} ({_info(s, 'type')})" for s in streams) or "none"


def _info(stream: dict[str, Any], key: str) -> str:
    value = stream["info"].get(key, [""])
    return str((value or [""])[0] or "")


def _channel_meta(stream: dict[str, Any], key: str) -> list[str | None] | None:
    try:
        chans = stream["info"]["desc"][0]["channels"][0]["channel"]
    except (KeyError, IndexError, TypeError):
        return None
    return [(c.get(key) or [None])[0] for c in chans]


class _Collect(logging.Handler):
    def __init__(self, level: int) -> None:
        super().__init__(level)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record)


def _load_xdf(path: Path, notes: list[str], gap_s: float) -> list[dict[str, Any]]:
    with open(path, "rb") as fh:
        if fh.read(4) != b"XDF:":
            raise InputError(f"{path} is not an XDF file (it does not start with 'XDF:')")
    try:
        import pyxdf
    except ImportError:
        raise InputError("reading XDF needs pyxdf: pip install 'soie[lsl]'") from None
    # pyxdf logs through logging; keep it off stderr and in the notes instead.
    logger = logging.getLogger("pyxdf")
    handler = _Collect(logging.WARNING)
    saved = (logger.level, logger.propagate)
    logger.addHandler(handler)
    logger.setLevel(logging.WARNING)
    logger.propagate = False
    try:
        streams, _ = pyxdf.load_xdf(
            str(path),
            dejitter_timestamps=True,
            jitter_break_threshold_seconds=gap_s,
            jitter_break_threshold_samples=1,
        )
    except Exception as exc:  # pyxdf raises plain Exceptions for broken files
        raise InputError(f"{path} cannot be read as XDF: {exc}") from None
    finally:
        logger.removeHandler(handler)
        logger.setLevel(saved[0])
        logger.propagate = saved[1]
    notes.extend(f"pyxdf: {r.getMessage()}" for r in handler.records)
    return list(streams)


def _pick(streams: list[dict[str, Any]], name: str | None, kind: str, path: Path) -> dict[str, Any]:
    if name is None:
        hits = [s for s in streams if _info(s, "type").upper() == kind.upper()]
        what = f"stream of type {kind}"
    else:
        hits = [s for s in streams if _info(s, "name") == name]
        what = f"stream named {name!r}"
    if len(hits) != 1:
        flag = "--emg-stream" if kind == "EMG" else "--marker-stream"
        many = "several" if hits else "no"
        raise InputError(
            f"{path.name} has {many} {what} (streams: {_names(streams)}): name one with {flag}"
        )
    return hits[0]


def _holds_from_markers(
    stamps: Iterable[float], texts: Iterable[str], notes: list[str]
) -> pd.DataFrame:
    """Pair hold_start / hold_end markers into holds (of the last calibration phase)."""
    phases: list[list[tuple[str, float, float, float]]] = [[]]
    in_phase, saw_phase = False, False
    open_hold: tuple[str, float, float] | None = None
    for t, text in zip(stamps, texts, strict=True):
        marker = decode_marker(text)
        f = marker.fields
        if marker.event == "calibration_start":
            phases.append([])
            in_phase = saw_phase = True
        elif marker.event == "calibration_end":
            in_phase = False
        elif marker.event == "hold_start":
            if open_hold is not None:
                raise InputError(
                    f"hold_start at {t:.3f} s while the hold of {open_hold[2]:.3f} s is open"
                )
            open_hold = (f["direction"], f["level_Nm"], float(t))
        elif marker.event == "hold_end":
            if open_hold is None or open_hold[:2] != (f["direction"], f["level_Nm"]):
                raise InputError(
                    f"hold_end at {t:.3f} s matches no open hold_start of that direction and level"
                )
            if in_phase or not saw_phase:
                phases[-1].append((*open_hold, float(t)))
            open_hold = None
    if open_hold is not None:
        raise InputError(f"the hold started at {open_hold[2]:.3f} s has no hold_end marker")
    complete = [p for p in phases if p]
    if not complete:
        raise InputError("the marker stream has no calibration holds (hold_start/hold_end markers)")
    if len(complete) > 1:
        notes.append(f"{len(complete)} calibration phases: the last one is used")
    return pd.DataFrame(complete[-1], columns=_HOLD_COLUMNS)


def read_xdf(
    path: str | Path,
    *,
    emg_stream: str | None = None,
    marker_stream: str = MARKER_STREAM_NAME,
    channels: tuple[str | int, str | int] = DEFAULT_EMG_CHANNELS,
    gap_s: float = 0.05,
) -> EmgRecording:
    """Read a calibration recorded by LabRecorder (see the module's docstring).

    Parameters
    ----------
    path : str or Path
        The ``.xdf`` file.
    emg_stream : str, optional
        Name of the EMG stream; by default the file's only stream of type ``EMG``.
    marker_stream : str
        Name of the marker stream.
    channels : (str or int, str or int)
        Flexor and extensor channel, labels or 0-based indices.
    gap_s : float
        Consecutive samples further apart than this (s) are a gap.

    Returns
    -------
    EmgRecording
        The EMG (mV) on the file's synchronised clock and the holds of the markers.

    Raises
    ------
    InputError
        For a file that is not XDF, lacks the named streams or the hold markers, or whose
        EMG stream is irregular or too short.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path} is not a file")
    notes: list[str] = []
    streams = _load_xdf(path, notes, float(gap_s))
    emg = _pick(streams, emg_stream, "EMG", path)
    markers = _pick(streams, marker_stream, "Markers", path)
    name = _info(emg, "name")
    if _info(markers, "channel_format") != "string":
        raise InputError(f"stream {marker_stream!r} of {path.name} does not carry string markers")
    if _info(emg, "channel_format") == "string":
        raise InputError(f"stream {name!r} of {path.name} carries strings, not EMG samples")
    fs = float(_info(emg, "nominal_srate") or 0)
    if not fs > 0:
        raise InputError(f"EMG stream {name!r} has no nominal sampling rate (irregular)")
    data = np.asarray(emg["time_series"], dtype=float)
    n_ch = int(_info(emg, "channel_count") or data.shape[1])
    idx = select_emg_channels(channels, _channel_meta(emg, "label"), n_ch, stream=name)
    units = _channel_meta(emg, "unit") or [None] * n_ch
    scale = np.array([emg_unit_scale(units[i]) for i in idx])
    holds = _holds_from_markers(
        np.asarray(markers["time_stamps"], dtype=float),
        [row[0] for row in markers["time_series"]],
        notes,
    )
    labels = _channel_meta(emg, "label") or [None] * n_ch
    return EmgRecording(
        time_s=np.asarray(emg["time_stamps"], dtype=float),
        emg_mV=data[:, list(idx)] * scale,
        fs_hz=fs,
        holds=holds,
        source={
            "file": str(path),
            "format": "xdf",
            "emg_stream": name,
            "marker_stream": marker_stream,
            "channels": {"flexor": labels[idx[0]] or idx[0], "extensor": labels[idx[1]] or idx[1]},
        },
        notes=notes,
    )


def read_emg_table(path: str | Path, *, kind: str | None = None) -> EmgRecording:
    """Read a calibration from a CSV or Parquet table (columns in the module's docstring).

    Parameters
    ----------
    path : str or Path
        The table.
    kind : {"csv", "parquet"}, optional
        Its format; by default from the suffix (``.parquet``, else CSV).

    Returns
    -------
    EmgRecording
        The EMG (mV) and its holds (from the ``direction`` / ``level_Nm`` columns, or the
        paper's protocol from the first row).

    Raises
    ------
    InputError
        For a missing column, non-increasing or non-finite times, or bad hold labels.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path} is not a file")
    if kind is None:
        kind = "parquet" if path.suffix.lower() == ".parquet" else "csv"
    if kind not in ("csv", "parquet"):
        raise InputError(f"table kind must be csv or parquet, got {kind!r}")
    try:
        df = pd.read_parquet(path) if kind == "parquet" else pd.read_csv(path)
    except Exception as exc:  # a malformed table: say so on one line
        first = (str(exc).splitlines() or [type(exc).__name__])[0]
        raise InputError(f"{path.name} cannot be read as {kind}: {first}") from None
    missing = [c for c in ("time_s", "flexor_mV", "extensor_mV") if c not in df.columns]
    if missing:
        raise InputError(f"{path.name} lacks the column(s) {', '.join(missing)}")
    t = df["time_s"].to_numpy(dtype=float)
    emg = df[["flexor_mV", "extensor_mV"]].to_numpy(dtype=float)
    if t.size < 2 or not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
        raise InputError(f"{path.name}: time_s must be finite and increasing")
    if not np.all(np.isfinite(emg)):
        raise InputError(f"{path.name}: flexor_mV and extensor_mV must be finite (drop gaps)")
    fs = 1.0 / float(np.median(np.diff(t)))
    if "direction" in df.columns:
        if "level_Nm" not in df.columns:
            raise InputError(f"{path.name} has a direction column but no level_Nm column")
        direction = np.array(["" if pd.isna(v) else str(v).strip() for v in df["direction"]])
        bad = sorted(set(direction) - {"", *DIRECTIONS})
        if bad:
            raise InputError(f"{path.name}: direction {str(bad[0])!r} is not flexion or extension")
        level = df["level_Nm"].to_numpy(dtype=float)
        key = [f"{d}|{lv}" if d else "" for d, lv in zip(direction, level, strict=True)]
        rows = []
        start = 0
        for k in range(1, len(key) + 1):
            if k == len(key) or key[k] != key[start]:
                if key[start]:
                    if not (math.isfinite(level[start]) and level[start] >= 0):
                        raise InputError(f"{path.name}: level_Nm must be >= 0 Nm in holds")
                    rows.append((direction[start], level[start], t[start], t[k - 1] + 1 / fs))
                start = k
        holds = pd.DataFrame(rows, columns=_HOLD_COLUMNS)
        if holds.empty:
            raise InputError(f"{path.name}: no row has a direction: there are no holds")
    else:
        holds = calibration_protocol().segments()
        holds[["start_s", "stop_s"]] += t[0]
    source = {
        "file": str(path),
        "format": kind,
        "emg_stream": None,
        "channels": {"flexor": "flexor_mV", "extensor": "extensor_mV"},
    }
    return EmgRecording(time_s=t, emg_mV=emg, fs_hz=fs, holds=holds, source=source)
