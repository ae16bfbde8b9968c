"""The experiments of one run, each computed once: what ``soie reproduce`` shares.

``soie reproduce`` runs the map and the three experiments under one reading, then its
``claims`` part (:func:`soie.report.claims.run_claims`) runs every experiment under every
reading and robustness variant. A :class:`ResultStore` holds each experiment's result
under the key of what it depends on (the experiment, the reading, the modelling choices it
reads, and the store's ``seed`` and ``quick``), so that a result the parts computed is the
one the claims part judges, not a second run of the same seeded computation.

The store is in memory and lives for one run. Every experiment is a deterministic function
of its key (its random streams are seeded by ``seed``), so a shared result is the result a
fresh run would give; ``soie reproduce --no-cache`` gives each part a store of its own
(today's separate runs) to check that.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Hashable
from typing import TYPE_CHECKING, Any, Literal

if TYPE_CHECKING:
    from soie.experiments.human_human import HumanHumanResult
    from soie.experiments.human_human_dyad import HumanHumanDyad
    from soie.experiments.human_robot import HumanRobotResult
    from soie.experiments.robot_robot import RobotRobotResult

__all__ = ["ResultStore"]


class ResultStore:
    """Each experiment of one run computed once, by what it depends on.

    Parameters
    ----------
    seed : int
        Seed of every experiment's random streams.
    quick : bool
        The smaller designs (``--quick``) of every experiment.

    Attributes
    ----------
    seed : int
    quick : bool
    seconds : dict of str to float
        Wall time of each computed step by its label, s.
    hits : int
        How many times a stored result was returned instead of computed.
    """

    def __init__(self, seed: int = 0, quick: bool = False) -> None:
        if isinstance(seed, bool) or int(seed) != seed or seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
        self.seed, self.quick = int(seed), bool(quick)
        self.seconds: dict[str, float] = {}
        self.hits = 0
        self._memo: dict[tuple[Hashable, ...], Any] = {}

    def __contains__(self, key: tuple[Hashable, ...]) -> bool:
        return key in self._memo

    def get(self, key: tuple[Hashable, ...]) -> Any:
        """The value stored under ``key``.

        Parameters
        ----------
        key : tuple
            As given to :meth:`once` or :meth:`put`.

        Returns
        -------
        object
            The stored value (KeyError if none).
        """
        return self._memo[key]

    def put(self, key: tuple[Hashable, ...], value: Any) -> None:
        """Store ``value`` under ``key``, computed elsewhere (another process of the run).

        Parameters
        ----------
        key : tuple
            What the value depends on besides the store's ``seed`` and ``quick``.
        value : object
            The value.

        Raises
        ------
        KeyError
            When ``key`` holds a value already: a stored value is never replaced.
        """
        if key in self._memo:
            raise KeyError(f"the store holds {key!r} already")
        self._memo[key] = value

    def once(self, key: tuple[Hashable, ...], label: str, fn: Callable[[], Any]) -> Any:
        """``fn()`` the first time ``key`` is asked for; the stored value after that.

        Parameters
        ----------
        key : tuple
            What the value depends on besides the store's ``seed`` and ``quick``.
        label : str
            The step's name in ``seconds``.
        fn : callable
            Computes the value.

        Returns
        -------
        object
            The value (the same object every time: callers must not modify it).
        """
        if key in self._memo:
            self.hits += 1
            return self._memo[key]
        t0 = time.perf_counter()
        value = fn()
        self._memo[key] = value
        self.seconds[label] = time.perf_counter() - t0
        return value

    def robot_robot(
        self, reading: str, *, hand: bool = True, motor_std_Nm: float | None = None
    ) -> RobotRobotResult:
        """:func:`~soie.experiments.robot_robot.run_robot_robot` under ``reading``.

        Parameters
        ----------
        reading : str
            The model reading of the SOIE map.
        hand : bool
            The relaxed hand in handle 2.
        motor_std_Nm : float, optional
            The motor noise of the plant and of the map's model, Nm; default
            :data:`soie.readings.DEFAULT_MOTOR_STD_NM`. The run makes its SOIE map (Table I
            with this motor noise, under ``reading``).

        Returns
        -------
        RobotRobotResult
        """
        from soie.experiments.robot_robot import run_robot_robot
        from soie.readings import DEFAULT_MOTOR_STD_NM

        std = DEFAULT_MOTOR_STD_NM if motor_std_Nm is None else float(motor_std_Nm)

        def run() -> RobotRobotResult:
            return run_robot_robot(
                seed=self.seed,
                quick=self.quick,
                reading=reading,
                hand=hand,
                motor_std_Nm=std,
            )

        label = f"run robot_robot {reading} {'hand' if hand else 'no hand'} motor {std:g} Nm"
        return self.once(("robot_robot", reading, hand, std), label, run)

    def human_human(self, reading: str) -> HumanHumanResult:
        """:func:`~soie.experiments.human_human.run_human_human` under ``reading``, without
        its time-domain pairs (:meth:`dyad` runs those).

        Parameters
        ----------
        reading : str
            The one-agent reading of the prediction.

        Returns
        -------
        HumanHumanResult
            With ``dyad`` None.
        """
        from soie.experiments.human_human import run_human_human

        def run() -> HumanHumanResult:
            return run_human_human(seed=self.seed, quick=self.quick, reading=reading, dyad=False)

        return self.once(("human_human", reading), f"run human_human {reading}", run)

    def dyad(self, haptic: Literal["white", "markov"] = "white") -> HumanHumanDyad:
        """The time-domain pairs of sensing humans
        (:func:`~soie.experiments.human_human_dyad.simulate_human_human`) at
        :func:`~soie.experiments.human_human_dyad.dyad_settings` of ``quick``.

        Parameters
        ----------
        haptic : {"white", "markov"}
            How the humans model what they feel.

        Returns
        -------
        HumanHumanDyad
        """
        import dataclasses

        from soie.experiments.human_human_dyad import dyad_settings, simulate_human_human

        def run() -> HumanHumanDyad:
            settings = dataclasses.replace(dyad_settings(self.quick), haptic=haptic)
            return simulate_human_human(seed=self.seed, settings=settings)

        return self.once(("dyad", haptic), f"run human_human_dyad {haptic}", run)

    def human_human_with_dyad(self, reading: str) -> HumanHumanResult:
        """:meth:`human_human` with :meth:`dyad` ``("white")`` as its ``dyad``: what
        ``run_human_human(seed=seed, quick=quick, reading=reading)`` returns.

        Parameters
        ----------
        reading : str
            The one-agent reading of the prediction.

        Returns
        -------
        HumanHumanResult
        """
        import dataclasses

        return dataclasses.replace(self.human_human(reading), dyad=self.dyad("white"))

    def human_robot(
        self, reading: str, haptic: Literal["white", "markov"] = "white"
    ) -> HumanRobotResult:
        """:func:`~soie.experiments.human_robot.run_human_robot` with simulated participants,
        the robot's impedance chosen under ``reading``.

        Parameters
        ----------
        reading : str
            The robot's model reading.
        haptic : {"white", "markov"}
            How the simulated humans model what they feel.

        Returns
        -------
        HumanRobotResult
        """
        from soie.experiments.human_robot import run_human_robot
        from soie.experiments.human_robot_sim import HumanRobotSettings

        def run() -> HumanRobotResult:
            settings = HumanRobotSettings(reading=reading, haptic=haptic)
            return run_human_robot(seed=self.seed, quick=self.quick, settings=settings)

        key = ("human_robot", reading, haptic)
        return self.once(key, f"run human_robot {reading} {haptic}", run)
