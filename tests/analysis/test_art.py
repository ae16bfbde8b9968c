"""Tests of the Aligned Rank Transform ANOVA against ARTool's reference data.

Reference data: ``tests/data/artool`` (see its README.md): the example data sets of the R
package ARTool (Higgins et al. 1990, Elkin et al. 2021) with the aligned responses and ranks
ARTool publishes for them, and the ANOVA tables ARTool's own tests expect (below).
"""

from __future__ import annotations

import itertools
from decimal import Decimal
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import statsmodels.formula.api as smf
from scipy import stats
from statsmodels.stats.anova import AnovaRM, anova_lm

from soie._errors import InputError
from soie.analysis.art import art_align_rank, art_anova, factorial_anova

#: The reference tables, carried with the tests (no file outside the repository is read).
REFERENCE = Path(__file__).resolve().parents[1] / "data" / "artool"


def _art(name: str) -> pd.DataFrame:
    """``<name>.art.csv``: the data set with ARTool's aligned responses and ranks."""
    return pd.read_csv(REFERENCE / f"{name}.art.csv")


def _data(name: str) -> pd.DataFrame:
    """The data set `name`: ``ElkinABC.csv``, or the data columns of ``<name>.art.csv``."""
    if name == "ElkinABC":
        return pd.read_csv(REFERENCE / "ElkinABC.csv")
    art = _art(name)
    return art.loc[:, [c for c in art.columns if not c.startswith(("aligned.", "ART."))]]


def _half_unit(printed: str) -> float:
    """Half a unit in the last digit of a printed reference value (its rounding error)."""
    exponent = Decimal(printed).as_tuple().exponent
    assert isinstance(exponent, int)
    return 0.5 * 10.0**exponent


# Data set -> (dv, factors in ARTool's formula order, between, within, subject).
DESIGNS: dict[str, tuple[str, list[str], list[str], list[str], str | None]] = {
    "HigginsABC": ("Y", ["A", "B", "C"], ["A", "B"], ["C"], "Subject"),
    "Higgins1990Table1": ("Response", ["Row", "Column"], ["Row", "Column"], [], None),
    "Higgins1990Table5": (
        "DryMatter",
        ["Moisture", "Fertilizer"],
        ["Moisture"],
        ["Fertilizer"],
        "Tray",
    ),
}

# ARTool tests/testthat/test.anova.art.R (4 dp) and, for Table5, the README's longer p values.
# Columns: term, error, df1, df2, F, p (as printed).
EXPECTED = {
    "HigginsABC": [
        ("A", "Subject", 1, 4, "120.4706", "0.0004"),
        ("B", "Subject", 1, 4, "120.4706", "0.0004"),
        ("C", "Within", 1, 4, "14.3217", "0.0194"),
        ("A:B", "Subject", 1, 4, "81.9200", "0.0008"),
        ("A:C", "Within", 1, 4, "0.1259", "0.7407"),
        ("B:C", "Within", 1, 4, "0.2319", "0.6553"),
        ("A:B:C", "Within", 1, 4, "0.9715", "0.3801"),
    ],
    "Higgins1990Table5": [
        ("Moisture", "Tray", 3, 8, "23.8326", "0.00024199"),
        ("Fertilizer", "Within", 3, 24, "122.4017", "1.1124e-14"),
        ("Moisture:Fertilizer", "Within", 9, 24, "5.1180", "0.00064665"),
    ],
    "Higgins1990Table1": [
        ("Row", "Residual", 2, 27, "29.9925", "0.0000"),
        ("Column", "Residual", 2, 27, "77.8668", "0.0000"),
        ("Row:Column", "Residual", 4, 27, "0.6417", "0.6374"),
    ],
}


def _art_anova(name: str, strata: str = "pooled") -> pd.DataFrame:
    dv, _, between, within, subject = DESIGNS[name]
    data = _data(name)
    return art_anova(data, dv, within, between, subject, strata=strata)


