"""Recorded calibrations: XDF files (written here), tables, gaps, and ``soie emg calibrate``.

The XDF files are made by :func:`write_xdf`, a minimal writer of the XDF 1.0 container
(github.com/sccn/xdf), which is all LabRecorder's files are:

- the magic bytes ``XDF:``;
- then chunks, each ``[NumLengthBytes][Length][Tag][Content]``: NumLengthBytes is 1, 4 or 8,
  the byte count of Length; Length (little-endian) counts the 2-byte Tag and the Content;
- Tag 1 **FileHeader**: XML ``<info><version>1.0</version></info>``;
- Tag 2 **StreamHeader**: StreamID (uint32), then XML ``<info>`` with ``name``, ``type``,
  ``channel_count``, ``nominal_srate``, ``channel_format`` (``double64`` or ``string``) and
  ``desc`` (``<channels><channel><label>…</label><unit>…</unit></channel>…``);
- Tag 3 **Samples**: StreamID, then the sample count as a variable-length integer (a byte
  1/4/8 and that many bytes), then per sample ``[TimestampBytes = 8][float64 timestamp]``
  and the values: float64 per channel, or for strings a variable-length byte count and the
  UTF-8 bytes;
- Tag 4 **ClockOffset**: StreamID, collection time and offset (float64 each; offsets 0 here:
  one clock);
- Tag 6 **StreamFooter**: StreamID, XML with ``first_timestamp``, ``last_timestamp``,
  ``sample_count``.

The recordings are synthetic: each muscle's EMG is :func:`soie.analysis.emg.synthetic_emg`
whose envelope during a hold of torque tau is ``(tau - b) / a``, for known ``a, b``.
"""

from __future__ import annotations

import importlib.util
import json
import math
import struct
import subprocess
import sys
from pathlib import Path
from typing import Any
from xml.sax.saxutils import escape

import numpy as np
import pandas as pd
import pytest

from soie._errors import InputError
from soie.analysis.emg import CalibrationProtocol, synthetic_emg
from soie.data.calibration import fit_holds, save_calibration
from soie.data.streams import encode_marker
from soie.data.xdf import read_emg_table, read_xdf

#: The tests that read XDF need pyxdf (the lsl extra); the table tests need nothing optional.
needs_pyxdf = pytest.mark.skipif(
    importlib.util.find_spec("pyxdf") is None,
    reason="pyxdf is not installed: pip install 'soie[lsl]' to read XDF files",
)

FS = 1000.0
TRUE = {"flexor": (20.0, 0.3), "extensor": (15.0, 0.5)}  # a (Nm/mV), b (Nm)
PROTOCOL = CalibrationProtocol(rest_s=1.5, hold_s=2.0)
T0 = 1000.0  # the recording's clock at its first sample, s


# ---------------------------------------------------------------------------- the writer


def _varlen(n: int) -> bytes:
    if n < 256:
        return b"\x01" + struct.pack("<B", n)
    if n < 2**32:
        return b"\x04" + struct.pack("<I", n)
    return b"\x08" + struct.pack("<Q", n)


def _chunk(tag: int, content: bytes) -> bytes:
    body = struct.pack("<H", tag) + content
    return _varlen(len(body)) + body


def _header(stream: dict[str, Any]) -> bytes:
    chans = ""
    if stream.get("labels"):
        units = stream.get("units") or [""] * len(stream["labels"])
        chans = "<channels>" + "".join(
            f"<channel><label>{escape(lab)}</label><unit>{escape(u)}</unit></channel>"
            for lab, u in zip(stream["labels"], units, strict=True)
        )
        chans += "</channels>"
    strings = stream.get("strings", False)
    n_ch = 1 if strings else np.asarray(stream["data"]).shape[1]
    return (
        f'<?xml version="1.0"?><info><name>{escape(stream["name"])}</name>'
        f"<type>{escape(stream['type'])}</type><channel_count>{n_ch}</channel_count>"
        f"<nominal_srate>{stream.get('srate', 0)}</nominal_srate>"
        f"<channel_format>{'string' if strings else 'double64'}</channel_format>"
        f"<created_at>{T0}</created_at><desc>{chans}</desc></info>"
    ).encode()


