"""Aligned Rank Transform (ART) ANOVA for factorial designs.

The Aligned Rank Transform (Wobbrock, Findlater, Gergle & Higgins, CHI 2011; Higgins,
Blair & Tashtoush 1990) makes a non-parametric factorial ANOVA out of ordinary ANOVAs: for
each effect ``T`` of interest the response is *aligned* (every effect except ``T`` is
stripped out), the aligned values are ranked, and a full-factorial ANOVA of those ranks is
fitted, of which only the row for ``T`` is reported.

This module follows the procedure of the R package ARTool (Kay et al.) as published:

* aligned response for effect ``T`` = ``(y - mean of y in its full-factorial cell)`` +
  estimated effect of ``T``, the estimated effect being the inclusion-exclusion sum
  ``sum over subsets S of T of (-1)**(|T| - |S|) * (mean of y over the levels of S)``
  (the empty subset is the grand mean);
* aligned values are rounded to 8 decimals (``-floor(log10(sqrt(eps)))``) before ranking so
  that floating-point ties rank equally, then ranked with average ranks for ties;
* the ANOVA of the ranks uses sum-to-zero coding and Type III sums of squares.

Three error structures are available (:func:`factorial_anova`, :func:`art_anova`):

``subject=None``
    An ordinary linear model (R: ``lm(y ~ A*B)``, ``car::Anova(type=3)``); every term is
    tested against the residual mean square.
``subject`` given, ``strata="pooled"``
    R's ``aov(y ~ A*B*C + Error(Subject))``: terms made only of between-subject factors are
    tested in the subject stratum (on subject means, against subject-to-subject variation
    within between-subject cells); terms that involve a within-subject factor are tested in
    the within stratum against the pooled within-subject residual.
``subject`` given, ``strata="separate"``
    R's ``aov(y ~ ... + Error(Subject/(W1*W2*...)))``, the textbook repeated-measures error
    terms: a term whose within-subject part is ``U`` (e.g. ``A:W1`` has ``U = W1``) is tested
    against the ``Subject:U`` interaction (nested within between-subject cells).

The designs with a subject need to be balanced within subjects (every subject observed equally
often in every combination of within factors). Between-subject cells may hold different
numbers of subjects; the between-subject part then uses Type III sums of squares on subject
means, which equals R's ``aov`` when the cells are equal (``aov`` is sequential otherwise).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import linalg as sla
from scipy import stats

from soie._errors import InputError
from soie.analysis._common import as_names, numeric_dv, require_columns

__all__ = ["art_align_rank", "art_anova", "factorial_anova"]

#: Decimals kept before ranking, ``-floor(log10(sqrt(eps)))`` for float64 (= 8), as ARTool.
_RANK_DECIMALS = int(-math.floor(math.log10(math.sqrt(np.finfo(float).eps))))

_STRATA = ("pooled", "separate")

_COLUMNS = ["term", "F", "df1", "df2", "p_val", "error"]

Term = tuple[str, ...]


# --------------------------------------------------------------------------------------------
# input handling
# --------------------------------------------------------------------------------------------


def _check_columns(data: pd.DataFrame, dv: str, factors: list[str], extra: list[str]) -> None:
    """Check that the columns exist, are not repeated, and the response is finite."""
    require_columns(
        data,
        [dv, *factors, *extra],
        " named more than once among dv, factors and subject; each column may play one role",
    )
    if not factors:
        raise InputError("give at least one factor (within or between)")
    if len(data) == 0:
        raise InputError("data has no rows")
    y = numeric_dv(data, dv)
    if not np.isfinite(y.to_numpy(dtype=float)).all():
        raise InputError(f"dv column {dv!r} has infinite values; drop those rows first")
    for col in [*factors, *extra]:
        if data[col].isna().any():
            raise InputError(
                f"column {col!r} has missing values; every row needs a level of {col!r}"
            )


def _factor_codes(column: pd.Series) -> tuple[np.ndarray, list[object]]:
    """Integer codes ``0..k-1`` and the level labels, in categorical or sorted order."""
    if isinstance(column.dtype, pd.CategoricalDtype):
        cat = column.cat.remove_unused_categories()
        return np.asarray(cat.cat.codes, dtype=np.intp), list(cat.cat.categories)
    codes, uniques = pd.factorize(column, sort=True)
    return np.asarray(codes, dtype=np.intp), list(uniques)


@dataclass(frozen=True)
class _Factors:
    """Integer-coded factors of a data set."""

    names: list[str]
    codes: dict[str, np.ndarray]
    levels: dict[str, list[object]]

    @classmethod
    def from_data(cls, data: pd.DataFrame, names: list[str]) -> _Factors:
        codes: dict[str, np.ndarray] = {}
        levels: dict[str, list[object]] = {}
        for name in names:
            codes[name], levels[name] = _factor_codes(data[name])
            if len(levels[name]) < 2:
                raise InputError(
                    f"factor {name!r} has only one level ({levels[name]!r}); "
                    "remove it from the factors or add data for its other levels"
                )
        return cls(names, codes, levels)

    def n_levels(self, name: str) -> int:
        return len(self.levels[name])

    def cell_index(self, names: Sequence[str]) -> tuple[np.ndarray, int]:
        """Flat index of each row's cell of ``names`` (C order) and the number of cells."""
        if not names:
            n = len(next(iter(self.codes.values())))
            return np.zeros(n, dtype=np.intp), 1
        shape = tuple(self.n_levels(f) for f in names)
        index = np.ravel_multi_index(tuple(self.codes[f] for f in names), shape)
        return np.asarray(index, dtype=np.intp), int(np.prod(shape))

    def describe_cell(self, names: Sequence[str], flat: int) -> str:
        shape = tuple(self.n_levels(f) for f in names)
        idx = np.unravel_index(flat, shape)
        return ", ".join(f"{f}={self.levels[f][int(i)]!r}" for f, i in zip(names, idx, strict=True))


