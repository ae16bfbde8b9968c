"""The claims run's vocabulary: its experiments, robustness variants and modelling choices.

Plain constants, with no numerical import, so that the command line can list them in its
help without loading the experiments (:mod:`soie.report.claims` re-exports them).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

__all__ = [
    "CHOICES",
    "INDEPENDENT_PARTS",
    "PARTS",
    "UNMODELLED",
    "VARIANTS",
    "VARIANT_PARTS",
    "Choice",
]

#: The experiments measured, in the order of the paper (the first part of a claim's key).
PARTS: tuple[str, ...] = ("map", "robot_robot", "human_human", "human_human_dyad", "human_robot")
#: The robustness variants: one modelling choice changed from its default, in words.
VARIANTS: dict[str, str] = {
    "no_hand": "robot-robot without the relaxed hand in handle 2",
    "motor_half": "motor noise at half its default (robot-robot plant and the map's model)",
    "motor_double": "motor noise at double its default (robot-robot plant and the map's model)",
    "markov": "the sensing humans read tau/k as a Gauss-Markov disturbance (not white)",
}
#: The experiments each variant applies to.
VARIANT_PARTS: dict[str, frozenset[str]] = {
    "no_hand": frozenset({"robot_robot"}),
    "motor_half": frozenset({"robot_robot", "map"}),
    "motor_double": frozenset({"robot_robot", "map"}),
    "markov": frozenset({"human_robot", "human_human_dyad"}),
}
#: (reading, experiment) pairs a reading does not model: the human-human closed form is a
#: one-agent model (paper and plant readings); the two-agent readings have none.
UNMODELLED: frozenset[tuple[str, str]] = frozenset(
    {("dyad", "human_human"), ("sampled", "human_human")}
)
#: Experiments that do not depend on the robot's reading: judged once (reading "any").
INDEPENDENT_PARTS: frozenset[str] = frozenset({"human_human_dyad"})


@dataclass(frozen=True)
class Choice:
    """The modelling choices of a case: relaxed hand, motor-noise factor, haptic model.

    Attributes
    ----------
    hand : bool
        The relaxed hand in robot-robot's handle 2.
    motor : float
        The motor noise as a multiple of :data:`soie.readings.DEFAULT_MOTOR_STD_NM`
        (a dimensionless factor).
    haptic : {"white", "markov"}
        How the sensing humans model what they feel.
    """

    hand: bool = True
    motor: float = 1.0
    haptic: Literal["white", "markov"] = "white"


#: The choices of the default case (``""``) and of each variant.
CHOICES: dict[str, Choice] = {
    "": Choice(),
    "no_hand": Choice(hand=False),
    "motor_half": Choice(motor=0.5),
    "motor_double": Choice(motor=2.0),
    "markov": Choice(haptic="markov"),
}