def write_xdf(path: Path, streams: list[dict[str, Any]], chunk: int = 250) -> Path:
    """Write streams (name, type, srate, time, data; strings=True for markers) as XDF."""
    out = [b"XDF:", _chunk(1, b'<?xml version="1.0"?><info><version>1.0</version></info>')]
    for sid, stream in enumerate(streams, start=1):
        out.append(_chunk(2, struct.pack("<I", sid) + _header(stream)))
    for sid, stream in enumerate(streams, start=1):
        sidb = struct.pack("<I", sid)
        ts = np.asarray(stream["time"], dtype=float)
        for a in range(0, ts.size, chunk):
            b = min(ts.size, a + chunk)
            body = [sidb, _varlen(b - a)]
            for k in range(a, b):
                body.append(b"\x08" + struct.pack("<d", ts[k]))
                if stream.get("strings"):
                    text = stream["data"][k].encode()
                    body.append(_varlen(len(text)) + text)
                else:
                    body.append(np.asarray(stream["data"][k], dtype="<f8").tobytes())
            out.append(_chunk(3, b"".join(body)))
        out.append(_chunk(4, sidb + struct.pack("<dd", ts[-1], 0.0)))
    for sid, stream in enumerate(streams, start=1):
        ts = np.asarray(stream["time"], dtype=float)
        footer = (
            f'<?xml version="1.0"?><info><first_timestamp>{ts[0]}</first_timestamp>'
            f"<last_timestamp>{ts[-1]}</last_timestamp><sample_count>{ts.size}</sample_count>"
            "</info>"
        ).encode()
        out.append(_chunk(6, struct.pack("<I", sid) + footer))
    path.write_bytes(b"".join(out))
    return path


# ------------------------------------------------------------------------- the recording


def _activation(u_mV: np.ndarray, gain: float = 1.0, base: float = 0.005) -> np.ndarray:
    """The activation whose expected envelope (mV) is u (inverts expected_envelope)."""
    s = np.asarray(u_mV) / math.sqrt(2 / math.pi)
    return np.sqrt(np.maximum(s**2 - base**2, 0.0)) / gain


def recording(seed: int = 0, fs: float = FS, protocol: CalibrationProtocol = PROTOCOL) -> dict:
    """Times (s, from T0), EMG (n, 2; mV) and the holds of a synthetic calibration."""
    t, flex_Nm, ext_Nm = protocol.target_torques(fs)
    rest = 0.006  # mV: a resting envelope just above the electrode noise
    u = []
    for (a, b), tau in zip(TRUE.values(), (flex_Nm, ext_Nm), strict=True):
        u.append(np.where(tau > 0, (tau - b) / a, rest))
    emg = synthetic_emg(_activation(np.stack(u)), fs, seed).T
    return {"time": T0 + t, "emg": emg, "holds": protocol.segments()}


def _markers(holds: pd.DataFrame, *, phases: int = 1) -> tuple[list[float], list[str]]:
    times, texts = [T0 - 1.0], [encode_marker("session_start", session="S1", participant="P1")]
    for _ in range(phases):
        times.append(T0 + 0.1)
        texts.append(encode_marker("calibration_start", participant="P1"))
        for h in holds.itertuples(index=False):
            for edge, at in (("hold_start", h.start_s), ("hold_end", h.stop_s)):
                times.append(T0 + at)
                texts.append(encode_marker(edge, direction=h.direction, level_Nm=h.level_Nm))
        times.append(T0 + holds["stop_s"].max() + 0.5)
        texts.append(encode_marker("calibration_end", participant="P1"))
    return times, texts


def make_xdf(path: Path, rec: dict, *, keep: np.ndarray | None = None, **kw: Any) -> Path:
    """The recording as LabRecorder would write it (3 EMG channels, in uV; the markers)."""
    t, emg = rec["time"], rec["emg"]
    if keep is not None:
        t, emg = t[keep], emg[keep]
    data = np.column_stack([np.zeros_like(t), emg[:, 1], emg[:, 0]]) * 1000.0  # uV
    m_t, m_text = _markers(rec["holds"], phases=kw.pop("phases", 1))
    streams = [
        {
            "name": kw.pop("emg_name", "Amp EMG"),
            "type": kw.pop("emg_type", "EMG"),
            "srate": FS,
            "time": t,
            "data": data,
            "labels": ["EOG", "ECRL", "FCR"],
            "units": ["microvolts"] * 3,
        },
        {
            "name": kw.pop("marker_name", "soie-markers"),
            "type": "Markers",
            "strings": True,
            "time": m_t,
            "data": m_text,
        },
    ]
    return write_xdf(path, streams[: kw.pop("n_streams", 2)])