def _terms(factors: Sequence[str]) -> list[Term]:
    """All main effects and interactions in R's ``A*B*C`` order (by order, then position)."""
    return [
        combo for r in range(1, len(factors) + 1) for combo in itertools.combinations(factors, r)
    ]


def _term_name(term: Term) -> str:
    return ":".join(term)


# --------------------------------------------------------------------------------------------
# alignment and ranking
# --------------------------------------------------------------------------------------------


def _group_means(y: np.ndarray, index: np.ndarray, n_cells: int) -> np.ndarray:
    """Mean of ``y`` over the rows of each cell, returned per row."""
    sums = np.bincount(index, weights=y, minlength=n_cells)
    counts = np.bincount(index, minlength=n_cells)
    with np.errstate(invalid="ignore", divide="ignore"):
        means = sums / counts
    return means[index]


def _align(y: np.ndarray, fac: _Factors) -> dict[Term, np.ndarray]:
    """Aligned responses for every effect of the full factorial of ``fac.names``."""
    full_index, n_full = fac.cell_index(fac.names)
    residual = y - _group_means(y, full_index, n_full)
    marginal: dict[Term, np.ndarray] = {(): np.full_like(y, y.mean())}
    for term in _terms(fac.names):
        index, n_cells = fac.cell_index(term)
        marginal[term] = _group_means(y, index, n_cells)
    aligned: dict[Term, np.ndarray] = {}
    for term in _terms(fac.names):
        effect = np.zeros_like(y)
        for r in range(len(term) + 1):
            sign = -1.0 if (len(term) - r) % 2 else 1.0
            for subset in itertools.combinations(term, r):
                effect += sign * marginal[subset]
        aligned[term] = residual + effect
    return aligned


def _rank(aligned: np.ndarray) -> np.ndarray:
    """Average-tie ranks of aligned values after rounding to :data:`_RANK_DECIMALS`."""
    return np.asarray(stats.rankdata(np.round(aligned, _RANK_DECIMALS), method="average"))


def art_align_rank(data: pd.DataFrame, dv: str, factors: str | Sequence[str]) -> pd.DataFrame:
    """Aligned responses and their ranks for every effect of a full-factorial design.

    Parameters
    ----------
    data : pandas.DataFrame
        Long-format data, one row per observation.
    dv : str
        Column of the response (numeric, no missing values).
    factors : str or sequence of str
        Factor columns. Effects are all main effects and interactions of these factors in R's
        ``A*B*C`` order: mains, then two-way, then three-way, ... . A subject column is not a
        factor here: alignment uses the factors only.

    Returns
    -------
    pandas.DataFrame
        Same index as ``data``. For each effect ``T`` (factor names joined by ``':'``) the
        column ``aligned_<T>`` holds the aligned response (units of ``dv``), then, for each
        effect, ``art_<T>`` holds its average-tie rank (1 .. n) computed after rounding the
        aligned values to 8 decimals.

    Raises
    ------
    InputError
        If a column is missing, ``dv`` has missing or non-numeric values, a factor has a single
        level or missing values.

    Notes
    -----
    Aligned response for ``T`` = ``y - m_cell + sum_{S subset of T} (-1)^{|T|-|S|} m_S`` where
    ``m_cell`` is the mean of ``y`` in the row's full-factorial cell and ``m_S`` the mean of
    ``y`` over the rows sharing the row's levels of the factors in ``S`` (``m_{}`` is the grand
    mean). Every aligned column sums to zero.
    """
    names = as_names(factors, "factors")
    _check_columns(data, dv, names, [])
    fac = _Factors.from_data(data, names)
    y = pd.to_numeric(data[dv]).to_numpy(dtype=float)
    aligned = _align(y, fac)
    out: dict[str, np.ndarray] = {}
    for term, values in aligned.items():
        out[f"aligned_{_term_name(term)}"] = values
    for term, values in aligned.items():
        out[f"art_{_term_name(term)}"] = _rank(values)
    return pd.DataFrame(out, index=data.index)


