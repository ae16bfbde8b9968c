"""Fit a recorded calibration: each muscle's ``tau = a u + b`` from its holds, and its files.

:func:`fit_holds` takes an :class:`soie.data.xdf.EmgRecording` (XDF or table), envelopes the
EMG (:func:`soie.analysis.emg.envelope`), averages each hold and fits the flexor on the
flexion holds and the extensor on the extension holds with
:func:`soie.analysis.emg.fit_calibration`; :func:`save_calibration` writes the fit, the hold
data and a figure.

Gaps
    Where consecutive samples lie more than ``gap_s`` apart the recording is split; each
    piece is enveloped on its own, and the ``edge_s`` at both ends of a piece, where the
    zero-lag filter has data on one side only, are left out, as are pieces too short to
    filter. A hold's level is the mean envelope over ``[start + skip_s, stop - trim_end_s)``
    (as in :func:`soie.analysis.emg.hold_levels`) of the samples that remain; a hold with
    less than ``min_coverage`` of that window left is not used, and the notes say so.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from soie._errors import InputError
from soie.analysis.emg import envelope, fit_calibration
from soie.data.xdf import EmgRecording

__all__ = ["MUSCLES", "CalibrationFit", "fit_holds", "save_calibration"]

FloatArray = NDArray[np.float64]

#: Muscle -> the direction of the holds that calibrate it.
MUSCLES: dict[str, str] = {"flexor": "flexion", "extensor": "extension"}
_HOLD_TABLE = [
    "muscle",
    "direction",
    "level_Nm",
    "start_s",
    "stop_s",
    "envelope_mV",
    "n_samples",
    "coverage",
    "used",
]
_FIT_TABLE = ["muscle", "direction", "a_Nm_per_mV", "b_Nm", "at_bound", "r2", "rmse_Nm", "n_holds"]


@dataclass(frozen=True)
class CalibrationFit:
    """Each muscle's ``tau = a u + b`` fitted to the holds of a recording.

    Attributes
    ----------
    muscles : pandas.DataFrame
        One row per muscle (``flexor``, ``extensor``): ``muscle``, ``direction``,
        ``a_Nm_per_mV``, ``b_Nm``, ``at_bound``, ``r2`` (of the hold levels), ``rmse_Nm``,
        ``n_holds`` (used).
    holds : pandas.DataFrame
        One row per hold: ``muscle``, ``direction``, ``level_Nm`` (Nm), ``start_s``,
        ``stop_s`` (s), ``envelope_mV`` (mean envelope, NaN when unused), ``n_samples``,
        ``coverage`` (fraction of the window with data), ``used``.
    envelope_mV : ndarray, shape (n, 2)
        Flexor and extensor envelope, mV (NaN where left out: gaps' edges, short pieces).
    n_pieces : int
        Runs of samples without a gap.
    notes : list of str
        Holds not used and why.
    """

    muscles: pd.DataFrame
    holds: pd.DataFrame
    envelope_mV: FloatArray
    n_pieces: int
    notes: list[str] = field(default_factory=list)


def _pieces_envelope(
    rec: EmgRecording, gap_s: float, edge_s: float, cutoff_hz: float
) -> tuple[FloatArray, int]:
    breaks = np.flatnonzero(np.diff(rec.time_s) > gap_s) + 1
    bounds = [0, *breaks.tolist(), rec.time_s.size]
    env = np.full(rec.emg_mV.shape, np.nan)
    edge = round(edge_s * rec.fs_hz)
    for a, b in itertools.pairwise(bounds):
        if b - a <= 2 * edge:
            continue
        try:
            piece = envelope(rec.emg_mV[a:b].T, rec.fs_hz, cutoff_hz).T
        except InputError:  # too short for the filter: left out
            continue
        env[a + edge : b - edge] = piece[edge : b - a - edge]
    return env, len(bounds) - 1


def fit_holds(
    rec: EmgRecording,
    *,
    skip_s: float = 0.5,
    trim_end_s: float = 0.25,
    cutoff_hz: float = 5.0,
    gap_s: float = 0.05,
    edge_s: float = 0.1,
    min_coverage: float = 0.5,
) -> CalibrationFit:
    """Envelope the recording, average each hold and fit each muscle.

    The flexor is fitted on the flexion holds, the extensor on the extension holds, with
    :func:`soie.analysis.emg.fit_calibration` (torques as magnitudes).

    Parameters
    ----------
    rec : EmgRecording
        From :func:`soie.data.xdf.read_xdf` or :func:`soie.data.xdf.read_emg_table`.
    skip_s, trim_end_s : float
        Seconds left out at the start and end of each hold.
    cutoff_hz : float
        Envelope low-pass cutoff, Hz.
    gap_s : float
        Samples further apart than this (s) are a gap.
    edge_s : float
        Envelope left out at both ends of each gap-free piece, s.
    min_coverage : float
        Fraction of a hold's window that must have envelope for the hold to be used.

    Returns
    -------
    CalibrationFit
        The fits, the hold table and the envelope.

    Raises
    ------
    InputError
        When a muscle has fewer than two usable holds, or their levels cannot be fitted.
    """
    env, n_pieces = _pieces_envelope(rec, gap_s, edge_s, cutoff_hz)
    notes: list[str] = []
    rows: list[tuple[Any, ...]] = []
    fits: list[tuple[Any, ...]] = []
    holds = rec.holds
    for m, (muscle, direction) in enumerate(MUSCLES.items()):
        mine = holds["direction"].to_numpy() == direction
        got_u, got_tau = [], []
        for level_Nm, start_s, stop_s in zip(
            holds["level_Nm"].to_numpy(dtype=float)[mine],
            holds["start_s"].to_numpy(dtype=float)[mine],
            holds["stop_s"].to_numpy(dtype=float)[mine],
            strict=True,
        ):
            start, stop = start_s + skip_s, stop_s - trim_end_s
            ok = (rec.time_s >= start) & (rec.time_s < stop) & np.isfinite(env[:, m])
            coverage = min(1.0, ok.sum() / max(1.0, (stop - start) * rec.fs_hz))
            used = bool(stop > start and coverage >= min_coverage)
            level = float(np.mean(env[ok, m])) if used else math.nan
            if used:
                got_u.append(level)
                got_tau.append(level_Nm)
            else:
                notes.append(
                    f"{direction} hold {level_Nm:g} Nm at {start_s:.2f} s not used: "
                    f"{coverage:.0%} of it recorded"
                )
            rows.append(
                (muscle, direction, level_Nm, start_s, stop_s, level, int(ok.sum()), coverage, used)
            )
        if len(got_u) < 2:
            raise InputError(
                f"the {muscle} has {len(got_u)} usable {direction} hold(s); the fit needs 2 or "
                "more (see the recording's gaps and hold markers)"
            )
        u, tau = np.array(got_u), np.array(got_tau)
        cal = fit_calibration(u, tau)
        resid = tau - (cal.a * u + cal.b)
        ss_tot = float(np.sum((tau - tau.mean()) ** 2))
        r2 = 1.0 - float(np.sum(resid**2)) / ss_tot if ss_tot > 0 else math.nan
        rmse = float(np.sqrt(np.mean(resid**2)))
        fits.append((muscle, direction, cal.a, cal.b, cal.at_bound, r2, rmse, len(got_u)))
    return CalibrationFit(
        muscles=pd.DataFrame(fits, columns=_FIT_TABLE),
        holds=pd.DataFrame(rows, columns=_HOLD_TABLE),
        envelope_mV=env,
        n_pieces=n_pieces,
        notes=notes,
    )


def _figure(rec: EmgRecording, fit: CalibrationFit) -> Any:
    from soie._io import pyplot

    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(10, 6), constrained_layout=True)
    # Lines break at gaps (a NaN after each sample followed by one): nothing drawn across.
    at = np.flatnonzero(np.diff(rec.time_s) > 1.5 / rec.fs_hz) + 1
    t = np.insert(rec.time_s - rec.time_s[0], at, np.nan)
    emg = np.insert(np.abs(rec.emg_mV), at, np.nan, axis=0)
    env = np.insert(fit.envelope_mV, at, np.nan, axis=0)
    colours = {"flexion": "tab:blue", "extension": "tab:orange"}
    for m, (muscle, direction) in enumerate(MUSCLES.items()):
        top, bottom = axes[0, m], axes[1, m]
        top.plot(t, emg[:, m], color="0.8", lw=0.5, label="|EMG|")
        top.plot(t, env[:, m], color="k", lw=1.0, label="envelope")
        for d, a, b in zip(
            rec.holds["direction"], rec.holds["start_s"], rec.holds["stop_s"], strict=True
        ):
            top.axvspan(a - rec.time_s[0], b - rec.time_s[0], color=colours[d], alpha=0.15, lw=0)
        top.set(
            title=f"{muscle}: flexion holds blue, extension orange", xlabel="time (s)", ylabel="mV"
        )
        top.legend(loc="upper right", fontsize="small")
        mine = fit.holds[(fit.holds["muscle"] == muscle) & fit.holds["used"]]
        row = fit.muscles[fit.muscles["muscle"] == muscle].iloc[0]
        bottom.plot(mine["envelope_mV"], mine["level_Nm"], "o", color=colours[direction])
        u = np.linspace(0.0, float(mine["envelope_mV"].max()) * 1.1, 50)
        bottom.plot(u, row["a_Nm_per_mV"] * u + row["b_Nm"], "k-")
        bottom.set(
            title=(
                f"tau = {row['a_Nm_per_mV']:.3g} u + {row['b_Nm']:.3g}  "
                f"(R^2 {row['r2']:.3f}, {int(row['n_holds'])} {direction} holds)"
            ),
            xlabel="mean envelope u (mV)",
            ylabel="torque (Nm)",
        )
    return fig


def save_calibration(rec: EmgRecording, fit: CalibrationFit, out: str | Path) -> dict[str, Any]:
    """Write a recording's calibration into a folder.

    Files: ``calibration.json`` (everything below), ``calibration.csv`` (one row per muscle,
    the columns of ``CalibrationFit.muscles``), ``holds.csv`` (one row per hold, the
    columns of ``CalibrationFit.holds``) and ``calibration.png`` (the EMG and envelope
    with the holds shaded; each muscle's hold levels and fitted line).

    Parameters
    ----------
    rec : EmgRecording
        The recording.
    fit : CalibrationFit
        Its fit (:func:`fit_holds`).
    out : str or Path
        The folder (made if missing).

    Returns
    -------
    dict
        The content of ``calibration.json``: ``source``, ``fs_hz``, ``n_samples``,
        ``duration_s``, ``n_pieces``, ``muscles`` (per muscle: ``a_Nm_per_mV``, ``b_Nm``,
        ``at_bound``, ``r2``, ``rmse_Nm``, ``n_holds``, ``direction``), ``holds``, ``notes``,
        ``files``.
    """
    from soie._io import atomic_write_json, jsonable, write_figure, write_frame

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    muscles = {
        str(r["muscle"]): {str(k): v for k, v in r.items() if k != "muscle"}
        for r in fit.muscles.to_dict(orient="records")
    }
    files = ["calibration.json", "calibration.csv", "holds.csv", "calibration.png"]
    summary = {
        "source": rec.source,
        "fs_hz": rec.fs_hz,
        "n_samples": int(rec.time_s.size),
        "duration_s": float(rec.time_s[-1] - rec.time_s[0]),
        "n_pieces": fit.n_pieces,
        "muscles": muscles,
        "holds": fit.holds.to_dict(orient="records"),
        "notes": [*rec.notes, *fit.notes],
        "files": files,
    }
    write_frame(fit.muscles, out / "calibration.csv")
    write_frame(fit.holds, out / "holds.csv")
    write_figure(_figure(rec, fit), out / "calibration.png")
    atomic_write_json(out / "calibration.json", summary)
    return jsonable(summary)
