"""Smoke tests of soie.figures.fig2_robot_robot: Fig. 2 drawn from a robot-robot result."""

from __future__ import annotations

from pathlib import Path

import pytest

from soie.experiments.robot_robot import RobotRobotResult, run_robot_robot
from soie.figures.fig2_robot_robot import (
    decoded_figure,
    effort_figure,
    error_difference_figure,
    figures,
    prediction_figure,
)

STEMS = [
    "fig2a_impedance_map",
    "fig2b_effort",
    "fig2c_decoded_target",
    "fig2d_error_difference",
    "fig2e_prediction",
]


@pytest.fixture(scope="module")
def result() -> RobotRobotResult:
    return run_robot_robot(seed=0, biases_deg=[0.0, 7.0])


def test_figures_are_the_five_panels_and_save_writes_them(
    result: RobotRobotResult, tmp_path: Path
) -> None:
    figs = figures(result)
    assert list(figs) == STEMS
    assert all(fig.axes for fig in figs.values())
    paths = result.save(tmp_path, figures=figs)
    for stem in STEMS:
        assert paths[stem] == tmp_path / f"{stem}.png"
        assert paths[stem].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert paths[stem].stat().st_size > 1000
    assert list(paths)[-1] == "summary"


def test_panels_draw_from_the_tables_alone(result: RobotRobotResult) -> None:
    t = result.trials
    # C: the target and one line per controller in the top axes.
    fig = decoded_figure(t, result.timeseries, (0.0, 7.0))
    assert len(fig.axes[0].lines) == 1 + 3
    # D: one fitted line per other controller, and the zero line.
    assert len(error_difference_figure(t, result.summary).axes[0].lines) == 2 + 1
    # A SOIE-only table: no differences to draw, still a figure.
    soie_only = t[t["controller"] == "soie"]
    assert effort_figure(soie_only).axes
    assert prediction_figure(soie_only).axes