# --------------------------------------------------------------------------------------------
# linear-model machinery
# --------------------------------------------------------------------------------------------


def _sum_coding(codes: np.ndarray, k: int) -> np.ndarray:
    """Sum-to-zero (effect) coding, shape ``(n, k - 1)``: last level is ``-1`` everywhere."""
    out = np.zeros((codes.size, k - 1))
    rows = np.flatnonzero(codes < k - 1)
    out[rows, codes[rows]] = 1.0
    out[codes == k - 1, :] = -1.0
    return out


def _row_kron(blocks: list[np.ndarray]) -> np.ndarray:
    """Row-wise Kronecker product of design blocks, each ``(n, p_i)`` -> ``(n, prod p_i)``."""
    out = blocks[0]
    for block in blocks[1:]:
        out = (out[:, :, None] * block[:, None, :]).reshape(out.shape[0], -1)
    return out


def _term_columns(fac: _Factors, term: Term, rows: np.ndarray | None = None) -> np.ndarray:
    """Sum-coded design columns of a term (product of its factors' codings)."""
    blocks = []
    for name in term:
        codes = fac.codes[name] if rows is None else fac.codes[name][rows]
        blocks.append(_sum_coding(codes, fac.n_levels(name)))
    return _row_kron(blocks)


def _sse(x: np.ndarray, y: np.ndarray) -> tuple[float, int]:
    """Residual sum of squares of the least-squares fit of ``y`` on ``x`` and rank of ``x``."""
    if x.shape[1] == 0:
        return float(y @ y), 0
    beta, _, rank, _ = np.linalg.lstsq(x, y, rcond=None)
    resid = y - x @ beta
    return float(resid @ resid), int(rank)


@dataclass(frozen=True)
class _Test:
    ss: float
    df1: int
    ss_resid: float
    df2: int
    error: str


def _type3(
    y: np.ndarray,
    base: np.ndarray,
    columns: dict[Term, np.ndarray],
    tested: list[Term],
    error: str,
) -> dict[Term, _Test]:
    """Type III tests: drop each tested term's columns from the full model in turn.

    ``base`` are columns always kept (intercept, subject dummies), ``columns`` the columns of
    every term in the model, ``tested`` the terms to report.
    """
    full = np.hstack([base, *columns.values()])
    ss_full, rank_full = _sse(full, y)
    df2 = y.size - rank_full
    out: dict[Term, _Test] = {}
    for term in tested:
        reduced = np.hstack([base, *(c for t, c in columns.items() if t != term)])
        ss_red, rank_red = _sse(reduced, y)
        out[term] = _Test(max(ss_red - ss_full, 0.0), rank_full - rank_red, ss_full, df2, error)
    return out


def _f_test(test: _Test) -> tuple[float, float]:
    """F ratio and upper-tail p value; ``inf`` / 0 when the residual is exactly zero."""
    if test.df1 == 0:
        return math.nan, math.nan
    ms = test.ss / test.df1
    ms_resid = test.ss_resid / test.df2
    if ms_resid <= 0.0:
        f = math.inf if ms > 0.0 else math.nan
    else:
        f = ms / ms_resid
    p = float(stats.f.sf(f, test.df1, test.df2)) if not math.isnan(f) else math.nan
    return float(f), p


# --------------------------------------------------------------------------------------------
# designs
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Design:
    """A validated factorial design, reused for every response (aligned ranks, raw y)."""

    between: list[str]
    within: list[str]
    subject: str | None
    strata: str
    fac: _Factors
    subject_codes: np.ndarray | None
    subject_levels: list[object]

    @property
    def factors(self) -> list[str]:
        return [*self.between, *self.within]


