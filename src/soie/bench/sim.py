"""Benchmarks of the simulation suite (``soie bench --suite sim``).

Keys of :func:`bench_sim` and their targets:

- ``robot_robot_192_s``: median wall time of the full 192-trial robot-robot experiment
  (:func:`soie.experiments.robot_robot.run_robot_robot`, impedance map included, files not
  written), s; target <= 10.
- ``controller_update_us``: median time of one
  :meth:`~soie.control.controller.ImpedanceController.update` call, us, from blocks of
  calls with the garbage collector off; target <= 20.
- ``rt_5s_late_fraction``: fraction of cycles more than 0.5 ms late in a 5 s wall-clock run
  against the simulated handle (:func:`soie.device.loop.run_rt`, asking for the SCHED_FIFO policy;
  ``rt_realtime`` says whether it was granted); target <= 0.001.
- ``rt_5s_compute_p99_us``: 99th percentile of read + update + write in that run, us;
  target <= 200.
- ``validate_8x8_s``: wall time of the full model-plant check
  (:func:`soie.experiments.validate.run_validate`: 8 x 8 conditions x the 14 controllers of
  the three readings and the dyad_1khz reference x 100 paths of the 1 kHz plant, maps,
  best responses and models included, files not written), s, in a fresh process; target
  <= 90 on 2 cores.
- ``validate_8x8_peak_MiB``: peak resident memory of that process (interpreter and
  imports included), MiB; target <= 2048.
- ``human_robot_12_s``: wall time of the 12-participant human-robot experiment with the
  sensing human (:func:`soie.experiments.human_robot.run_human_robot`, seed 0, files not
  written), s; target <= 10 on a 2-core machine (the 1 kHz loop compiled,
  :mod:`soie.sim.dyad_kernel`). ``human_robot_12_formula_s`` times the formula human in the
  same run, and ``human_robot_12_ratio`` is the quotient.
- ``human_human_dyad_s``: wall time of the time-domain human-human experiment (22 pairs,
  :func:`soie.experiments.human_human_dyad.simulate_human_human`, seed 0), s; target <= 8.
  ``human_human_closed_s`` times ``run_human_human`` without the dyad (prediction and swarm
  fit) in the same run.
- ``reproduce_full_s`` and ``reproduce_quick_s``: wall time of the whole main job,
  :func:`soie.report.reproduce.reproduce` (``soie reproduce``, seed 0, every part, files
  written to a temporary folder, no progress bars), and of it with ``quick``, each in a
  fresh process (imports included, nothing cached from an earlier run), with the command's
  default ``--workers`` (the CPUs available; ``reproduce_workers`` says how many); targets
  <= 60 and <= 20 on a 2-core machine. ``reproduce_quick_1proc_s`` times ``quick`` on one
  process in the same run, and ``reproduce_quick_ratio`` is the quotient (one process over
  the default). These are the suite's longest keys (minutes together):
  ``bench_sim(reproduce_too=False)`` leaves them out.
- ``floor_s``: the core's in-run reference (:func:`soie.bench.core.floor_timings`), s, so
  that the times above can be read against the machine's speed in the same run.
"""

from __future__ import annotations

import gc
import statistics
import time
from typing import Any

__all__ = [
    "TARGETS",
    "bench_humans",
    "bench_reproduce",
    "bench_sim",
    "bench_validate",
    "reproduce_child",
    "validate_child",
]

#: The targets of each benchmark key (upper bounds).
TARGETS: dict[str, float] = {
    "robot_robot_192_s": 10.0,
    "controller_update_us": 20.0,
    "rt_5s_late_fraction": 0.001,
    "rt_5s_compute_p99_us": 200.0,
    "validate_8x8_s": 90.0,
    "validate_8x8_peak_MiB": 2048.0,
    "human_robot_12_s": 10.0,
    "human_human_dyad_s": 8.0,
    "reproduce_full_s": 60.0,
    "reproduce_quick_s": 20.0,
}


