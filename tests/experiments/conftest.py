"""A short human-robot protocol shared by the tests of the human-robot modules."""

from __future__ import annotations

import dataclasses

import pytest

from soie.experiments.human_robot import HumanRobotResult, run_human_robot
from soie.experiments.human_robot_sim import HumanRobotSettings
from soie.experiments.protocol import ProtocolSpec
from soie.sim.target import HUMAN_ROBOT_TARGET

#: 2 s trials, 2 solo + 8 x 3 interaction trials: the protocol's code paths in a second.
SHORT = HumanRobotSettings(target=dataclasses.replace(HUMAN_ROBOT_TARGET, duration_s=2.0))
SHORT_PROTOCOL = ProtocolSpec(n_solo=2, trials_per_block=3, trial_s=2.0)


@pytest.fixture(scope="session")
def short() -> tuple[HumanRobotSettings, ProtocolSpec]:
    """The short set-up and protocol."""
    return SHORT, SHORT_PROTOCOL


@pytest.fixture(scope="session")
def short_cohort() -> HumanRobotResult:
    """Three simulated participants, seed 5, through the short protocol."""
    return run_human_robot(participants=3, seed=5, settings=SHORT, protocol=SHORT_PROTOCOL)