def _check_fit(fit: Any, tol: float = 0.05) -> None:
    for row in fit.muscles.itertuples(index=False):
        a, b = TRUE[row.muscle]
        assert row.a_Nm_per_mV == pytest.approx(a, rel=tol), row
        assert row.b_Nm == pytest.approx(b, abs=4 * tol * b + 0.05), row
        assert row.r2 > 0.99 and not row.at_bound


# ----------------------------------------------------------------------------------- tests


@pytest.fixture(scope="module")
def rec() -> dict:
    return recording()


@needs_pyxdf
def test_xdf_calibration_recovers_each_muscle(tmp_path: Path, rec: dict) -> None:
    path = make_xdf(tmp_path / "cal.xdf", rec)
    got = read_xdf(path, emg_stream="Amp EMG", channels=("FCR", "ECRL"))
    np.testing.assert_allclose(got.emg_mV, rec["emg"], rtol=1e-12)  # uV -> mV, by label
    np.testing.assert_allclose(got.time_s, rec["time"], atol=1e-9)
    assert got.fs_hz == FS and len(got.holds) == 8
    assert got.source["channels"] == {"flexor": "FCR", "extensor": "ECRL"}
    fit = fit_holds(got)
    _check_fit(fit)
    assert fit.n_pieces == 1 and not fit.notes and fit.holds["used"].all()
    # the only EMG stream is found without a name, channels by index
    again = read_xdf(path, channels=(2, 1))
    np.testing.assert_array_equal(again.emg_mV, got.emg_mV)


@needs_pyxdf
def test_a_table_gives_the_same_fit(tmp_path: Path, rec: dict) -> None:
    t, emg = rec["time"], rec["emg"]
    direction = np.full(t.size, "", dtype=object)
    level = np.zeros(t.size)
    for h in rec["holds"].itertuples(index=False):
        on = (t >= T0 + h.start_s) & (t < T0 + h.stop_s)
        direction[on], level[on] = h.direction, h.level_Nm
    df = pd.DataFrame(
        {
            "time_s": t,
            "flexor_mV": emg[:, 0],
            "extensor_mV": emg[:, 1],
            "direction": direction,
            "level_Nm": level,
        }
    )
    df.to_csv(tmp_path / "cal.csv", index=False)
    from_csv = fit_holds(read_emg_table(tmp_path / "cal.csv"))
    from_xdf = fit_holds(read_xdf(make_xdf(tmp_path / "cal.xdf", rec), channels=("FCR", "ECRL")))
    np.testing.assert_allclose(
        from_csv.muscles[["a_Nm_per_mV", "b_Nm"]],
        from_xdf.muscles[["a_Nm_per_mV", "b_Nm"]],
        rtol=0.01,
    )


def test_a_parquet_table_without_holds_uses_the_papers_protocol(tmp_path: Path) -> None:
    paper = CalibrationProtocol()  # 1-4 Nm, 2 s holds, 5 s rests
    rec = recording(seed=1, protocol=paper)
    df = pd.DataFrame(
        {
            "time_s": rec["time"] - T0 + 3.0,
            "flexor_mV": rec["emg"][:, 0],
            "extensor_mV": rec["emg"][:, 1],
        }
    )
    df.to_parquet(tmp_path / "cal.parquet", index=False)
    got = read_emg_table(tmp_path / "cal.parquet")
    assert got.holds["start_s"].iloc[0] == pytest.approx(3.0 + 5.0)
    _check_fit(fit_holds(got))