# --------------------------------------------------------------------------------------------
# alignment and ranks
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(DESIGNS))
def test_alignment_and_ranks_match_artool(name: str) -> None:
    dv, factors, *_ = DESIGNS[name]
    art = _art(name)
    ours = art_align_rank(art[[dv, *factors]], dv, factors)
    prefix = f"{dv}..for."
    aligned_cols = [c for c in art.columns if c.startswith(f"aligned.{prefix}")]
    assert len(aligned_cols) == 2 ** len(factors) - 1
    for col in aligned_cols:
        term = col.removeprefix(f"aligned.{prefix}").replace(".", ":")
        # ARTool's expect_equal tolerance is ~1.5e-8; the README reports agreement <= 4e-15.
        np.testing.assert_allclose(ours[f"aligned_{term}"], art[col], rtol=0, atol=1e-8)
        # Ranks are small integers or halves: they must agree exactly.
        np.testing.assert_array_equal(
            ours[f"art_{term}"], art[f"ART.{prefix}{term.replace(':', '.')}"]
        )


def test_align_rank_column_names_and_index() -> None:
    data = pd.DataFrame(
        {"a": ["x", "y"] * 4, "b": ["p"] * 4 + ["q"] * 4, "y": np.arange(8.0)},
        index=range(10, 18),
    )
    out = art_align_rank(data, "y", ["a", "b"])
    assert list(out.columns) == [
        "aligned_a",
        "aligned_b",
        "aligned_a:b",
        "art_a",
        "art_b",
        "art_a:b",
    ]
    assert list(out.index) == list(data.index)


@pytest.mark.parametrize("name", list(DESIGNS))
def test_aligned_columns_sum_to_zero(name: str) -> None:
    dv, factors, *_ = DESIGNS[name]
    data = _data(name)
    out = art_align_rank(data, dv, factors)
    scale = np.abs(data[dv]).sum()
    for col in [c for c in out.columns if c.startswith("aligned_")]:
        # Exact in arithmetic; float sums of n values of size |y| err by ~n * eps * |y|.
        assert abs(out[col].sum()) <= 1e-12 * scale


@pytest.mark.parametrize("name", list(DESIGNS))
def test_anova_of_aligned_response_removes_other_effects(name: str) -> None:
    dv, factors, between, within, subject = DESIGNS[name]
    data = _data(name)
    aligned = art_align_rank(data, dv, factors)
    for col in [c for c in aligned.columns if c.startswith("aligned_")]:
        term = col.removeprefix("aligned_")
        frame = data.assign(_aligned=aligned[col])
        table = factorial_anova(frame, "_aligned", within, between, subject)
        others = table[table["term"] != term]
        # F for a stripped effect is round-off over a finite residual: ~1e-25 here, far below
        # any F that matters; the effect kept is large in these data sets.
        assert (others["F"] < 1e-10).all(), others
        assert (table.loc[table["term"] == term, "F"] > 1e-3).all()


# --------------------------------------------------------------------------------------------
# ANOVA tables
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(EXPECTED))
def test_art_anova_matches_artool(name: str) -> None:
    table = _art_anova(name)
    expected = EXPECTED[name]
    assert list(table.columns) == ["term", "F", "df1", "df2", "p_val", "error"]
    assert list(table["term"]) == [row[0] for row in expected]
    for (term, error, df1, df2, f_txt, p_txt), row in zip(
        expected, table.to_dict("records"), strict=True
    ):
        # The subject stratum carries the subject column's name, as R prints it.
        assert row["error"] == error, term
        assert (row["df1"], row["df2"]) == (df1, df2), term
        # References are printed rounded: allow half a unit in their last digit.
        f, p = row["F"], row["p_val"]
        assert abs(f - float(f_txt)) <= _half_unit(f_txt), (term, f)
        assert abs(p - float(p_txt)) <= _half_unit(p_txt), (term, p)


