"""The simulated participant: the protocol's participant answered by a simulated wrist.

:func:`soie.experiments.protocol.run_session` drives a participant through calibration,
start gating and trials; :class:`SimulatedParticipant` answers with a simulated wrist
(:class:`soie.sim.population.SimulatedHuman`) and runs its trials through
:func:`soie.experiments.human_robot_sim.simulate_trials`. A device session drives a real
participant through the same protocol.
"""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd

from soie._errors import InputError
from soie.analysis.emg import CalibrationProtocol
from soie.experiments.human_robot_sim import HumanRobotSettings, simulate_trials
from soie.experiments.protocol import CalibrationResult, TrialSpec
from soie.sim.emg import calibration_recording, fit_muscle_calibration
from soie.sim.population import SimulatedHuman

__all__ = ["SimulatedParticipant"]


class SimulatedParticipant:
    """A simulated participant behind the :class:`~soie.experiments.protocol.Participant` protocol.

    Calibration, start gating and trials are simulated (simulated time); the score shown
    after a trial is recorded in ``scores`` (the learning it drives is the participant's
    learning curve).

    Parameters
    ----------
    human : SimulatedHuman
    settings : HumanRobotSettings, optional
    countdown_failure : float
        Probability, in [0, 1), that the cursor leaves the centre during a countdown. 0.02.
    """

    batch_trials = True

    def __init__(
        self,
        human: SimulatedHuman,
        settings: HumanRobotSettings | None = None,
        *,
        countdown_failure: float = 0.02,
    ) -> None:
        if not 0.0 <= countdown_failure < 1.0:
            raise InputError(f"countdown_failure must be in [0, 1), got {countdown_failure!r}")
        self.human = human
        self.settings = HumanRobotSettings() if settings is None else settings
        self.countdown_failure = float(countdown_failure)
        self._gate = human.rng(1)
        self.calibration: CalibrationResult | None = None
        self.scores: list[tuple[int, float]] = []

    def calibrate(self, protocol: CalibrationProtocol) -> CalibrationResult:
        """Simulate the calibration holds and fit each muscle's ``tau = a u + b``.

        Parameters
        ----------
        protocol : CalibrationProtocol
            The holds.
        """
        rec = calibration_recording(
            self.human, self.human.rng(0), protocol=protocol, fs_hz=self.settings.emg_fs_hz
        )
        flexor, extensor = fit_muscle_calibration(rec)
        self.calibration = CalibrationResult(flexor, extensor, protocol.duration_s, rec)
        return self.calibration

    def time_to_centre(self) -> float:
        """Simulated seconds to bring the cursor to the centre (sometimes a break)."""
        return self.human.time_to_centre_s(self._gate)

    def hold_centre(self, seconds: float) -> bool:
        """Whether the cursor stayed at the centre during the countdown.

        Parameters
        ----------
        seconds : float
            Countdown length, s (simulated time).
        """
        return bool(self._gate.random() >= self.countdown_failure)

    def run_trials(self, trials: Sequence[TrialSpec]) -> pd.DataFrame:
        """Simulate the trials (one batch); one row per trial.

        Parameters
        ----------
        trials : sequence of TrialSpec
            This participant's trials.
        """
        if self.calibration is None:
            raise InputError("calibrate the participant before running trials")
        batch = simulate_trials(
            {self.human.participant: self.human},
            trials,
            {self.human.participant: self.calibration},
            settings=self.settings,
        )
        return batch.trials

    def show_score(self, trial: TrialSpec, error_deg: float) -> None:
        """Record the score shown after a trial.

        Parameters
        ----------
        trial : TrialSpec
            The trial.
        error_deg : float
            Its tracking error, deg.
        """
        self.scores.append((trial.index, float(error_deg)))
