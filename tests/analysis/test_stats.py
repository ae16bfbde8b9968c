"""Tests of the experiment's statistics against cited values and hand computations."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import statsmodels.formula.api as smf
from scipy import stats

from soie._errors import InputError
from soie.analysis.stats import (
    friedman,
    last_trials_slope,
    paired_ttest,
    paired_wilcoxon,
    shapiro_by,
)

# --------------------------------------------------------------------------------------------
# Shapiro-Wilk
# --------------------------------------------------------------------------------------------

# Data and values of scipy's original Shapiro-Wilk test (Royston's AS R94 algorithm, the one
# R's shapiro.test uses): W = 0.90047299861907959, p = 0.042089745402336121.
SHAPIRO_X1 = [
    0.11,
    7.87,
    4.61,
    10.14,
    7.95,
    3.14,
    0.46,
    4.43,
    0.21,
    4.75,
    0.71,
    1.52,
    3.24,
    0.93,
    0.42,
    4.97,
    9.53,
    4.55,
    0.47,
    6.66,
]


def test_shapiro_by_cited_value_and_grouping() -> None:
    rng = np.random.default_rng(0)
    other = rng.normal(size=15)
    data = pd.DataFrame({"cond": ["x1"] * 20 + ["z"] * 15, "y": [*SHAPIRO_X1, *other]})
    out = shapiro_by(data, "y", "cond")
    assert list(out.columns) == ["cond", "n", "W", "p_val", "normal"]
    x1 = out.set_index("cond").loc["x1"]
    # The cited values have 8+ digits; AS R94 is deterministic: 1e-6 leaves room for its
    # float32-era polynomial constants differing in the last digits across versions.
    assert x1["W"] == pytest.approx(0.900472998619, abs=1e-6)
    assert x1["p_val"] == pytest.approx(0.042089745402, abs=1e-6)
    assert not x1["normal"]  # p < 0.05
    z = out.set_index("cond").loc["z"]
    direct = stats.shapiro(other)
    assert z["W"] == direct.statistic  # the same call on the same group: identical
    assert z["n"] == 15


def test_shapiro_by_without_groups_and_errors() -> None:
    data = pd.DataFrame({"y": SHAPIRO_X1})
    out = shapiro_by(data, "y", ())
    assert len(out) == 1 and list(out.columns) == ["n", "W", "p_val", "normal"]
    with pytest.raises(InputError, match="has 2 observation"):
        shapiro_by(pd.DataFrame({"g": ["a", "a", "b", "b", "b"], "y": [1.0, 2, 3, 4, 6]}), "y", "g")
    with pytest.raises(InputError, match=r"column\(s\) \['nope'\] not in data"):
        shapiro_by(data, "y", "nope")


# --------------------------------------------------------------------------------------------
# Friedman
# --------------------------------------------------------------------------------------------


def test_friedman_hand_computed() -> None:
    # Ranks within subject (no ties): s1 1,2,3; s2 1,3,2; s3 1,2,3; s4 2,1,3 -> R = 5, 8, 11.
    # Q = 12 / (n k (k+1)) * sum R^2 - 3 n (k+1) = 12/48 * 210 - 48 = 4.5, df = 2,
    # p = exp(-Q/2) = exp(-2.25) (chi-squared with 2 df).
    values = {
        "s1": [1.0, 2.0, 3.0],
        "s2": [1.0, 3.0, 2.0],
        "s3": [0.5, 0.7, 0.9],
        "s4": [5.0, 4.0, 6.0],
    }
    rows = [(s, c, v) for s, vs in values.items() for c, v in zip("abc", vs, strict=True)]
    data = pd.DataFrame(rows, columns=["subj", "cond", "y"])
    res = friedman(data, "y", "cond", "subj")
    assert res["Q"] == pytest.approx(4.5, rel=1e-12)  # exact arithmetic, round-off only
    assert res["df"] == 2 and res["n"] == 4 and res["k"] == 3
    assert res["p_val"] == pytest.approx(np.exp(-2.25), rel=1e-12)  # closed form, round-off
    # Replicates are averaged: duplicating every row changes nothing.
    doubled = friedman(pd.concat([data, data]), "y", "cond", "subj")
    assert doubled["Q"] == pytest.approx(res["Q"], rel=1e-12)


def test_friedman_r_rounding_times() -> None:
    # R ?friedman.test, Hollander & Wolfe (1973) p. 140: "Friedman chi-squared = 11.143,
    # df = 2, p-value = 0.003805" (with ties, so the tie correction is exercised).
    times = np.array(
        [
            [5.40, 5.50, 5.55],
            [5.85, 5.70, 5.75],
            [5.20, 5.60, 5.50],
            [5.55, 5.50, 5.40],
            [5.90, 5.85, 5.70],
            [5.45, 5.55, 5.60],
            [5.40, 5.40, 5.35],
            [5.45, 5.50, 5.35],
            [5.25, 5.15, 5.00],
            [5.85, 5.80, 5.70],
            [5.25, 5.20, 5.10],
            [5.65, 5.55, 5.45],
            [5.60, 5.35, 5.45],
            [5.05, 5.00, 4.95],
            [5.50, 5.50, 5.40],
            [5.45, 5.55, 5.50],
            [5.55, 5.55, 5.35],
            [5.45, 5.50, 5.55],
            [5.50, 5.45, 5.25],
            [5.65, 5.60, 5.40],
            [5.70, 5.65, 5.55],
            [6.30, 6.30, 6.25],
        ]
    )
    methods = ["Round Out", "Narrow Angle", "Wide Angle"]
    data = pd.DataFrame(
        [(i, m, times[i, j]) for i in range(22) for j, m in enumerate(methods)],
        columns=["player", "method", "time"],
    )
    res = friedman(data, "time", "method", "player")
    # R prints 3 decimals for Q and 4 significant digits for p: half a unit in the last digit.
    assert abs(res["Q"] - 11.143) <= 5e-4
    assert abs(res["p_val"] - 0.003805) <= 5e-7
    assert res["df"] == 2


def test_friedman_crosses_several_columns_and_validates() -> None:
    rng = np.random.default_rng(5)
    rows = [(f"s{s}", h, c, rng.normal()) for s in range(6) for h in "SN" for c in ("A", "B")]
    data = pd.DataFrame(rows, columns=["subj", "human", "ctrl", "y"])
    res = friedman(data, "y", ["human", "ctrl"], "subj")
    assert res["k"] == 4 and res["df"] == 3
    with pytest.raises(InputError, match="at least 3 conditions"):
        friedman(data, "y", "ctrl", "subj")
    with pytest.raises(InputError, match="subject 's0' has no observation"):
        friedman(data.iloc[1:], "y", ["human", "ctrl"], "subj")


# --------------------------------------------------------------------------------------------
# paired Wilcoxon
# --------------------------------------------------------------------------------------------

# R ?wilcox.test, Hollander & Wolfe (1973) p. 29: depression scale before (x) and after (y)
# therapy; wilcox.test(x, y, paired = TRUE, alternative = "greater") gives V = 40,
# p-value = 0.01953.
DEPRESSION_X = [1.83, 0.50, 1.62, 2.48, 1.68, 1.88, 1.55, 3.06, 1.30]
DEPRESSION_Y = [0.878, 0.647, 0.598, 2.05, 1.06, 1.29, 1.06, 3.14, 1.29]


def test_paired_wilcoxon_cited_and_exact() -> None:
    data = pd.DataFrame(
        {
            "subj": list(range(9)) * 2,
            "time": ["before"] * 9 + ["after"] * 9,
            "score": DEPRESSION_X + DEPRESSION_Y,
        }
    )
    out = paired_wilcoxon(data, "score", "time", "subj", pairs=[("before", "after")])
    row = out.iloc[0]
    assert (row["A"], row["B"], row["n"]) == ("before", "after", 9)
    # Two-sided W = min(W+, W-) = 45 - 40 = 5 (R's V = W+ = 40).
    assert row["W"] == 5
    # Exact null: P(W+ <= 5) = #{subsets of 1..9 with sum <= 5} / 2^9 = 10 / 512, two-sided
    # doubles it; R's one-sided 0.01953 is half of it to its 4 printed digits.
    assert row["p_unc"] == pytest.approx(20 / 512, rel=1e-12)  # exact distribution
    assert abs(row["p_unc"] / 2 - 0.01953) <= 5e-6  # half a unit in R's last digit
    assert row["p_corr"] == row["p_unc"]  # a family of one comparison
    diff = np.subtract(DEPRESSION_X, DEPRESSION_Y)
    assert row["median_diff"] == pytest.approx(np.median(diff), rel=1e-12)  # same numbers


def _holm(p: np.ndarray) -> np.ndarray:
    """Holm step-down by hand: adj_(i) = max_{j<=i} min(1, (m - j + 1) p_(j))."""
    order = np.argsort(p)
    m = p.size
    adjusted = np.empty_like(p)
    running = 0.0
    for rank, idx in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[idx]))
        adjusted[idx] = running
    return adjusted


@pytest.fixture
def controllers() -> pd.DataFrame:
    rng = np.random.default_rng(42)
    rows = []
    for cond in ("NN", "NS"):
        for s in range(12):
            base = rng.normal(0, 1)
            for ctrl, shift in (("HIC", 0.0), ("SOIE", -1.0), ("low", -0.3)):
                for rep in range(2):  # replicate trials are averaged
                    rows.append((cond, f"p{s}", ctrl, rep, base + shift + rng.normal(0, 0.6)))
    return pd.DataFrame(rows, columns=["cond", "subj", "ctrl", "rep", "err"])


def test_paired_wilcoxon_matches_scipy_and_hand_holm(controllers: pd.DataFrame) -> None:
    out = paired_wilcoxon(controllers, "err", "ctrl", "subj", by="cond")
    assert list(out.columns) == ["cond", "A", "B", "n", "W", "p_unc", "p_corr", "median_diff"]
    assert len(out) == 6  # 2 conditions x 3 pairs
    for cond, sub in out.groupby("cond"):
        means = (
            controllers[controllers["cond"] == cond]
            .groupby(["subj", "ctrl"])["err"]
            .mean()
            .unstack()
        )
        for row in sub.itertuples():
            direct = stats.wilcoxon(means[row.A], means[row.B])
            assert row.W == direct.statistic  # same call on the same means: identical
            assert row.p_unc == direct.pvalue
            assert row.median_diff == pytest.approx(
                np.median(means[row.A] - means[row.B]), rel=1e-12
            )  # round-off only
        # Holm within each condition, computed by hand; round-off only.
        np.testing.assert_allclose(sub["p_corr"], _holm(sub["p_unc"].to_numpy()), rtol=1e-12)
    # Default pairs follow sorted level order.
    assert list(out.loc[out["cond"] == "NN", ["A", "B"]].itertuples(index=False, name=None)) == [
        ("HIC", "SOIE"),
        ("HIC", "low"),
        ("SOIE", "low"),
    ]


def test_paired_wilcoxon_family_all_and_no_correction(controllers: pd.DataFrame) -> None:
    out = paired_wilcoxon(controllers, "err", "ctrl", "subj", by="cond", family="all")
    # Holm over all six rows, by hand; round-off only.
    np.testing.assert_allclose(out["p_corr"], _holm(out["p_unc"].to_numpy()), rtol=1e-12)
    raw = paired_wilcoxon(controllers, "err", "ctrl", "subj", by="cond", correction=None)
    np.testing.assert_array_equal(raw["p_corr"], raw["p_unc"])


def test_paired_wilcoxon_errors(controllers: pd.DataFrame) -> None:
    with pytest.raises(InputError, match=r"level\(s\) \['PID'\] of 'ctrl' not in data"):
        paired_wilcoxon(controllers, "err", "ctrl", "subj", pairs=[("HIC", "PID")])
    incomplete = controllers[~((controllers["subj"] == "p3") & (controllers["ctrl"] == "SOIE"))]
    with pytest.raises(InputError, match="subject 'p3' has no observation"):
        paired_wilcoxon(incomplete, "err", "ctrl", "subj", by="cond")
    with pytest.raises(InputError, match="unknown correction 'holmes'"):
        paired_wilcoxon(controllers, "err", "ctrl", "subj", correction="holmes")
    with pytest.raises(InputError, match="family must be"):
        paired_wilcoxon(controllers, "err", "ctrl", "subj", family="each")


# --------------------------------------------------------------------------------------------
# paired t-test
# --------------------------------------------------------------------------------------------


def test_paired_ttest_r_sleep() -> None:
    # R: with(sleep, t.test(extra[group == 1], extra[group == 2], paired = TRUE)) gives
    # t = -4.0621, df = 9, p-value = 0.002833, mean difference -1.58.
    g1 = [0.7, -1.6, -0.2, -1.2, -0.1, 3.4, 3.7, 0.8, 0.0, 2.0]
    g2 = [1.9, 0.8, 1.1, 0.1, -0.1, 4.4, 5.5, 1.6, 4.6, 3.4]
    res = paired_ttest(g1, g2)
    assert abs(res["T"] - (-4.0621)) <= 5e-5  # half a unit in R's last printed digit
    assert res["dof"] == 9
    assert abs(res["p_val"] - 0.002833) <= 5e-7  # half a unit in R's last printed digit
    assert res["mean_diff"] == pytest.approx(-1.58, abs=1e-12)  # exact decimal data
    with pytest.raises(InputError, match="same length"):
        paired_ttest(g1, g2[:-1])
    with pytest.raises(InputError, match="finite"):
        paired_ttest([1.0, np.nan, 2.0], [1.0, 2.0, 3.0])


# --------------------------------------------------------------------------------------------
# learning trend in the last trials
# --------------------------------------------------------------------------------------------


def _trials(
    slopes: dict[str, float],
    seed: int,
    n_subj: int = 12,
    n_trials: int = 10,
    subject_sd: float = 1.0,
) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    rows = []
    for s in range(n_subj):
        offset = rng.normal(0, subject_sd)
        for cond, slope in slopes.items():
            for t in range(1, n_trials + 1):
                rows.append((f"p{s}", cond, t, 5 + offset + slope * t + rng.normal(0, 0.5)))
    return pd.DataFrame(rows, columns=["subj", "cond", "trial", "err"])


def test_last_trials_slope_flat_and_trend() -> None:
    data = _trials({"flat": 0.0, "trend": 0.8}, seed=1)
    out = last_trials_slope(data, "err", "trial", "subj", group="cond")
    assert list(out.columns) == [
        "cond",
        "slope",
        "se",
        "p_val",
        "flat",
        "n_subjects",
        "n_obs",
        "note",
    ]
    rec = out.set_index("cond").to_dict("index")
    flat, trend = rec["flat"], rec["trend"]
    assert (out["n_obs"] == 48).all() and (out["n_subjects"] == 12).all()  # last 4 of 10
    assert flat["flat"] and flat["p_val"] > 0.05
    assert not trend["flat"] and trend["p_val"] < 1e-6
    # The true slopes lie within 3 standard errors of the estimates (seeded draw).
    assert abs(flat["slope"] - 0.0) < 3 * flat["se"]
    assert abs(trend["slope"] - 0.8) < 3 * trend["se"]
    assert (out["note"] == "").all()

    for cond in ("flat", "trend"):
        last = data[(data["cond"] == cond) & (data["trial"] > 6)]
        # Every subject has the same trial indices, so the GLS slope of the random-intercept
        # model equals the OLS slope whatever the variances: round-off only.
        ols = np.polyfit(last["trial"], last["err"], 1)[0]
        assert rec[cond]["slope"] == pytest.approx(ols, rel=1e-8)
        # With an interior (positive) subject variance, REML's residual variance equals the
        # subject-dummy OLS residual mean square, hence the same slope SE; 1e-4 leaves room
        # for the optimiser's convergence tolerance.
        fixed = smf.ols("err ~ C(subj) + trial", last).fit()
        assert rec[cond]["se"] == pytest.approx(fixed.bse["trial"], rel=1e-4)


def test_last_trials_slope_singular_and_degenerate_fits() -> None:
    # No subject variance at all: the random-intercept variance goes to the boundary.
    data = _trials({"flat": 0.0}, seed=2, subject_sd=0.0)
    out = last_trials_slope(data, "err", "trial", "subj").to_dict("records")
    assert len(out) == 1
    last = data[data["trial"] > 6]
    # GLS = OLS identity as above: round-off only.
    ols = np.polyfit(last["trial"], last["err"], 1)[0]
    assert out[0]["slope"] == pytest.approx(ols, rel=1e-8)
    assert np.isfinite(out[0]["se"])
    # A constant response cannot be fitted: NaN and a note, not an exception.
    const = last_trials_slope(data.assign(err=1.0), "err", "trial", "subj").to_dict("records")
    assert np.isnan(const[0]["slope"]) and np.isnan(const[0]["p_val"])
    assert not const[0]["flat"]
    assert const[0]["note"].startswith("fit failed")
    # One subject: no random-intercept model.
    one = last_trials_slope(data[data["subj"] == "p0"], "err", "trial", "subj")
    rec = one.to_dict("records")[0]
    assert np.isnan(rec["slope"]) and "fewer than 2 subjects" in rec["note"]


def test_last_trials_slope_keeps_last_trials_and_notes_short_subjects() -> None:
    data = _trials({"a": 0.0}, seed=3)
    short = data[~((data["subj"] == "p0") & (data["trial"] >= 8))]  # p0 has trials 1..7
    rec = last_trials_slope(short, "err", "trial", "subj", last=5).to_dict("records")[0]
    assert rec["n_obs"] == 12 * 5  # p0 keeps its own last 5 (3..7)
    assert "fewer than" not in rec["note"]
    tiny = short[~((short["subj"] == "p1") & (short["trial"] >= 3))]  # p1 has trials 1, 2
    rec = last_trials_slope(tiny, "err", "trial", "subj", last=5).to_dict("records")[0]
    assert rec["n_obs"] == 11 * 5 + 2
    assert "1 subject(s) had fewer than 5 trials" in rec["note"]
    with pytest.raises(InputError, match="last must be an integer >= 2"):
        last_trials_slope(data, "err", "trial", "subj", last=1)
    with pytest.raises(InputError, match="trial column 'cond' must be numeric"):
        last_trials_slope(data.assign(cond="x"), "err", "cond", "subj")


def test_last_trials_slope_is_deterministic() -> None:
    a = last_trials_slope(_trials({"x": 0.1}, seed=9), "err", "trial", "subj")
    b = last_trials_slope(_trials({"x": 0.1}, seed=9), "err", "trial", "subj")
    pd.testing.assert_frame_equal(a, b)


def test_holm_is_statsmodels_holm_bit_for_bit() -> None:
    # soie adjusts Holm p-values itself (statsmodels' Holm branch calls gc.collect() on every
    # call); the same operations must give the same bits as multipletests(method="holm").
    from statsmodels.stats.multitest import multipletests

    from soie.analysis.stats import _holm_adjusted

    rng = np.random.default_rng(7)
    cases = [
        rng.uniform(0, 1, 12),
        rng.uniform(0, 0.02, 9),  # every adjusted value below 1
        np.array([0.3, 0.01, 0.3, 0.01, 0.5]),  # ties
        np.array([0.9, 0.8, 0.95]),  # clipped at 1
        np.array([0.04, np.nan, 0.001]),  # a NaN (an untestable pair) sorts last
        np.array([0.2]),
        np.array([], dtype=float),
    ]
    for p in cases:
        want = multipletests(p, method="holm")[1]
        assert _holm_adjusted(p).tobytes() == want.tobytes(), p
