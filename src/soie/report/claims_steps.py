"""The claims' measurement as steps: what each case runs, each step once, on local processes.

A case ``(reading, variant)`` of :func:`soie.report.claims.measure` is a short list of
**steps**, each a tuple that names an experiment and what it depends on:

- ``("map", reading, motor)``: the map's effect sizes at ``motor`` times the default motor
  noise;
- ``("robot_robot", reading, hand, motor)``;
- ``("human_human", reading)``;
- ``("human_robot", reading, haptic)``;
- ``("dyad", haptic)``: the time-domain human-human pairs, once per run (they do not read
  the robot's reading).

A step's measured values are a deterministic function of the step, the store's ``seed`` and
``quick``, and the fit spread (:func:`~soie.report.claims_measures.fit_spread`): every
random stream is seeded from ``seed`` and nothing reads global state. So a step computed in
another process gives the same bits as in this one, and :class:`Prefetch` runs the steps of
a run on local processes (``concurrent.futures``; forked on Linux, else spawned) while the
caller does other work: ``soie reproduce`` starts the claims' steps before its parts and
collects them when its claims part begins. ``tests/report/test_claims_steps.py`` checks the
bits against one process.
"""

from __future__ import annotations

import collections
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from typing import TYPE_CHECKING, Any, Literal

from soie.report.claims_choices import (
    CHOICES,
    INDEPENDENT_PARTS,
    PARTS,
    UNMODELLED,
    VARIANT_PARTS,
)
from soie.report.claims_human_robot import human_robot_values
from soie.report.claims_measures import (
    dyad_part,
    fit_spread,
    flatten,
    human_human_values,
    map_values,
    robot_robot_values,
)
from soie.report.store import ResultStore

if TYPE_CHECKING:
    from concurrent.futures import Future, ProcessPoolExecutor

__all__ = [
    "Measurer",
    "Prefetch",
    "case_steps",
    "plan",
    "start",
    "step_label",
]

#: One step: ``(kind, *what it depends on)`` (see the module's text).
Step = tuple[Any, ...]


def case_steps(reading: str, variant: str) -> list[Step]:
    """The steps of the case ``(reading, variant)``, in the order their values are merged.

    Parameters
    ----------
    reading : str
        A model reading.
    variant : str
        ``""`` (every part at its default) or a key of :data:`~soie.report.claims_choices.VARIANTS`.

    Returns
    -------
    list of Step
    """
    c = CHOICES[variant]
    parts = VARIANT_PARTS.get(variant, frozenset(PARTS))
    steps: list[Step] = []
    if "map" in parts:
        steps.append(("map", reading, c.motor))
    if "robot_robot" in parts:
        steps.append(("robot_robot", reading, c.hand, c.motor))
    if "human_human" in parts and (reading, "human_human") not in UNMODELLED:
        steps.append(("human_human", reading))
    if "human_robot" in parts:
        steps.append(("human_robot", reading, c.haptic))
    return steps


def plan(
    reading_names: Sequence[str], variants: Sequence[str], independent: str
) -> list[tuple[tuple[str, str], list[Step]]]:
    """Every case of a claims run and its steps, in the order
    :func:`soie.report.claims.measure` fills them.

    Parameters
    ----------
    reading_names : sequence of str
        Model readings.
    variants : sequence of str
        Robustness variants (keys of :data:`~soie.report.claims_choices.VARIANTS`).
    independent : str
        The reading name of the reading-independent cases (:data:`soie.claims.INDEPENDENT`).

    Returns
    -------
    list of ((reading, variant), list of Step)
        A variant's case only where it changes a reading-dependent part.
    """
    out: list[tuple[tuple[str, str], list[Step]]] = []
    for reading in reading_names:
        out.append(((reading, ""), case_steps(reading, "")))
        for v in variants:
            if VARIANT_PARTS[v] - INDEPENDENT_PARTS:
                out.append(((reading, v), case_steps(reading, v)))
    out.append(((independent, ""), [("dyad", "white")]))
    for v in variants:
        if "human_human_dyad" in VARIANT_PARTS[v]:
            out.append(((independent, v), [("dyad", CHOICES[v].haptic)]))
    return out


