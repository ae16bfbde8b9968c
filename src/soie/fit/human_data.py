"""The human-human data table the fit reads: its conditions, its columns, its checks.

A human-human data table has one row per condition (:data:`CONDITIONS`) with the mean and
sd over participants of the cocontraction (Nm) and of the tracking error (deg):
:data:`DATA_COLUMNS`, format in ``docs/human_data.md``. :func:`validate_human_data` checks
one and names what to fix. It lives with the fit, which reads such tables;
:mod:`soie.experiments.human_data` re-exports it beside the reader and the pattern.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from soie._errors import InputError

__all__ = ["CONDITIONS", "DATA_COLUMNS", "validate_human_data"]

#: The human-human conditions, self-partner: S sharp, N noisy visual feedback.
CONDITIONS: tuple[str, ...] = ("SN", "SS", "NS", "NN")

#: Required columns of a human-human data CSV (units in the names).
DATA_COLUMNS: tuple[str, ...] = (
    "condition",
    "cocontraction_mean_Nm",
    "cocontraction_sd_Nm",
    "error_mean_deg",
    "error_sd_deg",
)


def validate_human_data(data: pd.DataFrame, *, where: str = "the data") -> pd.DataFrame:
    """Check a human-human data table and return it cleaned (conditions upper-case).

    Required columns: :data:`DATA_COLUMNS`; optional ``n`` and ``source``; others are kept
    and ignored. Every condition must be one of SN, SS, NS, NN, at most once; at least two
    conditions; every number finite, means and sds >= 0.

    Parameters
    ----------
    data : pandas.DataFrame
        The table.
    where : str
        How to name it in error messages (a file name).

    Raises
    ------
    InputError
        Naming the file (``where``), the column or the condition to fix.
    """
    if not isinstance(data, pd.DataFrame):
        raise InputError(f"{where} must be a table (pandas DataFrame)")
    cols = {str(c).strip(): c for c in data.columns}
    missing = [c for c in DATA_COLUMNS if c not in cols]
    if missing:
        raise InputError(
            f"{where} lacks column(s) {', '.join(missing)}: it needs "
            f"{', '.join(DATA_COLUMNS)} (see docs/human_data.md)"
        )
    df = data.rename(columns={v: k for k, v in cols.items()}).copy()
    if len(df) == 0:
        raise InputError(f"{where} has no rows: give one row per condition (SN, SS, NS, NN)")
    conds = df["condition"].astype(str).str.strip().str.upper()
    unknown = sorted(set(conds) - set(CONDITIONS))
    if unknown:
        raise InputError(
            f"{where} has unknown condition(s) {', '.join(map(repr, unknown))}: use SN, SS, NS, NN "
            "(self-partner, S sharp, N noisy)"
        )
    dup = sorted(conds[conds.duplicated()].unique())
    if dup:
        raise InputError(
            f"{where} has condition(s) {', '.join(dup)} more than once: give one row each"
        )
    if conds.nunique() < 2:
        raise InputError(
            f"{where} has one condition; the fit of three hyper-parameters needs at least two"
        )
    df["condition"] = conds
    for c in DATA_COLUMNS[1:]:
        v = pd.to_numeric(df[c], errors="coerce")
        bad = v.isna() | ~np.isfinite(v.to_numpy(dtype=float, na_value=np.nan))
        if bad.any():
            row = df.loc[bad, "condition"].iloc[0]
            raise InputError(f"{where}: column {c} of condition {row} is not a finite number")
        if (v < 0).any():
            row = df.loc[v < 0, "condition"].iloc[0]
            raise InputError(
                f"{where}: column {c} of condition {row} is negative; give a value >= 0"
            )
        df[c] = v.astype(float)
    order = {k: i for i, k in enumerate(CONDITIONS)}
    return df.sort_values("condition", key=lambda s: s.map(order)).reset_index(drop=True)