def test_term_order_is_between_then_within_like_r() -> None:
    data = _data("HigginsABC")
    table = art_anova(data, "Y", within=["C"], between=["B", "A"], subject="Subject")
    assert list(table["term"]) == ["B", "A", "C", "B:A", "B:C", "A:C", "B:A:C"]
    default = _art_anova("HigginsABC").set_index("term")
    # Renaming the order of factors changes labels only, not the tests.
    for term, row in table.set_index("term").iterrows():
        key = ":".join(sorted(str(term).split(":"), key="ABC".index))
        assert row["F"] == pytest.approx(default.loc[key, "F"], rel=1e-12)  # same arithmetic


@pytest.mark.parametrize("name", ["HigginsABC", "Higgins1990Table5"])
def test_separate_equals_pooled_with_one_within_factor(name: str) -> None:
    # With one within factor and one observation per subject and level, Error(S/W) has a
    # single within stratum S:W, which is the pooled within stratum of Error(S).
    pooled = _art_anova(name)
    separate = _art_anova(name, strata="separate")
    # Two different computations (subject dummies vs per-subject contrasts): round-off only.
    np.testing.assert_allclose(separate["F"], pooled["F"], rtol=1e-9)
    np.testing.assert_array_equal(separate["df2"], pooled["df2"])


def test_separate_strata_match_statsmodels_anovarm() -> None:
    # AnovaRM rejects a factor called "C" and returns nothing for one-letter names: rename.
    data = _data("ElkinABC").rename(columns={"S": "subj", "A": "fa", "B": "fb", "C": "fc"})
    ours = factorial_anova(data, "Y", within=["fa", "fb", "fc"], subject="subj", strata="separate")
    theirs = AnovaRM(data, "Y", "subj", within=["fa", "fb", "fc"]).fit().anova_table
    assert list(ours["term"]) == list(theirs.index)
    # Both are exact least-squares computations on the same data: round-off only.
    np.testing.assert_allclose(ours["F"], theirs["F Value"], rtol=1e-8)
    np.testing.assert_array_equal(ours["df1"], theirs["Num DF"])
    np.testing.assert_array_equal(ours["df2"], theirs["Den DF"])
    np.testing.assert_allclose(ours["p_val"], theirs["Pr > F"], rtol=1e-8)
    assert list(ours["error"]) == [f"subj:{t}" for t in ours["term"]]


def test_separate_strata_match_anovarm_with_three_level_factors() -> None:
    rng = np.random.default_rng(7)
    rows = [
        (f"s{s}", f"w{w}", f"v{v}", rng.normal(0.3 * w - 0.2 * v * w + 0.1 * s, 1.0))
        for s in range(10)
        for w in range(3)
        for v in range(2)
    ]
    data = pd.DataFrame(rows, columns=["subj", "fw", "fv", "y"])
    ours = factorial_anova(data, "y", within=["fw", "fv"], subject="subj", strata="separate")
    theirs = AnovaRM(data, "y", "subj", within=["fw", "fv"]).fit().anova_table
    # Exact computations on the same data: round-off only.
    np.testing.assert_allclose(ours["F"], theirs["F Value"], rtol=1e-8)
    assert list(ours["df1"]) == [2, 1, 2]
    assert list(ours["df2"]) == [18, 9, 18]


