"""The units, SEs, floors and flags of one part of ``soie reproduce``.

``soie claims`` measures every experiment itself (:mod:`soie.report.claims`); a part of the
report has only its own run and summary, and :func:`part_measures` gives it the same values
(:mod:`soie.report.claims_measures`, :mod:`soie.report.claims_human_robot`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from soie.report.claims_human_robot import human_robot_values
from soie.report.claims_measures import (
    fit_spread,
    human_human_values,
    map_values,
    robot_robot_values,
)

__all__ = ["part_measures"]


def part_measures(
    part: str,
    reading: str,
    summary: Mapping[str, Any],
    result: Any = None,
    *,
    quick: bool = False,
) -> dict[str, Any]:
    """The units, SEs, floors and flags of one part's run, beside its summary's numbers.

    What :func:`soie.report.claims.part_verdicts` needs to resolve a claim (``soie
    reproduce`` passes it): the map's and the closed form's moves under Table I's fitted
    inputs (recomputed from the reading), the robot-robot and human-robot units (from
    their run's ``result``).

    Parameters
    ----------
    part : str
        One of :data:`soie.report.claims_choices.PARTS`.
    reading : str
        The reading of the run.
    summary : mapping
        The part's summary.
    result : optional
        The run (a ``RobotRobotResult`` or ``HumanRobotResult``), where the part has one.
    quick : bool
        The quick swarm for the fitted inputs' spread.

    Returns
    -------
    dict
        Measured values (keys of :mod:`soie.criteria`); empty where none can be had.
    """
    from soie.readings import DEFAULT_MOTOR_STD_NM, TWO_AGENT_READINGS

    if part == "map":
        motor = summary.get("motor_std_Nm", DEFAULT_MOTOR_STD_NM)
        motor = DEFAULT_MOTOR_STD_NM if motor is None or not np.isfinite(motor) else motor
        _, vals = map_values(reading, float(motor), fit_spread(0, quick))
        return {k: v for k, v in vals.items() if ":" in k}
    if part == "human_human" and reading not in TWO_AGENT_READINGS:  # one-agent closed form
        vals = human_human_values(reading, summary, fit_spread(0, quick))
        return {k: v for k, v in vals.items() if ":" in k}
    if part == "robot_robot" and result is not None:
        return robot_robot_values(result)
    if part == "human_robot" and result is not None:
        return human_robot_values(result, reading, fit_spread(0, quick))
    return {}