def step_label(step: Step) -> str:
    """The step's name in the progress lines and the run's ``seconds``.

    Parameters
    ----------
    step : Step
        The step.

    Returns
    -------
    str
        For example ``"map dyad motor x0.5"``.
    """
    kind, *args = step
    if kind == "map":
        return f"map {args[0]} motor x{args[1]:g}"
    if kind == "robot_robot":
        return f"robot_robot {args[0]} {'hand' if args[1] else 'no hand'} motor x{args[2]:g}"
    if kind == "dyad":
        return f"human_human_dyad {args[0]}"
    if kind == "spread":
        return "fit spread"
    return " ".join(str(a) for a in step)


class Measurer:
    """One measurement: every step computed once, and every experiment taken from (or put
    into) the run's :class:`~soie.report.store.ResultStore`.

    Parameters
    ----------
    store : ResultStore
        The run's experiments and steps.
    say : callable
        Called with a step's label before it is computed here.
    """

    def __init__(self, store: ResultStore, say: Callable[[str], None]) -> None:
        self.store, self.say = store, say
        self.seed, self.quick = store.seed, store.quick
        #: Wall time of each step computed by this run (here or by a collected prefetch), s.
        self.seconds: dict[str, float] = {}

    @staticmethod
    def key(step: Step) -> tuple[Any, ...]:
        """The store's key of a step's values.

        Parameters
        ----------
        step : Step
            The step.

        Returns
        -------
        tuple
            ``("claims values", *step)``.
        """
        return ("claims values", *step)

    def once(self, step: Step, fn: Callable[[], Any]) -> Any:
        """``fn()`` stored under the step's key, timed and announced when computed here.

        Parameters
        ----------
        step : Step
            The step (or ``("spread",)``).
        fn : callable
            Computes its value.

        Returns
        -------
        object
            The stored value.
        """
        key, label = self.key(step), step_label(step)
        if key in self.store:
            return self.store.once(key, label, fn)
        self.say(label)
        t0 = time.perf_counter()
        value = self.store.once(key, label, fn)
        self.seconds[label] = time.perf_counter() - t0
        return value

    def spread(self) -> dict[str, float]:
        """The fit spread of Table I's fitted inputs (computed once per store)."""
        return dict(self.once(("spread",), lambda: fit_spread(self.seed, self.quick)))

    def values(self, step: Step) -> dict[str, Any]:
        """A step's measured values (computed once; a fresh dict).

        Parameters
        ----------
        step : Step
            One of the module's kinds.

        Returns
        -------
        dict
            The flat measured values of :mod:`soie.report.claims_measures`.
        """
        kind, *args = step
        if kind == "map":
            return dict(self.map(*args)[1])
        kinds: dict[str, Callable[..., dict[str, Any]]] = {
            "robot_robot": self._robot_robot,
            "human_human": self._human_human,
            "dyad": self._dyad,
            "human_robot": self._human_robot,
        }
        fn = kinds[kind]
        return dict(self.once(step, lambda: fn(*args)))

    def map(self, reading: str, motor: float) -> tuple[Any, dict[str, float]]:
        """The map under ``reading`` at ``motor`` times the default motor noise, and its
        measured values.

        Parameters
        ----------
        reading : str
            The model reading.
        motor : float
            The motor noise as a multiple of the default (a dimensionless factor).

        Returns
        -------
        (ImpedanceMap, dict)
            As :func:`~soie.report.claims_measures.map_values` gives them.
        """
        from soie.readings import DEFAULT_MOTOR_STD_NM

        std = DEFAULT_MOTOR_STD_NM * motor
        return self.once(("map", reading, motor), lambda: map_values(reading, std, self.spread()))

    def _robot_robot(self, reading: str, hand: bool, motor: float) -> dict[str, Any]:
        from soie.readings import DEFAULT_MOTOR_STD_NM

        std = DEFAULT_MOTOR_STD_NM * motor
        return robot_robot_values(self.store.robot_robot(reading, hand=hand, motor_std_Nm=std))

    def _human_human(self, reading: str) -> dict[str, Any]:
        r = self.store.human_human(reading)
        return human_human_values(reading, r.summary, self.spread())

    def _dyad(self, haptic: Literal["white", "markov"]) -> dict[str, float]:
        from soie.experiments.human_human import predict_human_human
        from soie.experiments.human_human_dyad import dyad_summary

        d = self.store.dyad(haptic)
        return flatten(dyad_part(dyad_summary(d, predict_human_human())), "human_human_dyad")

    def _human_robot(self, reading: str, haptic: Literal["white", "markov"]) -> dict[str, Any]:
        r = self.store.human_robot(reading, haptic)
        return human_robot_values(r, reading, self.spread())


