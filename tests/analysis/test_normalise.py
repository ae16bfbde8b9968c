"""Tests for soie.analysis.normalise with small hand-computed tables."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from soie._errors import InputError
from soie.analysis.normalise import human_cost, minmax_normalise


@pytest.fixture
def table() -> pd.DataFrame:
    return pd.DataFrame(
        {
            "participant": ["p1", "p1", "p1", "p2", "p2", "p2"],
            "condition": ["SN", "NS", "NN", "SN", "NS", "NN"],
            "error_deg": [2.0, 4.0, 3.0, 10.0, 20.0, 30.0],
            "effort_Nm": [1.0, 1.5, 2.0, 0.2, 0.6, 0.4],
        },
        index=[10, 11, 12, 20, 21, 22],
    )


def test_minmax_per_participant(table: pd.DataFrame) -> None:
    e_n = minmax_normalise(table, "error_deg")
    # p1: (2, 4, 3) -> min 2, max 4 -> (0, 1, 0.5); p2: (10, 20, 30) -> (0, 0.5, 1).
    pd.testing.assert_series_equal(
        e_n,
        pd.Series([0.0, 1.0, 0.5, 0.0, 0.5, 1.0], index=table.index, name="error_deg_n"),
    )
    t_n = minmax_normalise(table, "effort_Nm", by="participant")
    # p1: (1, 1.5, 2) -> (0, 0.5, 1); p2: (0.2, 0.6, 0.4) -> (0, 1, 0.5), to rounding.
    np.testing.assert_allclose(t_n, [0.0, 0.5, 1.0, 0.0, 1.0, 0.5], atol=1e-15)


def test_minmax_keeps_row_order_and_index(table: pd.DataFrame) -> None:
    shuffled = table.iloc[[4, 0, 5, 2, 1, 3]]
    got = minmax_normalise(shuffled, "error_deg")
    expected = minmax_normalise(table, "error_deg").loc[shuffled.index]
    pd.testing.assert_series_equal(got, expected)


def test_minmax_several_keys() -> None:
    df = pd.DataFrame(
        {
            "participant": ["p1"] * 4,
            "controller": ["SOIE", "SOIE", "HIC", "HIC"],
            "error_deg": [1.0, 3.0, 5.0, 6.0],
        }
    )
    got = minmax_normalise(df, "error_deg", by=("participant", "controller"))
    # (p1, SOIE): (1, 3) -> (0, 1); (p1, HIC): (5, 6) -> (0, 1). By participant alone the
    # range would be 1..6: (0, 0.4, 0.8, 1).
    np.testing.assert_array_equal(got.to_numpy(), [0.0, 1.0, 0.0, 1.0])
    np.testing.assert_allclose(minmax_normalise(df, "error_deg"), [0.0, 0.4, 0.8, 1.0])
    one_row = df.iloc[:3]  # (p1, HIC) now has a single row: max == min
    with pytest.raises(
        InputError, match=r"max == min for \{'participant': 'p1', 'controller': 'HIC'\}"
    ):
        minmax_normalise(one_row, "error_deg", by=["participant", "controller"])


def test_minmax_constant_group_raises_by_default(table: pd.DataFrame) -> None:
    df = table.copy()
    df.loc[df["participant"] == "p2", "error_deg"] = 5.0
    with pytest.raises(InputError, match=r"max == min for \{'participant': 'p2'\}"):
        minmax_normalise(df, "error_deg")


def test_minmax_constant_group_zero(table: pd.DataFrame) -> None:
    df = table.copy()
    df.loc[df["participant"] == "p2", "error_deg"] = 5.0
    got = minmax_normalise(df, "error_deg", on_constant="zero")
    np.testing.assert_array_equal(got.to_numpy(), [0.0, 1.0, 0.5, 0.0, 0.0, 0.0])


def test_minmax_nan_stays_nan(table: pd.DataFrame) -> None:
    df = table.copy()
    df.loc[12, "error_deg"] = np.nan
    got = minmax_normalise(df, "error_deg")
    # p1 now (2, 4, NaN): min 2, max 4 from the finite rows.
    np.testing.assert_array_equal(got.to_numpy(), [0.0, 1.0, np.nan, 0.0, 0.5, 1.0])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(value="rmse"), r"columns \['rmse'\] are not in the table"),
        (dict(value="error_deg", by="subject"), r"columns \['subject'\] are not in the table"),
        (dict(value="condition"), r"must be numeric"),
        (dict(value="error_deg", by=()), r"at least one grouping column"),
        (dict(value="error_deg", on_constant="nan"), r"on_constant must be"),
    ],
)
def test_minmax_bad_input(table: pd.DataFrame, kwargs, match) -> None:
    with pytest.raises(InputError, match=match):
        minmax_normalise(table, **kwargs)


def test_human_cost_hand_values(table: pd.DataFrame) -> None:
    e_n = minmax_normalise(table, "error_deg")
    t_n = minmax_normalise(table, "effort_Nm")
    j = human_cost(e_n, t_n)
    # 0.7 e_n + 0.3 tau_n, row by row:
    # p1: (0, 0) -> 0; (1, .5) -> .85; (.5, 1) -> .65; p2: (0, 0) -> 0; (.5, 1) -> .65;
    # (1, .5) -> .85.
    assert isinstance(j, pd.Series) and j.name == "J_h"
    np.testing.assert_allclose(j, [0.0, 0.85, 0.65, 0.0, 0.65, 0.85], atol=1e-15)
    pd.testing.assert_index_equal(j.index, table.index)


def test_human_cost_arrays_and_weights() -> None:
    assert human_cost(1.0, 0.0) == pytest.approx(0.70)
    assert human_cost(0.0, 1.0) == pytest.approx(0.30)
    np.testing.assert_allclose(
        human_cost(np.array([0.2, 1.0]), np.array([0.5, 0.0]), w_error=0.5, w_effort=0.5),
        [0.35, 0.5],
    )


@pytest.mark.parametrize("bad", [-0.1, np.nan, np.inf])
def test_human_cost_bad_weight(bad: float) -> None:
    with pytest.raises(InputError, match=r"w_error must be a finite weight >= 0"):
        human_cost(0.5, 0.5, w_error=bad)