def validate_child(paths: int = 100) -> tuple[float, float]:
    """Run the 8 x 8 validate check once; its wall time (s) and this process's peak RSS (MiB).

    Meant to run in a fresh process (:func:`bench_validate`), so that the peak is its own.

    Parameters
    ----------
    paths : int
        Plant paths per condition and controller.

    Returns
    -------
    wall_s, peak_MiB : float
    """
    import resource

    from soie.experiments.validate import run_validate

    t = time.perf_counter()
    run_validate(paths=paths, seed=0)
    wall = time.perf_counter() - t
    return wall, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def bench_validate(paths: int = 100) -> dict[str, float]:
    """``validate_8x8_s`` and ``validate_8x8_peak_MiB`` from one run in a spawned process.

    Parameters
    ----------
    paths : int
        Plant paths per condition and controller (100 for the keys' meaning).

    Returns
    -------
    dict
        ``validate_8x8_s`` (s) and ``validate_8x8_peak_MiB`` (MiB).
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=1, mp_context=ctx) as pool:
        wall, peak = pool.submit(validate_child, paths).result()
    return {"validate_8x8_s": wall, "validate_8x8_peak_MiB": peak}


def reproduce_child(
    quick: bool, parts: tuple[str, ...] | None = None, workers: int | None = None
) -> float:
    """Run ``soie reproduce`` once into a temporary folder; its wall time, s.

    Meant to run in a fresh process (:func:`bench_reproduce`), so that nothing computed
    by an earlier run in the same interpreter (a cached fit, a compiled loop) is reused.

    Parameters
    ----------
    quick : bool
        ``--quick``.
    parts : tuple of str, optional
        A subset of the parts (all by default, as the keys mean).
    workers : int, optional
        Processes, this one included; by default the command's
        (:func:`soie.parallel.default_workers`).

    Returns
    -------
    float
        Seconds from the call to the written report, imports of the parts included.
    """
    import tempfile

    from soie.parallel import default_workers
    from soie.report.reproduce import reproduce

    n = default_workers() if workers is None else int(workers)
    with tempfile.TemporaryDirectory(prefix="soie-bench-reproduce-") as out:
        t = time.perf_counter()
        reproduce(out, quick=quick, seed=0, parts=parts, progress=False, workers=n)
        return time.perf_counter() - t


def _spawned_reproduce(quick: bool, workers: int | None = None) -> float:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=1, mp_context=ctx) as pool:
        return float(pool.submit(reproduce_child, quick, None, workers).result())


def bench_reproduce(run: Any = None) -> dict[str, float]:
    """The ``reproduce_*`` keys, each from one run in a fresh process.

    Parameters
    ----------
    run : callable, optional
        ``run(quick, workers) -> seconds`` (``workers`` None for the command's default);
        by default :func:`reproduce_child` in a spawned process.

    Returns
    -------
    dict
        ``reproduce_full_s``, ``reproduce_quick_s``, ``reproduce_quick_1proc_s`` (s),
        ``reproduce_quick_ratio`` and ``reproduce_workers``.
    """
    from soie.parallel import default_workers

    timer = _spawned_reproduce if run is None else run
    full = float(timer(False, None))
    quick = float(timer(True, None))
    one = float(timer(True, 1))
    return {
        "reproduce_full_s": full,
        "reproduce_quick_s": quick,
        "reproduce_quick_1proc_s": one,
        "reproduce_quick_ratio": one / quick,
        "reproduce_workers": float(default_workers()),
    }


def bench_humans() -> dict[str, float]:
    """``human_robot_12_s`` and ``human_human_dyad_s``, with their in-run references.

    Returns
    -------
    dict
        ``human_robot_12_s``, ``human_robot_12_formula_s``, ``human_robot_12_ratio``,
        ``human_human_dyad_s``, ``human_human_closed_s`` (s, one run each).
    """
    from soie.experiments.human_human import run_human_human
    from soie.experiments.human_human_dyad import simulate_human_human
    from soie.experiments.human_robot import run_human_robot
    from soie.experiments.human_robot_sim import HumanRobotSettings

    def wall(fn: Any) -> float:
        t = time.perf_counter()
        fn()
        return time.perf_counter() - t

    senses = wall(lambda: run_human_robot(participants=12, seed=0))
    formula = wall(
        lambda: run_human_robot(
            participants=12, seed=0, settings=HumanRobotSettings(human="formula")
        )
    )
    return {
        "human_robot_12_s": senses,
        "human_robot_12_formula_s": formula,
        "human_robot_12_ratio": senses / formula,
        "human_human_dyad_s": wall(lambda: simulate_human_human(seed=0)),
        "human_human_closed_s": wall(lambda: run_human_human(seed=0, dyad=False)),
    }


def _update_us(calls: int) -> float:
    from soie.control.controller import ImpedanceController, Sensors
    from soie.control.schedule import Gains

    ctrl = ImpedanceController(Gains(lambda_=0.3))
    s = Sensors(0.01, 0.1, 0.2, 0.012, 0.3, -1.0)
    update = ctrl.update
    blocks = 10
    per = max(1, calls // blocks)
    times = []
    gc.collect()
    gc.disable()
    try:
        for _ in range(blocks):
            t = time.perf_counter_ns()
            for _ in range(per):
                update(0.0, 0.001, s)
            times.append((time.perf_counter_ns() - t) / per * 1e-3)
    finally:
        gc.enable()
    return statistics.median(times)


def bench_sim(
    *,
    runs: int = 3,
    update_calls: int = 100_000,
    rt_seconds: float = 5.0,
    humans_too: bool = True,
    reproduce_too: bool = True,
) -> dict[str, Any]:
    """Run the simulation benchmarks.

    Parameters
    ----------
    runs : int
        Repetitions of the 192-trial experiment (median reported).
    update_calls : int
        Controller updates timed (in 10 blocks; median of the per-call block means).
    rt_seconds : float
        Length of the wall-clock run, s (the key names say 5 s, the default).
    humans_too : bool
        Also time the human experiments (:func:`bench_humans`, about two minutes).
    reproduce_too : bool
        Also time the main job, full and quick (:func:`bench_reproduce`: the longest keys,
        minutes together).

    Returns
    -------
    dict
        The keys of the module docstring, plus ``robot_robot_runs_s`` (every run),
        ``rt_realtime``, ``rt`` (the full :class:`soie.device.loop.RTResult` dict) and ``targets``.
    """
    from soie.device.loop import run_rt
    from soie.experiments.robot_robot import run_robot_robot

    walls = []
    for _ in range(max(1, int(runs))):
        t = time.perf_counter()
        run_robot_robot(seed=0, quick=False)
        walls.append(time.perf_counter() - t)
    update_us = _update_us(int(update_calls))
    validate = bench_validate()
    rt = run_rt(device="sim", seconds=rt_seconds, realtime=True).to_dict()
    humans = bench_humans() if humans_too else {}
    main_job = bench_reproduce() if reproduce_too else {}
    from soie.bench.core import floor_timings

    floor, _ = floor_timings()
    return {
        "floor_s": floor,
        "robot_robot_192_s": statistics.median(walls),
        "robot_robot_runs_s": walls,
        "controller_update_us": update_us,
        "rt_5s_late_fraction": rt["late_fraction"],
        "rt_5s_compute_p99_us": rt["compute_p99_us"],
        "rt_realtime": rt["realtime"],
        **validate,
        **humans,
        **main_job,
        "rt": rt,
        "targets": dict(TARGETS),
    }
