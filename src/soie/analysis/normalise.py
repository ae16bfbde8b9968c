"""Per-participant min-max normalisation and the human cost of the human-robot experiment.

The human cost of a trial (Methods, "Evaluation of human behaviour") weighs the normalised
tracking error and effort, ``J_h = 0.70 e_n + 0.30 tau_n`` (weights of Franklin et al.
2008), where each measure is min-max normalised within a participant (eq.
eq_normalisation) so that participants are comparable.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal, overload

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError

__all__ = ["human_cost", "minmax_normalise"]


def minmax_normalise(
    df: pd.DataFrame,
    value: str,
    by: str | Sequence[str] = ("participant",),
    *,
    on_constant: Literal["raise", "zero"] = "raise",
) -> pd.Series:
    """Min-max normalise `value` within each group of `by`, eq. eq_normalisation.

    ``e_n = (e - e_min) / (e_max - e_min)``, where, for each group (a participant, by
    default), ``e_min`` and ``e_max`` are the smallest and largest value of `value` over
    that group's rows. Each row is one mean value ``e-bar``: the paper takes min and max
    "of the means of all trials of the specific participant", so pass one row per trial
    (a trial's error is already a mean over its samples) or per condition after averaging
    trials (``df.groupby([...]).mean()``), whichever is to be normalised. Within each
    group the result spans [0, 1].

    Parameters
    ----------
    df : pandas.DataFrame
        Tidy table, one row per trial (or per condition mean).
    value : str
        Column to normalise (e.g. ``"error_deg"`` or ``"effort_Nm"``); NaN stays NaN and is
        ignored for the group's min and max.
    by : str or sequence of str, default ("participant",)
        Grouping columns.
    on_constant : {"raise", "zero"}, default "raise"
        What to do for a group whose `value` has ``e_max == e_min`` (one row, or all
        equal), where the formula is 0/0: ``"raise"`` an InputError that names the group;
        ``"zero"`` sets the group's normalised values to 0 (as if every trial were the
        participant's best).

    Returns
    -------
    pandas.Series
        Normalised values (dimensionless, in [0, 1]), aligned with ``df.index``, named
        ``f"{value}_n"``.

    Raises
    ------
    InputError
        For missing columns, a non-numeric `value`, an unknown `on_constant`, or a constant
        group with ``on_constant="raise"``.
    """
    keys = [by] if isinstance(by, str) else list(by)
    if not keys:
        raise InputError("by must name at least one grouping column, e.g. 'participant'")
    missing = [c for c in [value, *keys] if c not in df.columns]
    if missing:
        raise InputError(f"columns {missing} are not in the table; it has {list(df.columns)}")
    if not pd.api.types.is_numeric_dtype(df[value]):
        raise InputError(f"column {value!r} must be numeric to normalise it")
    if on_constant not in ("raise", "zero"):
        raise InputError(f"on_constant must be 'raise' or 'zero', got {on_constant!r}")

    x = df[value].astype(float)
    grouped = x.groupby([df[k] for k in keys], sort=False, dropna=False)
    lo = grouped.transform("min")
    hi = grouped.transform("max")
    span = hi - lo
    constant = span == 0
    if constant.any():
        if on_constant == "raise":
            first = df.loc[constant, keys].iloc[0].tolist()
            raise InputError(
                f"{value!r} has max == min for {dict(zip(keys, first, strict=True))}, so it "
                "cannot be min-max normalised; drop that group or pass on_constant='zero'"
            )
    out = (x - lo) / span.where(~constant, 1.0)
    out = out.where(~constant, 0.0).where(x.notna())
    out.name = f"{value}_n"
    return out


@overload
def human_cost(
    error_n: pd.Series, effort_n: pd.Series, w_error: float = ..., w_effort: float = ...
) -> pd.Series: ...


@overload
def human_cost(
    error_n: ArrayLike, effort_n: ArrayLike, w_error: float = ..., w_effort: float = ...
) -> NDArray[np.float64] | float: ...


def human_cost(
    error_n: ArrayLike | pd.Series,
    effort_n: ArrayLike | pd.Series,
    w_error: float = 0.70,
    w_effort: float = 0.30,
) -> pd.Series | NDArray[np.float64] | float:
    """Human cost of a trial, ``J_h = w_error * e_n + w_effort * tau_n``.

    With the paper's weights ``J_h = 0.70 e_n + 0.30 tau_n`` (Franklin et al. 2008), on the
    normalised error ``e_n`` and effort ``tau_n`` of :func:`minmax_normalise`.

    Parameters
    ----------
    error_n, effort_n : array_like or pandas.Series
        Normalised tracking error and effort (dimensionless), broadcast against each other
        (two Series are aligned on their index).
    w_error, w_effort : float, defaults 0.70 and 0.30
        Weights (finite, >= 0; not required to sum to 1).

    Returns
    -------
    pandas.Series, ndarray or float
        The cost (dimensionless): a Series named ``"J_h"`` when both inputs are Series,
        otherwise an array (a float for scalar inputs).

    Raises
    ------
    InputError
        For a negative or non-finite weight.
    """
    for name, w in (("w_error", w_error), ("w_effort", w_effort)):
        if not (math.isfinite(w) and w >= 0):
            raise InputError(f"{name} must be a finite weight >= 0, got {w!r}")
    if isinstance(error_n, pd.Series) and isinstance(effort_n, pd.Series):
        out = w_error * error_n.astype(float) + w_effort * effort_n.astype(float)
        out.name = "J_h"
        return out
    arr = w_error * np.asarray(error_n, dtype=float) + w_effort * np.asarray(effort_n, dtype=float)
    return float(arr) if arr.ndim == 0 else arr