def _design(
    data: pd.DataFrame,
    dv: str,
    within: str | Sequence[str],
    between: str | Sequence[str],
    subject: str | None,
    strata: str,
) -> _Design:
    within_names = as_names(within, "within")
    between_names = as_names(between, "between")
    if strata not in _STRATA:
        raise InputError(f"strata must be one of {list(_STRATA)}; got {strata!r}")
    if subject is not None and not isinstance(subject, str):
        raise InputError(f"subject must be a column name or None; got {subject!r}")
    factors = [*between_names, *within_names]
    extra = [] if subject is None else [subject]
    _check_columns(data, dv, factors, extra)
    fac = _Factors.from_data(data, factors)

    if subject is None:
        index, n_cells = fac.cell_index(factors)
        counts = np.bincount(index, minlength=n_cells)
        if (counts == 0).any():
            empty = int(np.flatnonzero(counts == 0)[0])
            raise InputError(
                f"cell ({fac.describe_cell(factors, empty)}) has no observations; "
                "the full factorial needs data in every cell"
            )
        return _Design(between_names, within_names, None, strata, fac, None, [])

    s_codes, s_levels = _factor_codes(data[subject])
    n_subj = len(s_levels)
    # Between factors must be constant within each subject.
    for name in between_names:
        per_subject = pd.Series(fac.codes[name]).groupby(s_codes).nunique()
        varying = per_subject[per_subject > 1]
        if len(varying):
            who = s_levels[int(varying.index[0])]
            raise InputError(
                f"between factor {name!r} varies within subject {who!r}; list it in "
                "`within` or fix the data"
            )
    # Every between cell must hold at least one subject.
    if between_names:
        b_index, n_bcells = fac.cell_index(between_names)
        b_per_subject = np.zeros(n_subj, dtype=np.intp)
        b_per_subject[s_codes] = b_index
        present = np.bincount(b_per_subject, minlength=n_bcells)
        if (present == 0).any():
            empty = int(np.flatnonzero(present == 0)[0])
            raise InputError(
                f"between-subject cell ({fac.describe_cell(between_names, empty)}) has no "
                "subjects; every combination of between factors needs subjects"
            )
    # Balanced within subjects: same count in every (subject, within cell).
    w_index, n_wcells = fac.cell_index(within_names)
    counts = np.bincount(s_codes * n_wcells + w_index, minlength=n_subj * n_wcells)
    counts = counts.reshape(n_subj, n_wcells)
    if (counts != counts[0, 0]).any():
        s_bad, w_bad = (int(v[0]) for v in np.nonzero(counts != counts[0, 0]))
        where = fac.describe_cell(within_names, w_bad) if within_names else "all"
        raise InputError(
            f"unbalanced design: subject {s_levels[s_bad]!r} has {counts[s_bad, w_bad]} "
            f"observation(s) in within cell ({where}) but subject {s_levels[0]!r} has "
            f"{counts[0, 0]} in its first cell; every subject needs the same number of "
            "observations in every combination of within factors"
        )
    return _Design(between_names, within_names, subject, strata, fac, s_codes, s_levels)


def _anova_lm(y: np.ndarray, d: _Design) -> dict[Term, _Test]:
    """Ordinary linear model, Type III, residual error."""
    terms = _terms(d.factors)
    columns = {t: _term_columns(d.fac, t) for t in terms}
    return _type3(y, np.ones((y.size, 1)), columns, terms, "Residual")


def _first_rows(d: _Design) -> np.ndarray:
    """Index of each subject's first row (between factors are constant within a subject)."""
    assert d.subject_codes is not None
    _, first = np.unique(d.subject_codes, return_index=True)
    return np.asarray(first, dtype=np.intp)


def _between_tests(
    response: np.ndarray,
    d: _Design,
    u: Term,
    name: str,
) -> dict[Term, _Test]:
    """Tests of the terms ``B + u`` (``B`` any subset of between factors) in stratum ``u``.

    ``response`` has shape ``(n_subjects, q)``: per-subject scores on ``q`` orthonormal
    contrasts spanning the ``u`` interaction (``q = 1``, the subject mean, for ``u = ()``).
    Each subject contributes ``q`` rows; a term's columns are its between-factor coding
    times the ``q x q`` identity, so each contrast gets its own coefficient.
    """
    first = _first_rows(d)
    n_subj, q = response.shape
    eye = np.eye(q)
    y = response.reshape(-1)
    columns: dict[Term, np.ndarray] = {}
    b_subsets: list[Term] = [(), *_terms(d.between)]
    for b in b_subsets:
        b_cols = np.ones((n_subj, 1)) if not b else _term_columns(d.fac, b, first)
        columns[(*b, *u)] = np.kron(b_cols, eye)
    tested = [t for t in columns if t]  # the intercept of the subject stratum is not a term
    tests = _type3(y, np.zeros((y.size, 0)), columns, tested, name)
    return tests


