"""The statistics of the human-robot experiment, thin over scipy and statsmodels.

Shapiro-Wilk normality per group (:func:`shapiro_by`), Friedman's test
(:func:`friedman`), paired Wilcoxon signed-rank tests with Holm-Bonferroni correction
(:func:`paired_wilcoxon`), the paired t-test (:func:`paired_ttest`) and the check that the
last trials of each condition show no learning trend (:func:`last_trials_slope`, a linear
mixed-effects model). The factorial ART ANOVA is in :mod:`soie.analysis.art`.

All functions take long-format :class:`pandas.DataFrame` data (one row per observation) and
return tidy DataFrames or dicts whose keys are listed in each docstring.
"""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats
from statsmodels.regression.mixed_linear_model import MixedLM
from statsmodels.stats.multitest import multipletests

from soie._errors import InputError
from soie.analysis._common import as_names, numeric_dv, require_columns

__all__ = [
    "friedman",
    "last_trials_slope",
    "paired_ttest",
    "paired_wilcoxon",
    "shapiro_by",
]


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------


def _check(data: pd.DataFrame, dv: str, columns: Sequence[str]) -> pd.Series:
    """Check columns exist, keys have no missing values; return ``dv`` as float."""
    require_columns(data, [dv, *columns], " given more than one role; use each once")
    if len(data) == 0:
        raise InputError("data has no rows")
    y = numeric_dv(data, dv)
    for col in columns:
        if data[col].isna().any():
            raise InputError(f"column {col!r} has missing values; every row needs a value")
    return y


def _levels(column: pd.Series) -> list[Any]:
    """Levels in categorical order, else sorted order."""
    if isinstance(column.dtype, pd.CategoricalDtype):
        return [c for c in column.cat.categories if (column == c).any()]
    return sorted(column.unique().tolist())


def _groups(frame: pd.DataFrame, by: list[str]) -> list[tuple[tuple[Any, ...], pd.DataFrame]]:
    """``(key tuple, sub-frame)`` for each ``by`` group (one group when ``by`` is empty)."""
    if not by:
        return [((), frame)]
    out = []
    for key, sub in frame.groupby(by, sort=True, observed=True):
        out.append((key if isinstance(key, tuple) else (key,), sub))
    return out


def _wide(
    frame: pd.DataFrame, dv: str, condition: list[str], subject: str, where: str
) -> pd.DataFrame:
    """Subjects x conditions table of means (replicates averaged); complete blocks only."""
    table = frame.pivot_table(
        index=subject, columns=condition, values=dv, aggfunc="mean", observed=True
    )
    if table.isna().any().any():
        row, col = np.argwhere(table.isna().to_numpy())[0]
        raise InputError(
            f"subject {table.index[row]!r} has no observation for {condition}="
            f"{table.columns[col]!r}{where}; every subject needs every condition "
            "(drop incomplete subjects first)"
        )
    return table


# --------------------------------------------------------------------------------------------
# normality
# --------------------------------------------------------------------------------------------


def shapiro_by(
    data: pd.DataFrame, dv: str, by: str | Sequence[str], *, alpha: float = 0.05
) -> pd.DataFrame:
    """Shapiro-Wilk test of normality of ``dv`` in each group of ``by``.

    Parameters
    ----------
    data : pandas.DataFrame
        Long-format data.
    dv : str
        Response column.
    by : str or sequence of str
        Grouping columns; an empty sequence tests all rows as one sample.
    alpha : float, keyword-only
        Level below which normality is rejected (default 0.05).

    Returns
    -------
    pandas.DataFrame
        One row per group (sorted by ``by``): the ``by`` columns, ``n``, ``W`` (the
        Shapiro-Wilk statistic, in (0, 1]), ``p_val`` and ``normal`` (``p_val > alpha``).

    Raises
    ------
    InputError
        Missing columns or values, or a group with fewer than 3 observations.
    """
    by_cols = as_names(by, "by")
    _check(data, dv, by_cols)
    if not 0.0 < alpha < 1.0:
        raise InputError(f"alpha must be in (0, 1); got {alpha!r}")
    records = []
    for key, sub in _groups(data, by_cols):
        y = pd.to_numeric(sub[dv]).to_numpy(dtype=float)
        if y.size < 3:
            raise InputError(
                f"group {dict(zip(by_cols, key, strict=True))} has {y.size} observation(s); "
                "Shapiro-Wilk needs at least 3"
            )
        res = stats.shapiro(y)
        p = float(res.pvalue)
        records.append((*key, y.size, float(res.statistic), p, bool(p > alpha)))
    return pd.DataFrame.from_records(records, columns=[*by_cols, "n", "W", "p_val", "normal"])