@needs_pyxdf
def test_a_recording_with_gaps(tmp_path: Path, rec: dict) -> None:
    t = rec["time"] - T0
    holds = rec["holds"]
    h2, h5 = holds.iloc[2], holds.iloc[5]  # flexion 3 Nm; extension 2 Nm
    lost = (
        ((t > 1.0) & (t < 1.3))  # in the first rest
        | ((t > h2.start_s + 1.0) & (t < h2.start_s + 1.3))  # inside a hold: it keeps most
        | ((t > h5.start_s + 0.2) & (t < h5.stop_s + 0.5))  # almost all of a hold
    )
    path = make_xdf(tmp_path / "gaps.xdf", rec, keep=~lost)
    got = read_xdf(path, channels=("FCR", "ECRL"))
    # timestamps keep their gaps (no smearing of the jitter removal across them)
    np.testing.assert_allclose(got.time_s, rec["time"][~lost], atol=1e-9)
    fit = fit_holds(got)
    assert fit.n_pieces == 4
    used = fit.holds.set_index(["direction", "level_Nm"])["used"]
    assert not used[("extension", 2.0)] and used[("flexion", 3.0)]
    assert used.sum() == 7 and any("extension hold 2 Nm" in n for n in fit.notes)
    _check_fit(fit)
    env = fit.envelope_mV
    assert np.isnan(env).any() and not np.isnan(env[np.isfinite(env[:, 0]), 1]).any()
    # the holds the gaps did not touch have the levels of the full recording
    full = fit_holds(read_xdf(make_xdf(tmp_path / "full.xdf", rec), channels=("FCR", "ECRL")))
    a = full.holds.set_index(["direction", "level_Nm"])["envelope_mV"]
    b = fit.holds.set_index(["direction", "level_Nm"])["envelope_mV"]
    for key in [("flexion", 1.0), ("flexion", 4.0), ("extension", 4.0)]:
        assert b[key] == pytest.approx(a[key], rel=1e-4)
    assert b[("flexion", 3.0)] == pytest.approx(a[("flexion", 3.0)], rel=0.03)


@needs_pyxdf
def test_the_last_calibration_phase_is_used(tmp_path: Path, rec: dict) -> None:
    got = read_xdf(make_xdf(tmp_path / "two.xdf", rec, phases=2), channels=("FCR", "ECRL"))
    assert len(got.holds) == 8 and any("2 calibration phases" in n for n in got.notes)


@needs_pyxdf
@pytest.mark.parametrize(
    ("kw", "read_kw", "match"),
    [
        ({"emg_type": "EEG"}, {}, "has no stream of type EMG .*name one with --emg-stream"),
        ({}, {"emg_stream": "Delsys"}, "has no stream named 'Delsys'"),
        ({"marker_name": "other"}, {}, "no stream named 'soie-markers'.*--marker-stream"),
        ({"n_streams": 1}, {}, "no stream named 'soie-markers'"),
        ({}, {"channels": ("FDS", "ECRL")}, "'FDS' is not a channel label"),
    ],
)
def test_files_without_the_named_streams(
    tmp_path: Path, rec: dict, kw: dict, read_kw: dict, match: str
) -> None:
    path = make_xdf(tmp_path / "x.xdf", rec, **kw)
    with pytest.raises(InputError, match=match) as info:
        read_xdf(path, **read_kw)
    assert "\n" not in str(info.value)


def test_broken_xdf(tmp_path: Path, rec: dict) -> None:
    junk = tmp_path / "junk.xdf"
    junk.write_bytes(b"not an xdf file")
    with pytest.raises(InputError, match="not an XDF file"):
        read_xdf(junk)  # said before pyxdf is needed
    with pytest.raises(InputError, match="is not a file"):
        read_xdf(tmp_path / "none.xdf")


@needs_pyxdf
def test_xdf_without_hold_markers(tmp_path: Path, rec: dict) -> None:
    path = write_xdf(
        tmp_path / "nohold.xdf",
        [
            {"name": "EMG", "type": "EMG", "srate": FS, "time": rec["time"], "data": rec["emg"]},
            {
                "name": "soie-markers",
                "type": "Markers",
                "strings": True,
                "time": [T0],
                "data": [encode_marker("session_start", session="S", participant="P")],
            },
        ],
    )
    with pytest.raises(InputError, match="no calibration holds"):
        read_xdf(path)


