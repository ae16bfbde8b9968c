"""The impedance map as data: lookup, save and load."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import scipy.interpolate

from soie import ImpedanceMap, InputError, impedance_map
from soie.impedance_map import parse_range


@pytest.fixture(scope="module")
def small_map() -> ImpedanceMap:
    return impedance_map(np.array([0.0, 2.0, 7.0]), np.array([0.0, 1.0, 3.0, 7.0]))


def test_lookup_is_bilinear_and_clipped(small_map: ImpedanceMap) -> None:
    m = small_map
    ref = scipy.interpolate.RegularGridInterpolator((m.own_bias_deg, m.partner_bias_deg), m.lambda_)
    pts = np.array([[0.5, 0.5], [2.0, 3.0], [6.9, 0.1], [1.0, 5.0]])
    np.testing.assert_allclose(m.lookup(pts[:, 0], pts[:, 1]), ref(pts), rtol=1e-13)
    # Outside the grid the nearest edge holds (no extrapolation).
    assert m.lookup(-3.0, 20.0) == pytest.approx(m.lambda_[0, -1])
    assert m.lookup(2.0, 1.0) == pytest.approx(m.lambda_[1, 1])
    with pytest.raises(InputError, match="finite"):
        m.lookup(np.nan, 1.0)


def test_save_and_load_round_trip(small_map: ImpedanceMap, tmp_path) -> None:
    paths = small_map.save(tmp_path)
    assert {p.name for p in paths.values()} == {
        "impedance_map.csv",
        "impedance_map.parquet",
        "impedance_map.json",
        "impedance_map.png",
    }
    for src in (tmp_path, tmp_path / "impedance_map.csv", tmp_path / "impedance_map.parquet"):
        back = ImpedanceMap.load(src)
        np.testing.assert_allclose(back.lambda_, small_map.lambda_, rtol=1e-15)
        np.testing.assert_array_equal(back.own_bias_deg, small_map.own_bias_deg)
    df = pd.read_csv(tmp_path / "impedance_map.csv")
    assert list(df.columns[:3]) == ["own_bias_deg", "partner_bias_deg", "lambda"]
    assert len(df) == 12
    # No temp files are left behind.
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_corrupt_or_partial_map_files_are_rejected(tmp_path) -> None:
    bad = tmp_path / "impedance_map.parquet"
    bad.write_bytes(b"not parquet")
    with pytest.raises(InputError, match="cannot read impedance map"):
        ImpedanceMap.load(bad)
    csv = tmp_path / "m.csv"
    pd.DataFrame(
        {"own_bias_deg": [0, 0, 1], "partner_bias_deg": [0, 1, 0], "lambda": [1, 2, 3]}
    ).to_csv(csv, index=False)
    with pytest.raises(InputError, match="not a full grid"):
        ImpedanceMap.load(csv)
    with pytest.raises(InputError, match="no impedance map"):
        ImpedanceMap.load(tmp_path / "missing")


@pytest.mark.parametrize(
    ("text", "expected"),
    [("0:7:8", np.arange(8.0)), ("2.5", np.array([2.5])), ("0:1:1", np.array([0.0]))],
)
def test_parse_range(text: str, expected: np.ndarray) -> None:
    np.testing.assert_allclose(parse_range(text), expected)


@pytest.mark.parametrize("text", ["0:7", "a:b:c", "0:7:-1", "0:7:2.5", "7:0:8", "nan:1:3", ""])
def test_parse_range_rejects_malformed(text: str) -> None:
    with pytest.raises(InputError):
        parse_range(text, "--own-bias")