def _cell_means(y: np.ndarray, d: _Design, u: Term) -> np.ndarray:
    """Per-subject means over the cells of within factors ``u``, shape ``(n_subj, cells)``."""
    assert d.subject_codes is not None
    index, n_cells = d.fac.cell_index(u)
    n_subj = len(d.subject_levels)
    flat = d.subject_codes * n_cells + index
    sums = np.bincount(flat, weights=y, minlength=n_subj * n_cells)
    counts = np.bincount(flat, minlength=n_subj * n_cells)
    return (sums / counts).reshape(n_subj, n_cells)


def _contrasts(d: _Design, u: Term) -> np.ndarray:
    """Orthonormal basis of the ``u`` interaction space over its cells (C order)."""
    basis = np.ones((1, 1))
    for name in u:
        basis = np.kron(basis, sla.helmert(d.fac.n_levels(name)).T)
    return basis


def _anova_pooled(y: np.ndarray, d: _Design) -> dict[Term, _Test]:
    """``Error(subject)``: a subject stratum and one pooled within stratum."""
    assert d.subject is not None and d.subject_codes is not None
    out: dict[Term, _Test] = {}
    if d.between:
        means = _cell_means(y, d, ())
        out.update(_between_tests(means, d, (), d.subject))
    within_terms = [t for t in _terms(d.factors) if set(t) & set(d.within)]
    if within_terms:
        dummies = np.zeros((y.size, len(d.subject_levels)))
        dummies[np.arange(y.size), d.subject_codes] = 1.0
        columns = {t: _term_columns(d.fac, t) for t in within_terms}
        out.update(_type3(y, dummies, columns, within_terms, "Within"))
    return out


def _anova_separate(y: np.ndarray, d: _Design) -> dict[Term, _Test]:
    """``Error(subject/(W1*W2*...))``: one stratum per subset of within factors."""
    assert d.subject is not None
    out: dict[Term, _Test] = {}
    for u in [(), *_terms(d.within)]:
        if not u and not d.between:
            continue
        scores = _cell_means(y, d, u) @ _contrasts(d, u)
        name = d.subject if not u else f"{d.subject}:{_term_name(u)}"
        out.update(_between_tests(scores, d, u, name))
    return out


def _run(y: np.ndarray, d: _Design) -> dict[Term, _Test]:
    if d.subject is None:
        tests = _anova_lm(y, d)
    elif d.strata == "pooled":
        tests = _anova_pooled(y, d)
    else:
        tests = _anova_separate(y, d)
    for term, test in tests.items():
        if test.df2 <= 0:
            raise InputError(
                f"no residual degrees of freedom for {_term_name(term)!r} in the "
                f"{test.error!r} error stratum; the design needs replication (more "
                "observations per cell or more subjects)"
            )
    return tests


def _canonical(term: Term, order: list[str]) -> Term:
    return tuple(sorted(term, key=order.index))


def _table(rows: list[tuple[Term, _Test]]) -> pd.DataFrame:
    records = []
    for term, test in rows:
        f, p = _f_test(test)
        records.append((_term_name(term), f, test.df1, test.df2, p, test.error))
    table = pd.DataFrame.from_records(records, columns=_COLUMNS)
    return table.astype({"F": float, "df1": int, "df2": int, "p_val": float})