def test_separate_strata_with_a_between_factor_match_difference_scores() -> None:
    # Mixed design: group G (3 x 4 subjects) between, W (2 levels) and V (3 levels) within.
    # For a two-level within factor the S:W stratum is a one-way ANOVA of the per-subject
    # difference scores d = mean(W=w1) - mean(W=w0): F(G:W) is its F for G and F(W) is the
    # test of its (unweighted) grand mean, n * mean(d)^2 / MS_within-groups.
    rng = np.random.default_rng(3)
    rows = []
    for g in range(3):
        for s in range(4):
            subject_offset = rng.normal(0, 1)
            for w in range(2):
                for v in range(3):
                    mu = subject_offset + 0.5 * w * (g - 1) + 0.3 * v + 0.4 * w
                    rows.append((f"g{g}", f"s{g}{s}", f"w{w}", f"v{v}", mu + rng.normal(0, 0.7)))
    data = pd.DataFrame(rows, columns=["grp", "subj", "fw", "fv", "y"])
    table = factorial_anova(
        data, "y", within=["fw", "fv"], between="grp", subject="subj", strata="separate"
    ).set_index("term")
    wide = data.pivot_table(index=["grp", "subj"], columns="fw", values="y", aggfunc="mean")
    d = (wide["w1"] - wide["w0"]).reset_index(name="d")
    groups = [sub["d"].to_numpy() for _, sub in d.groupby("grp")]
    one_way = stats.f_oneway(*groups)
    ms_within = sum(((x - x.mean()) ** 2).sum() for x in groups) / (len(d) - len(groups))
    f_w = len(d) * d["d"].mean() ** 2 / ms_within
    # Exact identities: round-off only.
    assert table.loc["grp:fw", "F"] == pytest.approx(one_way.statistic, rel=1e-9)
    assert table.loc["fw", "F"] == pytest.approx(f_w, rel=1e-9)
    assert table.loc["fw", "error"] == "subj:fw"
    assert table.loc["fw", "df2"] == 9  # (12 subjects - 3 groups) * 1
    assert table.loc["fv", "df2"] == 18  # (12 - 3) * (3 - 1)
    # The between-subject term: a one-way ANOVA of subject means.
    subj_means = data.groupby(["grp", "subj"])["y"].mean().reset_index()
    f_g = stats.f_oneway(*(sub["y"].to_numpy() for _, sub in subj_means.groupby("grp")))
    assert table.loc["grp", "F"] == pytest.approx(f_g.statistic, rel=1e-9)  # exact identity
    assert table.loc["grp", "error"] == "subj"


def test_pooled_within_terms_match_statsmodels_ols() -> None:
    # Error(S) within stratum = OLS with subject dummies; between-free design, Type III.
    data = _data("ElkinABC").rename(columns={"A": "fa", "B": "fb", "C": "fc"})
    ours = factorial_anova(data, "Y", within=["fa", "fb", "fc"], subject="S").set_index("term")
    fit = smf.ols("Y ~ C(S, Sum) + C(fa, Sum) * C(fb, Sum) * C(fc, Sum)", data).fit()
    theirs = anova_lm(fit, typ=3)
    for term in ours.index:
        label = ":".join(f"C({f}, Sum)" for f in term.split(":"))
        # Same least-squares problem: round-off only.
        assert ours.loc[term, "F"] == pytest.approx(theirs.loc[label, "F"], rel=1e-8)
        assert ours.loc[term, "df2"] == theirs.loc["Residual", "df"]


def test_unbalanced_linear_model_is_type_iii() -> None:
    # Drop rows so cells are unequal (Type I and Type III differ), keep every cell.
    data = _data("Higgins1990Table1").drop(index=[0, 1, 5, 13, 30]).reset_index(drop=True)
    ours = factorial_anova(data, "Response", between=["Row", "Column"]).set_index("term")
    fit = smf.ols("Response ~ C(Row, Sum) * C(Column, Sum)", data).fit()
    theirs = anova_lm(fit, typ=3)
    for term, label in [
        ("Row", "C(Row, Sum)"),
        ("Column", "C(Column, Sum)"),
        ("Row:Column", "C(Row, Sum):C(Column, Sum)"),
    ]:
        # Same least-squares problem: round-off only.
        assert ours.loc[term, "F"] == pytest.approx(theirs.loc[label, "F"], rel=1e-8)
        assert ours.loc[term, "p_val"] == pytest.approx(theirs.loc[label, "PR(>F)"], rel=1e-7)