# ------------------------------------------------------------------------ other processes


def _default_start_method() -> str:
    """Fork on Linux while this process runs one thread (no lock another thread holds is
    copied into the child); spawn otherwise (macOS's libraries are not fork-safe)."""
    import sys

    if sys.platform.startswith("linux") and threading.active_count() == 1:
        return "fork"
    return "spawn"


#: The order in which steps are handed to the processes: the longest kinds first, so that
#: no process is left with a long step at the end (measured: a human-robot run 3-7 s, a
#: dyad map 1-4 s, a robot-robot run 0.3-1.7 s on a 2-core machine).
_ORDER = ("human_robot", "dyad", "map", "human_human", "robot_robot")


def _compute(seed: int, quick: bool, spread: dict[str, float], step: Step) -> tuple[Any, float]:
    """A step's stored value and its wall time (s), computed in a fresh store."""
    m = Measurer(ResultStore(seed, quick), lambda _label: None)
    m.store.put(m.key(("spread",)), spread)
    t0 = time.perf_counter()
    m.values(step)
    return m.store.get(m.key(step)), time.perf_counter() - t0


class Prefetch:
    """Steps computed on other local processes while this one goes on, then shared.

    ``workers`` counts this process: ``workers - 1`` others are started. Each holds one step
    at a time, taken from the front of the queue (the longest kinds first) as it finishes
    the last. When this process collects, it takes steps from the back of the queue, one at
    a time, until none is left, then waits for the others' last steps: no process idles
    while the queue holds work, and none is left at the end with steps that another could
    have taken.

    Parameters
    ----------
    store : ResultStore
        The run's store: it receives each step's value on :meth:`collect`.
    steps : iterable of Step
        The steps; those already in the store, and repeats, are skipped.
    workers : int
        Processes in all, this one included (>= 1; with 1 nothing is started and every
        step is left to the caller).
    start_method : {"fork", "spawn"}, optional
        How the other processes start. Default: ``"fork"`` on Linux when this process
        runs no other thread, else ``"spawn"``. A forked process starts as a copy of
        this one, with soie imported and its compiled kernels loaded, which saves each
        process the imports and first calls (seconds of a ``--quick`` run); the
        processes are forked here, before the caller starts a thread of its own
        (progress bars). A spawned process imports soie afresh. The values are the same
        bits either way.
    """

    def __init__(
        self,
        store: ResultStore,
        steps: Iterable[Step],
        workers: int,
        *,
        start_method: str | None = None,
    ) -> None:
        self.store = store
        key = Measurer.key
        todo = list(dict.fromkeys(s for s in steps if key(s) not in store))
        todo.sort(key=lambda s: _ORDER.index(s[0]))
        self._queue: collections.deque[Step] = collections.deque()
        self._handed: list[tuple[Step, Future[tuple[Any, float]]]] = []
        self._lock = threading.Lock()
        self._pool: ProcessPoolExecutor | None = None
        self._error: BaseException | None = None
        #: The other processes started (0 when every step is left to this one).
        self.workers = 0
        others = min(int(workers) - 1, len(todo))
        if others < 1:
            return
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        method = start_method or _default_start_method()
        if method not in ("fork", "spawn"):
            raise ValueError(f"start_method must be 'fork' or 'spawn', got {method!r}")
        self._args = (store.seed, store.quick, Measurer(store, lambda _label: None).spread())
        ctx = multiprocessing.get_context(method)
        self.workers = others
        self._pool = ProcessPoolExecutor(max_workers=others, mp_context=ctx)
        self._queue.extend(todo)
        try:
            for _ in range(others):
                self._hand_next()
            if self._error is not None:
                raise self._error
        except BaseException:
            self.close()
            raise

    def _hand_next(self, done: Future[tuple[Any, float]] | None = None) -> None:
        """Give the front step to the process that is free (called when one finishes)."""
        if done is not None and not done.cancelled() and done.exception() is not None:
            with self._lock:
                self._queue.clear()  # the run fails at collect: hand out nothing more
            return
        with self._lock:
            if self._pool is None or not self._queue:
                return
            step = self._queue.popleft()
            try:
                future = self._pool.submit(_compute, *self._args, step)
            except BaseException as exc:  # a broken pool: the step stays, collect raises
                self._queue.appendleft(step)
                self._error = exc
                return
            self._handed.append((step, future))
        future.add_done_callback(self._hand_next)

    def _take_back(self) -> Step | None:
        with self._lock:
            return self._queue.pop() if self._queue else None

    @property
    def steps(self) -> list[Step]:
        """The steps handed to other processes so far and those queued for them, in order."""
        with self._lock:
            return [s for s, _ in self._handed] + list(self._queue)

    def collect(self, measurer: Measurer) -> None:
        """Compute the queued steps here, wait for the others, store every value.

        Parameters
        ----------
        measurer : Measurer
            Of this process, on the prefetch's ``store``: it computes the steps taken back,
            and its ``seconds`` receive each step's wall time (in the process that computed
            it).

        Raises
        ------
        Exception
            A step's error, re-raised here.
        """
        try:
            if measurer.store is not self.store:
                raise ValueError("the measurer measures another store than the one prefetched")
            while (step := self._take_back()) is not None:
                measurer.values(step)
            if self._error is not None:
                raise self._error
            with self._lock:
                handed = list(self._handed)
            for step, future in handed:
                try:
                    value, seconds = future.result()
                except Exception as exc:
                    exc.add_note(f"in the claims step {step_label(step)!r}, on another process")
                    raise
                if Measurer.key(step) not in self.store:
                    self.store.put(Measurer.key(step), value)
                    measurer.seconds[step_label(step)] = seconds
        finally:
            self.close()

    def close(self) -> None:
        """Stop the other processes; steps not yet collected are dropped."""
        with self._lock:
            pool, self._pool = self._pool, None
            self._queue.clear()
            self._handed = []
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


def start(
    store: ResultStore,
    reading_names: Sequence[str],
    variants: Sequence[str],
    workers: int,
    *,
    skip: Iterable[Step] = (),
) -> Prefetch:
    """Hand every step of a claims run but ``skip`` to ``workers - 1`` other processes.

    Parameters
    ----------
    store : ResultStore
        The store the claims run will measure into.
    reading_names, variants : sequence of str
        As :func:`soie.report.claims.measure` will be given them.
    workers : int
        Processes in all, this one included.
    skip : iterable of Step
        Steps left to this process (``soie reproduce``: those whose experiments its other
        parts run into ``store``).

    Returns
    -------
    Prefetch
        To pass to :func:`soie.report.claims.measure`, which collects it.
    """
    from soie.claims import INDEPENDENT

    left = set(skip)
    cases = plan(reading_names, variants, INDEPENDENT)
    return Prefetch(store, [s for _, steps in cases for s in steps if s not in left], workers)