@pytest.mark.parametrize(
    ("columns", "match"),
    [
        ({"time_s": [0.0, 0.1], "flexor_mV": [1.0, 2.0]}, r"lacks the column.*extensor_mV"),
        (
            {"time_s": [0.0, 0.0], "flexor_mV": [1.0, 2.0], "extensor_mV": [1.0, 2.0]},
            "time_s must be finite and increasing",
        ),
        (
            {
                "time_s": [0.0, 0.1],
                "flexor_mV": [1.0, 2.0],
                "extensor_mV": [1.0, 2.0],
                "direction": ["flexion", "up"],
                "level_Nm": [1.0, 1.0],
            },
            "direction 'up' is not flexion or extension",
        ),
        (
            {
                "time_s": [0.0, 0.1],
                "flexor_mV": [1.0, 2.0],
                "extensor_mV": [1.0, 2.0],
                "direction": ["", ""],
                "level_Nm": [0.0, 0.0],
            },
            "there are no holds",
        ),
    ],
)
def test_bad_tables(tmp_path: Path, columns: dict, match: str) -> None:
    pd.DataFrame(columns).to_csv(tmp_path / "a.csv", index=False)
    with pytest.raises(InputError, match=match) as info:
        read_emg_table(tmp_path / "a.csv")
    assert "\n" not in str(info.value)


@needs_pyxdf
def test_save_writes_the_fit_and_a_figure(tmp_path: Path, rec: dict) -> None:
    got = read_xdf(make_xdf(tmp_path / "cal.xdf", rec), channels=("FCR", "ECRL"))
    summary = save_calibration(got, fit_holds(got), tmp_path / "out")
    for name in summary["files"]:
        assert (tmp_path / "out" / name).stat().st_size > 0
    on_disk = json.loads((tmp_path / "out" / "calibration.json").read_text())
    assert on_disk == summary and set(on_disk["muscles"]) == {"flexor", "extensor"}
    table = pd.read_csv(tmp_path / "out" / "calibration.csv")
    assert list(table["muscle"]) == ["flexor", "extensor"]
    assert (tmp_path / "out" / "calibration.png").read_bytes()[:4] == b"\x89PNG"


def _soie(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "soie", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
    )


@needs_pyxdf
def test_emg_calibrate_command(tmp_path: Path, rec: dict) -> None:
    t = rec["time"] - T0
    lost = (t > 1.0) & (t < 1.3)
    make_xdf(tmp_path / "cal.xdf", rec, keep=~lost)
    p = _soie(
        "emg",
        "calibrate",
        "--xdf",
        "cal.xdf",
        "--emg-channels",
        "FCR,ECRL",
        "--out",
        "out",
        "--json",
        cwd=tmp_path,
    )
    assert p.returncode == 0, p.stderr
    assert p.stderr == ""  # no warning (pyxdf's go into the notes)
    summary = json.loads(p.stdout)
    assert summary["muscles"]["flexor"]["a_Nm_per_mV"] == pytest.approx(20.0, rel=0.05)
    assert summary["n_pieces"] == 2 and summary["source"]["emg_stream"] == "Amp EMG"
    assert (tmp_path / "out" / "calibration.png").is_file()


@needs_pyxdf
def test_emg_calibrate_errors_are_one_line(tmp_path: Path, rec: dict, capsys, monkeypatch) -> None:
    from soie.cli import main

    monkeypatch.chdir(tmp_path)
    make_xdf(tmp_path / "cal.xdf", rec)
    cases = [
        (["--xdf", "cal.xdf", "--emg-stream", "Delsys"], "cal.xdf has no stream named 'Delsys'"),
        (["--xdf", "cal.xdf", "--marker-stream", "x"], "cal.xdf has no stream named 'x'"),
        (["--csv", "missing.csv"], "missing.csv is not a file"),
        (["--csv", "cal.xdf", "--emg-channels", "0,1"], "--emg-channels is for --xdf"),
        (["--xdf", "cal.xdf", "--gap", "0"], "--gap must be a time > 0 s"),
    ]
    for args, message in cases:
        assert main(["emg", "calibrate", *args, "--out", "o"]) == 2
        out, err = capsys.readouterr()
        assert out == "" and err.startswith(f"soie: error: {message}"), err
        assert len(err.splitlines()) == 1
