"""One robot-robot trial on a two-handle rig: both controllers in the 1 kHz loop, recorded.

:func:`run_pair_trial` resets both handles (:class:`soie.device.two_handles.PairDevice`),
runs the two controllers with the trial's gains in one loop
(:func:`soie.device.two_handles.run_pair_loop`: either watchdog tripped, both motors at
0 Nm) and records every tenth cycle (100 Hz) in the columns of
:data:`soie.session.robot_robot.SAMPLE_COLUMNS`. A sample is ``valid`` only when both
handles gave a fresh packet; its values are NaN otherwise, so nothing is ever recorded from
a bad packet. A trial with a trip or a stale read is marked ``device_fault``, with each
link's counters (``link1_lost``, ``link2_malformed``, ...).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pandas as pd

from soie.control.controller import ImpedanceController, Sensors
from soie.control.schedule import Gains
from soie.model import DEG_PER_RAD

__all__ = ["run_pair_trial"]


def run_pair_trial(
    device: Any,
    trial: Any,
    *,
    rngs: Sequence[np.random.Generator],
    sigma_deg: float = 0.05,
    duration_s: float = 10.0,
    limits: dict[str, float] | None = None,
    period_s: float = 0.001,
    record_every: int = 10,
    realtime: bool = False,
    feedforward: bool = True,
    on_cycle: Callable[[float, tuple[Sensors, Sensors]], None] | None = None,
) -> tuple[pd.DataFrame, dict[str, Any], dict[str, Any]]:
    """Run one robot-robot trial on both handles of a device, in real time.

    Parameters
    ----------
    device : soie.device.two_handles.PairDevice
        The two links.
    trial : soie.session.robot_robot.RobotRobotTrial
        The trial: both robots' biases and gains.
    rngs : (Generator, Generator)
        Each robot's sensing-noise source.
    sigma_deg : float
        Sensing noise std per control sample, deg.
    duration_s : float
        Trial length, s. 10 (the robot-robot target's).
    limits : dict, optional
        Keyword arguments of :class:`soie.control.safety.SafetyLimits` for both
        controllers.
    period_s : float
        Control period, s.
    record_every : int
        Control cycles per recorded sample.
    realtime : bool
        Run the loop under SCHED_FIFO.
    feedforward : bool
        The controllers' feedforward; False with zero gains gives 0 Nm on both motors (the
        human-human set-up, where the device renders only the spring).
    on_cycle : callable, optional
        ``on_cycle(t_s, (s1, s2))`` at each recorded cycle (100 Hz): the participants'
        screens.

    Returns
    -------
    (pandas.DataFrame, dict, dict)
        The samples, the trial's timing measures (``valid_fraction``) and its flags.
    """
    from soie.control.safety import SafetyLimits
    from soie.device.two_handles import run_pair_loop

    kw: dict[str, Any] = dict(limits or {})
    safety = SafetyLimits(**kw) if kw else None
    cs = [
        ImpedanceController(
            Gains(lambda_=lam, rho_s=trial.rho_s), limits=safety, feedforward=feedforward
        )
        for lam in (trial.lambda_1, trial.lambda_2)
    ]
    device.set_sensing_noise((trial.bias_1_deg, trial.bias_2_deg), sigma_deg, rngs)
    device.start_trial()
    n = max(1, round(duration_s / period_s)) // max(1, record_every) + 2
    names = [
        f"{name}_{i}"
        for i in (1, 2)
        for name in (
            "angle_deg",
            "sensed_target_deg",
            "decoded_target_deg",
            "interaction_torque_Nm",
            "motor_torque_Nm",
        )
    ]
    cols = {k: np.full(n, math.nan) for k in ("time_s", "target_deg", *names)}
    valid = np.zeros(n, dtype=bool)
    tripped = np.zeros(n, dtype=bool)
    state = {"cycle": 0, "row": 0, "invalid": 0}

    def hook(t_s: float, sensors: tuple[Sensors, Sensors], u: tuple[float, float]) -> None:
        k = state["cycle"]
        state["cycle"] = k + 1
        pk = [d.last_packet for d in device.handles]
        if any(p is None for p in pk):
            state["invalid"] += 1
        i = state["row"]
        if k % record_every or i >= n:
            return
        state["row"] = i + 1
        if on_cycle is not None:
            on_cycle(t_s, sensors)
        cols["time_s"][i] = t_s
        tripped[i] = cs[0].tripped or cs[1].tripped
        if any(p is None for p in pk):
            return
        valid[i] = True
        cols["target_deg"][i] = pk[0].target_rad * DEG_PER_RAD
        for h in (0, 1):
            p, s = pk[h], sensors[h]
            cols[f"angle_deg_{h + 1}"][i] = p.angle_rad * DEG_PER_RAD
            cols[f"sensed_target_deg_{h + 1}"][i] = s.target_rad * DEG_PER_RAD
            cols[f"decoded_target_deg_{h + 1}"][i] = cs[h].decoded_target_rad * DEG_PER_RAD
            cols[f"interaction_torque_Nm_{h + 1}"][i] = p.interaction_torque_Nm
            cols[f"motor_torque_Nm_{h + 1}"][i] = u[h]

    rt, stopped = run_pair_loop(
        cs, device, seconds=duration_s, period_s=period_s, realtime=realtime, on_cycle=hook
    )
    device.write((0.0, 0.0))  # both motors at rest until the next trial
    m = state["row"]
    data: dict[str, Any] = {"time_s": cols["time_s"][:m], "valid": valid[:m]}
    data["target_deg"] = cols["target_deg"][:m]
    for k in names:
        data[k] = cols[k][:m]
    data["tripped"] = tripped[:m]
    samples = pd.DataFrame(data)
    trips = int(rt.watchdog_trips)
    flags: dict[str, Any] = {
        "device_fault": bool(trips > 0 or state["invalid"] > 0),
        "watchdog_trips": trips,
        "stopped_cycles": int(stopped),
        "invalid_cycles": int(state["invalid"]),
        "cycles": rt.cycles,
        "late_cycles": rt.late_cycles,
        "missed_deadlines": rt.missed_deadlines,
        "realtime": rt.realtime,
    }
    for h, stats in enumerate(device.stats(), start=1):
        flags.update({f"link{h}_{k}": v for k, v in stats.to_dict().items()})
    measures = {"valid_fraction": float(valid[:m].mean()) if m else 0.0}
    return samples, measures, flags