def test_three_way_within_design_like_the_experiment() -> None:
    # 12 subjects x human noise x robot noise x controller, one observation per cell.
    rng = np.random.default_rng(11)
    levels = [("S", "N"), ("S", "N"), ("SOIE", "HIC")]
    rows = []
    for s in range(12):
        offset = rng.normal(0, 1)
        for h, r, c in itertools.product(*levels):
            effect = 1.0 * (c == "HIC") * (r == "N")
            rows.append((f"p{s}", h, r, c, offset + effect + rng.normal(0, 0.5)))
    data = pd.DataFrame(rows, columns=["participant", "human", "robot", "controller", "J"])
    table = art_anova(
        data,
        "J",
        within=["human", "robot", "controller"],
        subject="participant",
        strata="separate",
    )
    assert list(table["df2"]) == [11] * 7  # (12 - 1) * 1 for every 2-level within term
    p_planted = table.set_index("term").to_dict("index")["robot:controller"]["p_val"]
    assert p_planted < 0.05  # the planted robot x controller effect is found
    assert np.isfinite(table["F"]).all()


# --------------------------------------------------------------------------------------------
# input validation
# --------------------------------------------------------------------------------------------


@pytest.fixture
def small() -> pd.DataFrame:
    return pd.DataFrame(
        {
            "subj": [f"s{i}" for i in range(6) for _ in range(2)],
            "grp": ["g1"] * 6 + ["g2"] * 6,
            "a": ["a1", "a2"] * 6,
            "y": [1.0, 2.5, 0.7, 2.9, 1.2, 2.2, 0.9, 3.1, 1.4, 2.6, 1.1, 2.8],
        }
    )


def test_rejects_missing_column(small: pd.DataFrame) -> None:
    with pytest.raises(InputError, match=r"column\(s\) \['zz'\] not in data"):
        art_anova(small, "zz", within="a", subject="subj")
    with pytest.raises(InputError, match=r"column\(s\) \['b'\] not in data"):
        art_anova(small, "y", within=["a", "b"], subject="subj")


def test_rejects_nan_in_dv(small: pd.DataFrame) -> None:
    small.loc[3, "y"] = np.nan
    with pytest.raises(InputError, match="dv column 'y' has 1 missing"):
        art_anova(small, "y", within="a", subject="subj")


def test_rejects_single_level_factor(small: pd.DataFrame) -> None:
    with pytest.raises(InputError, match="factor 'b' has only one level"):
        art_anova(small.assign(b="b1"), "y", within=["a", "b"], subject="subj")


def test_rejects_unknown_strata(small: pd.DataFrame) -> None:
    with pytest.raises(InputError, match="strata must be one of"):
        art_anova(small, "y", within="a", subject="subj", strata="nested")


def test_rejects_unbalanced_within_design(small: pd.DataFrame) -> None:
    with pytest.raises(InputError, match="unbalanced design: subject 's5' has 0"):
        art_anova(small.iloc[:-1], "y", within="a", subject="subj")


def test_rejects_between_factor_varying_within_subject(small: pd.DataFrame) -> None:
    with pytest.raises(InputError, match="between factor 'a' varies within subject 's0'"):
        art_anova(small, "y", between="a", subject="subj")


def test_rejects_empty_cell(small: pd.DataFrame) -> None:
    data = small[~((small["grp"] == "g2") & (small["a"] == "a2"))]
    with pytest.raises(InputError, match=r"cell \(grp='g2', a='a2'\) has no observations"):
        art_anova(data, "y", between=["grp", "a"])


def test_rejects_design_without_residual_df(small: pd.DataFrame) -> None:
    one_each = small.drop_duplicates(["grp", "a"])
    with pytest.raises(InputError, match="no residual degrees of freedom"):
        art_anova(one_each, "y", between=["grp", "a"])


def test_rejects_column_used_twice(small: pd.DataFrame) -> None:
    with pytest.raises(InputError, match="named more than once"):
        art_anova(small, "y", within="a", between="a", subject="subj")


def test_rejects_no_factors(small: pd.DataFrame) -> None:
    with pytest.raises(InputError, match="at least one factor"):
        art_anova(small, "y", subject="subj")