# --------------------------------------------------------------------------------------------
# Friedman
# --------------------------------------------------------------------------------------------


def friedman(
    data: pd.DataFrame, dv: str, within: str | Sequence[str], subject: str
) -> dict[str, float]:
    """Friedman rank-sum test of ``dv`` across the conditions of ``within``.

    Parameters
    ----------
    data : pandas.DataFrame
        Long-format data.
    dv : str
        Response column.
    within : str or sequence of str
        Condition column(s); several columns are crossed into one condition factor
        (e.g. human noise x robot noise x controller gives 8 conditions).
    subject : str
        Subject (block) column. Replicate observations of a subject in a condition are
        averaged first; every subject must have every condition.

    Returns
    -------
    dict
        ``Q`` (float, Friedman's chi-squared statistic, tie-corrected as in scipy and R),
        ``df`` (int, conditions - 1), ``p_val`` (float, chi-squared approximation), ``n``
        (int, subjects) and ``k`` (int, conditions).

    Raises
    ------
    InputError
        Missing columns or values, an incomplete block, or fewer than 3 conditions (use
        :func:`paired_wilcoxon` for two) or fewer than 2 subjects.
    """
    cond = as_names(within, "within")
    _check(data, dv, [*cond, subject])
    table = _wide(data, dv, cond, subject, "")
    n, k = table.shape
    if k < 3:
        raise InputError(
            f"Friedman's test needs at least 3 conditions; {cond} has {k}. "
            "Use paired_wilcoxon for two conditions"
        )
    if n < 2:
        raise InputError(f"Friedman's test needs at least 2 subjects; got {n}")
    res = stats.friedmanchisquare(*(table.iloc[:, j].to_numpy() for j in range(k)))
    return {
        "Q": float(res.statistic),
        "df": int(k - 1),
        "p_val": float(res.pvalue),
        "n": int(n),
        "k": int(k),
    }


# --------------------------------------------------------------------------------------------
# paired tests
# --------------------------------------------------------------------------------------------


