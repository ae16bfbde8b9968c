"""The README's picture is recomputed by the code of today and matches what is committed."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from soie._io import write_figure
from soie.figures.overview import overview_data, overview_figure

DOCS_IMG = Path(__file__).resolve().parents[2] / "docs" / "img"


def test_the_committed_picture_shows_what_the_code_computes(tmp_path: Path) -> None:
    data = overview_data()
    committed = json.loads((DOCS_IMG / "readme_overview.json").read_text())
    assert committed.keys() == data.keys()
    # Deterministic optimisations of the same code: any difference past rounding is a change
    # in the model, and the picture must be regenerated (SOIE_DOCS_SCREENSHOTS=docs/img).
    np.testing.assert_allclose(
        committed["map_stiffness_Nm_per_rad"], data["map_stiffness_Nm_per_rad"], rtol=1e-9
    )
    assert committed["paper_stiffness_Nm_per_rad"] == data["paper_stiffness_Nm_per_rad"]
    for reading, values in data["soie_stiffness_Nm_per_rad"].items():
        for c, v in values.items():
            assert committed["soie_stiffness_Nm_per_rad"][reading][c] == pytest.approx(
                v, rel=1e-9, abs=1e-9
            )
    out = Path(os.environ.get("SOIE_DOCS_SCREENSHOTS", tmp_path))
    png = write_figure(overview_figure(data), out / "readme_overview.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (DOCS_IMG / "readme_overview.png").stat().st_size > 20_000


def test_the_printed_values_are_the_papers() -> None:
    # Fig. 4A as printed (Results, "Human-robot interaction"): SN 40.93, SS 29.12, NS 8.74,
    # NN 11.20 Nm/rad.
    assert overview_data()["paper_stiffness_Nm_per_rad"] == {
        "SN": 40.93,
        "SS": 29.12,
        "NS": 8.74,
        "NN": 11.20,
    }
