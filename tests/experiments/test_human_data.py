"""Tests for soie.experiments.human_data: the conditions and reading and checking data tables."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from soie._errors import InputError
from soie.data import read_dataset
from soie.experiments.human_data import (
    CONDITIONS,
    check_conditions,
    condition_biases,
    is_synthetic,
    noise_pattern,
    read_human_data,
    validate_human_data,
)


@pytest.fixture(scope="module")
def shipped() -> pd.DataFrame:
    return read_dataset("synthetic_human_human")


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "data.csv"
    p.write_text(text)
    return p


def test_bad_data_gives_clear_errors(tmp_path: Path, shipped: pd.DataFrame) -> None:
    with pytest.raises(InputError, match="lacks column"):
        validate_human_data(shipped.drop(columns=["error_sd_deg"]))
    bad = shipped.copy()
    bad.loc[0, "condition"] = "XY"
    with pytest.raises(InputError, match=r"unknown condition.*'XY'"):
        validate_human_data(bad)
    dup = pd.concat([shipped, shipped.iloc[:1]])
    with pytest.raises(InputError, match="more than once"):
        validate_human_data(dup)
    neg = shipped.copy()
    neg.loc[1, "error_mean_deg"] = -1.0
    with pytest.raises(InputError, match="negative"):
        validate_human_data(neg)
    with pytest.raises(InputError, match="one condition"):
        validate_human_data(shipped.iloc[:1])
    with pytest.raises(InputError, match="not a finite number"):
        read_human_data(
            _write(
                tmp_path,
                "condition,cocontraction_mean_Nm,cocontraction_sd_Nm,"
                "error_mean_deg,error_sd_deg\nSN,abc,1,1,1\nSS,1,1,1,1\n",
            )
        )
    with pytest.raises(InputError, match="not a readable CSV"):
        read_human_data(_write(tmp_path, 'a,b\n"unterminated\n1,2,3,4\n'))
    with pytest.raises(InputError, match="does not exist"):
        read_human_data(tmp_path / "missing.csv")


def test_lower_case_conditions_are_accepted(shipped: pd.DataFrame) -> None:
    low = shipped.assign(condition=shipped["condition"].str.lower())
    assert list(validate_human_data(low)["condition"]) == list(CONDITIONS)


def test_condition_biases_and_checks() -> None:
    assert condition_biases("sn", 1.0, 2.0) == (1.0, 2.0)
    assert condition_biases("NS", 1.0, 2.0) == (2.0, 1.0)
    with pytest.raises(InputError, match="unknown condition"):
        condition_biases("XX", 1.0, 2.0)
    assert check_conditions(["nn", "SS"]) == ("NN", "SS")
    with pytest.raises(InputError, match="only once"):
        check_conditions(["SS", "ss"])


def test_noise_pattern_of_a_data_table(shipped: pd.DataFrame) -> None:
    pat = noise_pattern(validate_human_data(shipped), "cocontraction_mean_Nm")
    assert pat["falls_with_own_noise"] and pat["rises_with_partner_noise"]
    with pytest.raises(InputError, match="all four conditions"):
        noise_pattern(shipped.iloc[:3], "cocontraction_mean_Nm")
    assert is_synthetic(shipped) and not is_synthetic(shipped.drop(columns=["source"]))