def paired_wilcoxon(
    data: pd.DataFrame,
    dv: str,
    factor: str,
    subject: str,
    by: str | Sequence[str] = (),
    pairs: Sequence[tuple[Any, Any]] | None = None,
    correction: str | None = "holm",
    *,
    family: str = "by",
) -> pd.DataFrame:
    """Paired Wilcoxon signed-rank tests between levels of ``factor``, Holm-corrected.

    Parameters
    ----------
    data : pandas.DataFrame
        Long-format data.
    dv : str
        Response column.
    factor : str
        Column whose levels are compared (e.g. the controller).
    subject : str
        Subject column pairing the observations. Replicates of a subject in a level (within
        a ``by`` group) are averaged first; every subject needs both levels of each pair.
    by : str or sequence of str, optional
        Columns defining groups in which the comparisons are made (e.g. the noise condition).
    pairs : sequence of (level, level), optional
        Pairs ``(A, B)`` to compare; default all pairs of levels in level order (categorical
        order, else sorted).
    correction : str or None, optional
        Multiple-comparison method of :func:`statsmodels.stats.multitest.multipletests`
        (default ``"holm"``, Holm-Bonferroni); ``None`` or ``"none"`` for no correction.
    family : {"by", "all"}, keyword-only
        The family over which ``correction`` is applied: the comparisons within each ``by``
        group (default) or all rows of the result.

    Returns
    -------
    pandas.DataFrame
        One row per group and pair: the ``by`` columns, ``A``, ``B``, ``n`` (subjects),
        ``W`` (scipy's two-sided statistic, the smaller of the signed-rank sums),
        ``p_unc`` (two-sided p, exact for small samples without ties or zeros, as
        :func:`scipy.stats.wilcoxon` chooses), ``p_corr`` and ``median_diff`` (median of
        ``A - B`` over subjects, units of ``dv``).

    Raises
    ------
    InputError
        Missing columns or values, a pair level that does not occur, an incomplete pairing,
        an unknown ``family`` or ``correction``.
    """
    by_cols = as_names(by, "by")
    _check(data, dv, [factor, subject, *by_cols])
    if family not in ("by", "all"):
        raise InputError(f"family must be 'by' or 'all'; got {family!r}")
    levels = _levels(data[factor])
    if pairs is None:
        pair_list = list(itertools.combinations(levels, 2))
    else:
        pair_list = [tuple(p) for p in pairs]
        for pair in pair_list:
            if len(pair) != 2:
                raise InputError(f"each pair must have two levels; got {pair!r}")
            unknown = [lv for lv in pair if lv not in levels]
            if unknown:
                raise InputError(
                    f"level(s) {unknown} of {factor!r} not in data; levels are {levels}"
                )
    records: list[tuple[Any, ...]] = []
    for key, sub in _groups(data, by_cols):
        where = f" in group {dict(zip(by_cols, key, strict=True))}" if by_cols else ""
        for a, b in pair_list:
            pair_rows = sub[sub[factor].isin([a, b])]
            table = _wide(pair_rows, dv, [factor], subject, where)
            if a not in table.columns or b not in table.columns:
                raise InputError(
                    f"levels {a!r} and {b!r} of {factor!r} are not both present{where}"
                )
            diff = (table[a] - table[b]).to_numpy(dtype=float)
            res = stats.wilcoxon(table[a].to_numpy(), table[b].to_numpy())
            records.append(
                (
                    *key,
                    a,
                    b,
                    diff.size,
                    float(res.statistic),
                    float(res.pvalue),
                    float(np.median(diff)),
                )
            )
    out = pd.DataFrame.from_records(
        records, columns=[*by_cols, "A", "B", "n", "W", "p_unc", "median_diff"]
    )
    out.insert(len(out.columns) - 1, "p_corr", _correct(out, by_cols, correction, family))
    return out


def _holm_adjusted(p: np.ndarray) -> np.ndarray:
    """Holm-Bonferroni adjusted p-values, the arithmetic of statsmodels' ``"holm"``.

    The same operations as :func:`statsmodels.stats.multitest.multipletests` with
    ``method="holm"`` (sort, ``p_(i) (n - i)``, running maximum, clip at 1, unsort), so the
    bits are the same; that function also calls :func:`gc.collect` on every Holm call, which
    takes a sizeable fraction of a second in a process holding many objects.

    Parameters
    ----------
    p : ndarray, shape (n,)
        Unadjusted p-values.

    Returns
    -------
    ndarray, shape (n,)
        Adjusted p-values, in the order of ``p``.
    """
    p = np.asarray(p)
    order = np.argsort(p)
    adjusted = np.maximum.accumulate(np.take(p, order) * np.arange(p.size, 0, -1))
    adjusted[adjusted > 1] = 1
    out = np.empty_like(adjusted)
    out[order] = adjusted
    return out


