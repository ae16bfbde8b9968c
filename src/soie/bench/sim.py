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
"""

from __future__ import annotations

import gc
import statistics
import time
from typing import Any

__all__ = ["TARGETS", "bench_sim"]

#: The targets of each benchmark key (upper bounds).
TARGETS: dict[str, float] = {
    "robot_robot_192_s": 10.0,
    "controller_update_us": 20.0,
    "rt_5s_late_fraction": 0.001,
    "rt_5s_compute_p99_us": 200.0,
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
    *, runs: int = 3, update_calls: int = 100_000, rt_seconds: float = 5.0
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

    Returns
    -------
    dict
        The four keys of the module docstring, plus ``robot_robot_runs_s`` (every run),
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
    rt = run_rt(device="sim", seconds=rt_seconds, realtime=True).to_dict()
    return {
        "robot_robot_192_s": statistics.median(walls),
        "robot_robot_runs_s": walls,
        "controller_update_us": update_us,
        "rt_5s_late_fraction": rt["late_fraction"],
        "rt_5s_compute_p99_us": rt["compute_p99_us"],
        "rt_realtime": rt["realtime"],
        "rt": rt,
        "targets": dict(TARGETS),
    }