def factorial_anova(
    data: pd.DataFrame,
    dv: str,
    within: str | Sequence[str] = (),
    between: str | Sequence[str] = (),
    subject: str | None = None,
    *,
    strata: str = "pooled",
) -> pd.DataFrame:
    """Parametric full-factorial ANOVA (Type III, sum-to-zero coding) of ``dv``.

    This is the ANOVA that :func:`art_anova` fits to each aligned-rank response, available on
    its own (for the raw response, or to check an alignment).

    Parameters
    ----------
    data : pandas.DataFrame
        Long-format data, one row per observation.
    dv : str
        Response column (numeric, finite, no missing values).
    within : str or sequence of str, optional
        Within-subject factor columns.
    between : str or sequence of str, optional
        Between-subject factor columns (constant within each subject).
    subject : str or None, optional
        Subject (block) column. ``None`` fits an ordinary linear model, in which case
        ``within`` and ``between`` are simply factors.
    strata : {"pooled", "separate"}, keyword-only
        Error structure when ``subject`` is given: ``"pooled"`` is R's ``Error(Subject)``,
        ``"separate"`` is R's ``Error(Subject/(W1*W2*...))`` (see the module docstring).

    Returns
    -------
    pandas.DataFrame
        One row per term, terms in R's ``A*B*C`` order over ``[*between, *within]``, columns
        ``term`` (factor names joined by ``':'``), ``F``, ``df1``, ``df2``, ``p_val`` and
        ``error`` (the error stratum: ``"Residual"``; the subject column's name for the
        subject stratum; ``"Within"`` for the pooled within stratum;
        ``"<subject>:<U>"`` for the separate stratum of within factors ``U``).

    Raises
    ------
    InputError
        Missing columns, missing or non-numeric response, a factor with one level, an empty
        cell, a between factor that varies within a subject, a design that is unbalanced
        within subjects, no residual degrees of freedom, or an unknown ``strata``.
    """
    d = _design(data, dv, within, between, subject, strata)
    y = pd.to_numeric(data[dv]).to_numpy(dtype=float)
    tests = _run(y, d)
    by_name = {_canonical(t, d.factors): v for t, v in tests.items()}
    return _table([(t, by_name[t]) for t in _terms(d.factors)])


def art_anova(
    data: pd.DataFrame,
    dv: str,
    within: str | Sequence[str] = (),
    between: str | Sequence[str] = (),
    subject: str | None = None,
    *,
    strata: str = "pooled",
) -> pd.DataFrame:
    """Aligned Rank Transform ANOVA (ARTool's procedure) of a full-factorial design.

    For every effect ``T`` the response is aligned for ``T`` and ranked
    (:func:`art_align_rank`), the full-factorial ANOVA of :func:`factorial_anova` is fitted to
    those ranks, and only its row for ``T`` is kept.

    Parameters
    ----------
    data : pandas.DataFrame
        Long-format data, one row per observation.
    dv : str
        Response column (numeric, finite, no missing values).
    within : str or sequence of str, optional
        Within-subject factor columns.
    between : str or sequence of str, optional
        Between-subject factor columns (constant within each subject).
    subject : str or None, optional
        Subject (block) column; ``None`` for an ordinary linear model on the ranks. The
        subject is not a factor of the alignment.
    strata : {"pooled", "separate"}, keyword-only
        Error structure when ``subject`` is given. ``"pooled"`` (default) is what ARTool does
        for ``art(y ~ A*B*C + Error(Subject))``; ``"separate"`` gives the classical
        repeated-measures error terms ``Error(Subject/(W1*W2*...))``, one per within term.

    Returns
    -------
    pandas.DataFrame
        One row per effect, in R's ``A*B*C`` order over ``[*between, *within]``, columns
        ``term``, ``F``, ``df1``, ``df2``, ``p_val``, ``error`` (as :func:`factorial_anova`).

    Raises
    ------
    InputError
        As :func:`factorial_anova`.

    References
    ----------
    J. O. Wobbrock, L. Findlater, D. Gergle, J. J. Higgins, "The Aligned Rank Transform for
    nonparametric factorial analyses using only ANOVA procedures", CHI 2011.
    M. Kay, L. A. Elkin, J. J. Higgins, J. O. Wobbrock, ARTool (R package).

    Examples
    --------
    >>> import pandas as pd
    >>> df = pd.DataFrame({
    ...     "subject": [f"s{i}" for i in range(6) for _ in range(2)],
    ...     "a": ["a1", "a2"] * 6,
    ...     "y": [1.0, 2.5, 0.7, 2.9, 1.2, 2.2, 0.9, 3.1, 1.4, 2.6, 1.1, 2.8],
    ... })
    >>> art_anova(df, "y", within="a", subject="subject")[["term", "df1", "df2"]]
      term  df1  df2
    0    a    1    5
    """
    d = _design(data, dv, within, between, subject, strata)
    y = pd.to_numeric(data[dv]).to_numpy(dtype=float)
    aligned = _align(y, d.fac)
    rows: list[tuple[Term, _Test]] = []
    for term in _terms(d.factors):
        tests = _run(_rank(aligned[term]), d)
        by_name = {_canonical(t, d.factors): v for t, v in tests.items()}
        rows.append((term, by_name[term]))
    return _table(rows)