def _correct(
    out: pd.DataFrame, by_cols: list[str], correction: str | None, family: str
) -> np.ndarray:
    p = out["p_unc"].to_numpy(dtype=float)
    if correction is None or correction == "none":
        return p.copy()
    corrected = np.empty_like(p)
    if family == "all" or not by_cols:
        families = [np.arange(p.size)]
    else:
        families = [np.asarray(ix) for ix in out.groupby(by_cols, sort=False).indices.values()]
    for ix in families:
        if correction.lower() in ("h", "holm"):
            corrected[ix] = _holm_adjusted(p[ix])
            continue
        try:
            corrected[ix] = multipletests(p[ix], method=correction)[1]
        except ValueError as err:
            raise InputError(
                f"unknown correction {correction!r}; use a statsmodels multipletests method "
                "such as 'holm', 'bonferroni' or 'fdr_bh', or None"
            ) from err
    return corrected


def paired_ttest(
    a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray
) -> dict[str, float]:
    """Paired (dependent-samples) two-sided t-test of ``a`` against ``b``.

    Parameters
    ----------
    a, b : array_like, shape (n,)
        Paired observations (same subject order), finite.

    Returns
    -------
    dict
        ``T`` (float, t statistic of ``a - b``), ``dof`` (int, n - 1), ``p_val`` (float,
        two-sided) and ``mean_diff`` (float, mean of ``a - b``, units of the data).

    Raises
    ------
    InputError
        Different lengths, fewer than 2 pairs, or non-finite values.
    """
    x = np.asarray(a, dtype=float).reshape(-1)
    y = np.asarray(b, dtype=float).reshape(-1)
    if x.shape != y.shape:
        raise InputError(f"a and b must have the same length; got {x.size} and {y.size}")
    if x.size < 2:
        raise InputError(f"a paired t-test needs at least 2 pairs; got {x.size}")
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        raise InputError("a and b must be finite; drop missing pairs first")
    res = stats.ttest_rel(x, y)
    return {
        "T": float(res.statistic),
        "dof": int(x.size - 1),
        "p_val": float(res.pvalue),
        "mean_diff": float(np.mean(x - y)),
    }


# --------------------------------------------------------------------------------------------
# learning trend in the last trials
# --------------------------------------------------------------------------------------------


_NAN_FIT = {"slope": math.nan, "se": math.nan, "p_val": math.nan}


_METHODS = ("lbfgs", "powell", "nm", "bfgs")


def _fit_slope(y: np.ndarray, t: np.ndarray, groups: np.ndarray) -> tuple[dict[str, float], str]:
    """Random-intercept LMM ``y ~ 1 + t`` (REML); returns estimates and a note.

    The optimisers of :data:`_METHODS` are tried in turn until one converges: statsmodels'
    default (L-BFGS) can fail with a singular matrix when the random-intercept variance is
    near zero, where the derivative-free ones still converge.
    """
    exog = np.column_stack([np.ones_like(t), t])
    failures: list[str] = []
    result = None
    boundary = False
    for method in _METHODS:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                fitted = MixedLM(y, exog, groups=groups).fit(reml=True, method=[method])
            except (np.linalg.LinAlgError, ValueError, ZeroDivisionError) as err:
                failures.append(f"{method}: {type(err).__name__}: {err}".splitlines()[0])
                continue
        if not getattr(fitted, "converged", False):
            failures.append(f"{method}: did not converge")
            continue
        result = fitted
        boundary = any("boundary" in str(w.message) for w in caught)
        break
    if result is None:
        return dict(_NAN_FIT), "fit failed (" + "; ".join(failures) + ")"
    slope = float(np.asarray(result.fe_params)[1])
    se = float(np.asarray(result.bse_fe)[1])
    if not (np.isfinite(slope) and np.isfinite(se)) or se <= 0.0:
        return dict(_NAN_FIT), "singular fit: the slope's standard error is not finite"
    p = float(2.0 * stats.norm.sf(abs(slope / se)))
    note = "random-intercept variance at the boundary (singular fit)" if boundary else ""
    return {"slope": slope, "se": se, "p_val": p}, note


