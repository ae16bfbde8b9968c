"""The status of a store's sessions and their analysis-ready export.

``soie session status`` counts what a store holds (completed, expected, duplicate,
corrupt and orphan trials); ``soie session export`` writes the tables the human-robot
analysis reads (:mod:`soie.experiments.human_analysis`), leaving out every trial whose
file does not match its checksum and keeping the trials marked ``device_fault`` out of
the condition means.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd

from soie._errors import InputError
from soie._io import atomic_write_json, write_frame
from soie.data.frames import FRAME_COLUMNS
from soie.data.store import SessionStore
from soie.session.plan import session_id, split_session_id
from soie.session.run import open_store

__all__ = ["export_sessions", "session_status"]


def _session_ids(st: SessionStore, protocol: str | None, participant_id: str | None) -> list[str]:
    if participant_id is None:
        if protocol is None:
            return st.sessions()
        return [s for s in st.sessions() if split_session_id(s)[0] == protocol]
    if protocol is None:
        raise InputError("a participant's session needs its protocol")
    sid = session_id(protocol, participant_id)
    if sid not in st.sessions():
        raise InputError(f"no session of participant {participant_id!r} in {st.root}")
    return [sid]


def session_status(
    store: str | Path, *, participant_id: str | None = None, protocol: str = "human-robot"
) -> dict[str, Any]:
    """The status of one session, or of every session of a store with their totals.

    Parameters
    ----------
    store : path
        The store folder (must exist).
    participant_id : str, optional
        One participant's session; all sessions if None.
    protocol : str
        The session's protocol. ``"human-robot"``.

    Returns
    -------
    dict
        ``completed_trials``, ``expected_trials``, ``duplicates``, ``corrupt``,
        ``orphans``, ``complete`` (and ``session_id``, ``next_trial``, ``invalid``,
        ``paused``, ``aborted`` and ``controls``, the experimenter's controls, for one
        session (:meth:`~soie.data.control_store.ControlRecords.control_view`);
        ``sessions``, a list of those, for all).
    """
    st = open_store(store)
    ids = _session_ids(st, None if participant_id is None else protocol, participant_id)
    per = [st.status(s).to_dict() | st.control_view(s) for s in ids]
    if participant_id is not None:
        return per[0]
    keys = ("completed_trials", "expected_trials", "duplicates", "corrupt", "orphans")
    out: dict[str, Any] = {k: sum(int(d[k]) for d in per) for k in keys}
    out["complete"] = all(d["complete"] for d in per) if per else False
    out["sessions"] = per
    return out


def export_sessions(
    store: str | Path,
    out_dir: str | Path,
    *,
    participant_id: str | None = None,
    protocol: str = "human-robot",
) -> dict[str, Any]:
    """Write the analysis-ready tables of a store.

    Files in ``out_dir``:

    - ``trials.parquet`` and ``trials.csv``: one row per recorded trial whose file matches
      its checksum, with the columns the human-robot analysis reads
      (:func:`soie.experiments.human_analysis.analyse`): ``participant`` (the ID),
      ``participant_number``, ``session_id``, ``index``, the plan (``phase``, ``block``,
      ``half``, ``trial_in_block``, ``controller``, ``condition``, ...), the measures
      (``human_error_deg``, ``effort_Nm``, ``robot_error_deg``, ``human_noise``,
      ``robot_noise``, ...), the timeline and the flags (``flag_device_fault``, ...);
    - ``samples.parquet``: every trial's time series, keyed by ``session_id`` and
      ``index``;
    - ``frames.parquet``: one row per flip of the participant's screen, columns
      ``session_id``, ``trial_index``, ``frame``, ``flip_time_s`` (LSL clock),
      ``phase``, ``target_shown_deg`` (NaN when hidden), ``cursor_deg``, ``n_dots`` (8
      for the cloud, 0 for the disk), ``dot_angles_deg`` (a list), ``dropped`` (and, for a
      human-human pair, ``screen``: 1 or 2, whose screen); and
      ``trials.parquet`` gains ``display_frames`` and ``display_dropped`` (0 without a
      screen);
    - ``emg.parquet``: every trial's raw EMG, ``session_id``, ``trial_index``,
      ``lsl_time_s`` (s, LSL clock), ``emg_flexor_mV``, ``emg_extensor_mV`` (mV) (and,
      for a human-human pair, ``partner``: 1 or 2, whose channels);
    - ``condition_means.csv``: :func:`soie.experiments.human_analysis.condition_means` of
      the trials without ``device_fault`` (when there are interaction trials);
    - ``export.json``: the counts below.

    Parameters
    ----------
    store : path
        The store folder (must exist).
    out_dir : path
        Output folder (created).
    participant_id : str, optional
        Only this participant's session.
    protocol : str
        The sessions' protocol (every session of it without ``participant_id``):
        ``human-robot``, or ``robot-robot``, whose trials carry the plan (``trial``,
        ``controller``, ``bias_1_deg``, ``bias_2_deg``, ``lambda_1``, ``lambda_2``,
        ``rho_s``, ``reading``, ``hand``) and the measures of
        :func:`soie.experiments.robot_robot_measures.trial_measures`, the columns
        :func:`soie.session.robot_robot.analyse_robot_robot` reads (no condition means);
        or ``human-human``: one row per trial of a pair (``block``, ``trial_in_block``,
        ``participant_i``, ``condition_i``, ``error_deg_i``, ``cocontraction_Nm_i``, i = 1,
        2), and ``human_data.csv``, the per-condition table of ``soie fit-human --data``
        (:func:`soie.session.human_human_tables.human_data_table`).

    Returns
    -------
    dict
        ``sessions``, ``trials``, ``skipped_corrupt``, ``marked``, ``samples``, ``files``.
    """
    from soie.experiments.human_analysis import condition_means

    st = open_store(store)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a folder")
    ids = _session_ids(st, protocol, participant_id)
    tables: list[pd.DataFrame] = []
    samples: list[pd.DataFrame] = []
    flips: list[pd.DataFrame] = []
    emgs: list[pd.DataFrame] = []
    shown: dict[tuple[str, int], tuple[int, int]] = {}
    skipped = 0
    for sid in ids:
        table = st.trial_table(sid)
        if table.empty:
            continue
        keep = []
        for idx in table["trial_index"].tolist():
            try:
                ts = st.read_trial(sid, int(idx))
            except InputError:
                skipped += 1
                continue
            keep.append(int(idx))
            samples.append(ts.assign(session_id=sid, index=int(idx)))
            key: dict[str, Any] = {"session_id": sid, "trial_index": int(idx)}
            fr = st.read_trial_frames(sid, int(idx))
            if fr is not None:
                flips.append(fr.assign(**key))
                shown[(sid, int(idx))] = (len(fr), int(fr["dropped"].sum()))
            emg = st.read_trial_emg(sid, int(idx))
            if emg is not None:
                emgs.append(emg.assign(**key))
        t = table[table["trial_index"].isin(keep)].copy()
        _, pid = split_session_id(sid)
        t["participant_number"] = t["participant"] if "participant" in t else None
        t["participant"] = t["participant_id"] if "participant_id" in t else pid
        t = t.drop(columns=["index", "participant_id"], errors="ignore")
        t = t.rename(columns={"trial_index": "index"})
        t["display_frames"] = [shown.get((sid, int(i)), (0, 0))[0] for i in t["index"]]
        t["display_dropped"] = [shown.get((sid, int(i)), (0, 0))[1] for i in t["index"]]
        tables.append(t)
    trials = pd.concat(tables, ignore_index=True) if tables else pd.DataFrame()
    if not trials.empty:
        lead = ["participant", "participant_number", "session_id", "index"]
        trials = trials[lead + [c for c in trials.columns if c not in lead]]
    out.mkdir(parents=True, exist_ok=True)
    files = [
        write_frame(trials, out / "trials.parquet"),
        write_frame(trials, out / "trials.csv"),
    ]
    smp = pd.concat(samples, ignore_index=True) if samples else pd.DataFrame()
    if not smp.empty:
        lead = ["session_id", "index"]
        smp = smp[lead + [c for c in smp.columns if c not in lead]]
    files.append(write_frame(smp, out / "samples.parquet"))
    two = any("screen" in f for f in flips)  # a pair's two screens (human-human)
    cols = (*_FRAME_COLUMNS, "screen") if two else _FRAME_COLUMNS
    files.append(write_frame(_keyed(flips, cols), out / "frames.parquet"))
    ecols = (*_EMG_COLUMNS, "partner") if any("partner" in e for e in emgs) else _EMG_COLUMNS
    files.append(write_frame(_keyed(emgs, ecols), out / "emg.parquet"))
    marked = 0
    if not trials.empty and "flag_device_fault" in trials:
        marked = int(trials["flag_device_fault"].fillna(False).astype(bool).sum())
    good = trials
    if marked:
        good = trials[~trials["flag_device_fault"].fillna(False).astype(bool)]
    if not good.empty and "phase" in good and (good["phase"] == "interaction").any():
        files.append(write_frame(condition_means(good), out / "condition_means.csv"))
    if protocol == "human-human" and not trials.empty:
        from soie.session.human_human_tables import human_data_table

        table = human_data_table(trials)
        if len(table) >= 2:  # the fit needs two conditions or more
            files.append(write_frame(table, out / "human_data.csv"))
    summary = {
        "sessions": len(ids),
        "trials": len(trials),
        "skipped_corrupt": skipped,
        "marked": marked,
        "samples": len(smp),
        "frames": sum(len(f) for f in flips),
        "emg_samples": sum(len(e) for e in emgs),
        "files": [str(Path(f).name) for f in files] + ["export.json"],
    }
    atomic_write_json(out / "export.json", summary)
    return summary


_FRAME_COLUMNS = ("session_id", "trial_index", *FRAME_COLUMNS[:-1])  # without state_stamp_s
_EMG_COLUMNS = ("session_id", "trial_index", "lsl_time_s", "emg_flexor_mV", "emg_extensor_mV")


def _keyed(parts: list[pd.DataFrame], columns: tuple[str, ...]) -> pd.DataFrame:
    """The parts stacked, in ``columns`` (an empty table with them when there are none)."""
    if not parts:
        return pd.DataFrame({c: [] for c in columns})
    return pd.concat(parts, ignore_index=True)[list(columns)]
