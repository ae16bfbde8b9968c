"""The tables of a human-human export: per participant, per condition, Fig. 3's statistics.

:func:`participant_trials` turns an export's pair trials (one row per trial, both
participants side by side) into the simulated experiment's long format (one row per
participant and trial, :class:`soie.experiments.human_human_dyad.HumanHumanDyad`'s
``trials``); :func:`human_data_table` is the per-condition table ``soie fit-human --data``
reads (``human_data.csv``); :func:`analyse_human_human` applies the simulated experiment's
:func:`~soie.experiments.human_human_dyad.condition_table` and
:func:`~soie.experiments.human_human_dyad.pair_effects`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from soie._errors import InputError

__all__ = ["analyse_human_human", "human_data_table", "participant_trials"]


def participant_trials(trials: pd.DataFrame) -> pd.DataFrame:
    """One row per participant and trial, from an export's pair trials (long format).

    Parameters
    ----------
    trials : pandas.DataFrame
        ``soie session export --protocol human-human``'s ``trials.parquet``: one row per
        trial with ``session_id``, ``block``, ``trial_in_block``, ``participant_i``,
        ``condition_i``, ``error_deg_i``, ``cocontraction_Nm_i`` (i = 1, 2).

    Returns
    -------
    pandas.DataFrame
        ``pair`` (the session id), ``block``, ``trial_in_block``, ``partner`` (0, 1),
        ``participant``, ``condition``, ``error_deg``, ``cocontraction_Nm``: the columns of
        :class:`soie.experiments.human_human_dyad.HumanHumanDyad`'s ``trials``.
    """
    need = ["session_id", "block", "trial_in_block"]
    need += [f"{k}_{i}" for i in (1, 2) for k in ("participant", "condition", "error_deg")]
    missing = [c for c in need if c not in trials.columns]
    if missing:
        raise InputError(
            f"the trial table lacks {', '.join(missing)}: give a human-human export's "
            "trials.parquet"
        )
    bad = np.zeros(len(trials), dtype=bool)
    if "flag_device_fault" in trials:
        bad = trials["flag_device_fault"].fillna(False).astype(bool).to_numpy()
    t = trials.loc[~bad]
    parts = []
    for i in (1, 2):
        parts.append(
            pd.DataFrame(
                {
                    "pair": t["session_id"].astype(str).to_numpy(),
                    "block": t["block"].astype(str).to_numpy(),
                    "trial_in_block": t["trial_in_block"].astype(int).to_numpy(),
                    "partner": i - 1,
                    "participant": t[f"participant_{i}"].astype(str).to_numpy(),
                    "condition": t[f"condition_{i}"].astype(str).to_numpy(),
                    "error_deg": t[f"error_deg_{i}"].to_numpy(float),
                    "cocontraction_Nm": t.get(
                        f"cocontraction_Nm_{i}", pd.Series(math.nan, index=t.index)
                    ).to_numpy(float),
                }
            )
        )
    return pd.concat(parts, ignore_index=True)


def _participant_means(long: pd.DataFrame, last_trials: int, per_block: int) -> pd.DataFrame:
    last = long[long["trial_in_block"] >= per_block - last_trials]
    return last.groupby(["condition", "pair", "participant"])[
        ["error_deg", "cocontraction_Nm"]
    ].mean()


def human_data_table(
    trials: pd.DataFrame, *, last_trials: int = 4, trials_per_block: int = 10
) -> pd.DataFrame:
    """The per-condition table of ``soie fit-human --data`` from an export's trials.

    A participant's value in a condition is the mean of the last ``last_trials`` trials of
    their block in it (trials ``trials_per_block - last_trials`` on), as the simulated
    experiment measures it; the table gives, per condition, the mean and sd (ddof 1) over
    participants and their number ``n``. A condition with fewer than two participants
    measured (no sd) is left out.

    Parameters
    ----------
    trials : pandas.DataFrame
        An export's trials (:func:`participant_trials`).
    last_trials : int
        Measured trials at the end of each block. 4.
    trials_per_block : int
        Trials of a block in the design. 10.

    Returns
    -------
    pandas.DataFrame
        :data:`soie.fit.human_data.DATA_COLUMNS`, ``n`` and ``source``, one row per
        condition recorded (SN, SS, NS, NN order).
    """
    from soie.fit.human_data import CONDITIONS

    v = _participant_means(participant_trials(trials), last_trials, trials_per_block)
    rows = []
    for cond in CONDITIONS:
        if cond not in v.index.get_level_values(0) or len(v.loc[cond]) < 2:
            continue
        x = v.loc[cond]
        rows.append(
            {
                "condition": cond,
                "cocontraction_mean_Nm": float(x["cocontraction_Nm"].mean()),
                "cocontraction_sd_Nm": float(x["cocontraction_Nm"].std(ddof=1)),
                "error_mean_deg": float(x["error_deg"].mean()),
                "error_sd_deg": float(x["error_deg"].std(ddof=1)),
                "n": len(x),
                "source": "soie session export --protocol human-human",
            }
        )
    return pd.DataFrame(rows)


def analyse_human_human(trials: pd.DataFrame, *, last_trials: int = 4) -> dict[str, Any]:
    """Fig. 3's condition table and noise effects of a human-human export.

    Parameters
    ----------
    trials : pandas.DataFrame
        An export's trials (:func:`participant_trials`).
    last_trials : int
        Measured trials at the end of each block. 4.

    Returns
    -------
    dict
        ``table`` (:func:`soie.experiments.human_human_dyad.condition_table`: mean over
        pairs and its standard error per condition, as records), ``effects``
        (:func:`~soie.experiments.human_human_dyad.pair_effects`, with two or more pairs),
        ``pairs``, ``participants`` and ``excluded_device_fault``.
    """
    from soie.experiments.human_human_dyad import BLOCKS, condition_table, pair_effects

    long = participant_trials(trials)
    have = set(long["condition"])
    if not set(BLOCKS) <= have:
        raise InputError(
            f"the trials hold conditions {', '.join(sorted(have))}: the analysis needs all of "
            "SN, SS, NS, NN"
        )
    pairs = int(long["pair"].nunique())
    out: dict[str, Any] = {
        "table": condition_table(long, last_trials).to_dict(orient="records"),
        "pairs": pairs,
        "participants": int(long["participant"].nunique()),
        "excluded_device_fault": int(
            trials["flag_device_fault"].fillna(False).astype(bool).sum()
            if "flag_device_fault" in trials
            else 0
        ),
    }
    out["effects"] = pair_effects(long, last_trials) if pairs >= 2 else None
    return out