def last_trials_slope(
    data: pd.DataFrame,
    dv: str,
    trial: str,
    subject: str,
    group: str | Sequence[str] = (),
    last: int = 4,
    *,
    alpha: float = 0.05,
) -> pd.DataFrame:
    """Test for a trend over the last trials of each condition (is performance stable?).

    For each subject and ``group`` the ``last`` trials with the highest ``trial`` values are
    kept and numbered ``trial_index = 0 .. last-1`` (the final trial is ``last - 1``; a
    subject with fewer trials keeps what it has, numbered from the end). Then, separately for
    each ``group``, the linear mixed-effects model ``dv ~ 1 + trial_index`` with a random
    intercept per subject is fitted by REML (statsmodels' ``MixedLM``), and the slope's Wald
    z-test is reported. One model per group (rather than one model with a group x trial
    interaction) lets each condition have its own subject and residual variances.

    Parameters
    ----------
    data : pandas.DataFrame
        Long-format data, one row per trial.
    dv : str
        Response column (e.g. an error in deg).
    trial : str
        Numeric trial order column (larger is later).
    subject : str
        Subject column (random intercept).
    group : str or sequence of str, optional
        Condition columns; one model per group. Empty: one model for all rows.
    last : int, optional
        Number of final trials kept per subject and group (default 4, as in the paper).
    alpha : float, keyword-only
        Level of the slope test (default 0.05).

    Returns
    -------
    pandas.DataFrame
        One row per group: the ``group`` columns, ``slope`` (units of ``dv`` per trial),
        ``se``, ``p_val`` (two-sided Wald z), ``flat`` (``p_val > alpha``; ``False`` when the
        model could not be fitted), ``n_subjects``, ``n_obs`` and ``note`` (empty when the fit
        was regular; otherwise why values are NaN, or that the random-intercept variance is
        at zero, in which case the slope equals the ordinary least-squares slope).

    Raises
    ------
    InputError
        Missing columns or values, a non-numeric ``trial``, or ``last < 2``.
    """
    group_cols = as_names(group, "group")
    _check(data, dv, [trial, subject, *group_cols])
    if not isinstance(last, int | np.integer) or isinstance(last, bool) or last < 2:
        raise InputError(f"last must be an integer >= 2 (a slope needs two trials); got {last!r}")
    if not 0.0 < alpha < 1.0:
        raise InputError(f"alpha must be in (0, 1); got {alpha!r}")
    trial_values = pd.to_numeric(data[trial], errors="coerce")
    if trial_values.isna().any():
        raise InputError(f"trial column {trial!r} must be numeric (the trial order)")

    frame = data.assign(_y=pd.to_numeric(data[dv]).astype(float), _t=trial_values)
    frame = frame.sort_values("_t", kind="stable")
    keys = [subject, *group_cols]
    # Position from the end within each subject x group: 0 is the final trial.
    from_end = frame.groupby(keys, sort=False, observed=True).cumcount(ascending=False)
    kept = frame[from_end < last].assign(_index=(last - 1 - from_end[from_end < last]))

    records = []
    for key, sub in _groups(kept, group_cols):
        per_subject = sub.groupby(subject, observed=True).size()
        short = int((per_subject < last).sum())
        subj_codes, _ = pd.factorize(sub[subject])
        if len(per_subject) < 2:
            fit, note = dict(_NAN_FIT), "fewer than 2 subjects: no random-intercept model"
        else:
            fit, note = _fit_slope(
                sub["_y"].to_numpy(dtype=float),
                sub["_index"].to_numpy(dtype=float),
                np.asarray(subj_codes),
            )
        if short:
            extra = f"{short} subject(s) had fewer than {last} trials"
            note = f"{note}; {extra}" if note else extra
        p = fit["p_val"]
        records.append(
            (*key, fit["slope"], fit["se"], p, bool(p > alpha), len(per_subject), len(sub), note)
        )
    return pd.DataFrame.from_records(
        records,
        columns=[*group_cols, "slope", "se", "p_val", "flat", "n_subjects", "n_obs", "note"],
    )
