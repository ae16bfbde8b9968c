"""The calibration on a device: a stiff position hold at 0 deg, the measured torque kept."""

from __future__ import annotations

import math
import time
import uuid
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from soie.analysis.emg import CalibrationProtocol
from soie.control import Sensors
from soie.data.live import LiveReader, phase_name
from soie.device.lsl import liblsl_problem
from soie.device.sim_server import SimHi5Server
from soie.device.udp import UdpDevice
from soie.session.feed import SessionFeed
from soie.session.hold import (
    PositionHold,
    add_measured_torque,
)

SHORT = CalibrationProtocol(levels_Nm=(1.0,), hold_s=0.4, rest_s=0.3)
FITTABLE = CalibrationProtocol(levels_Nm=(1.0, 2.0), hold_s=1.0, rest_s=0.5)  # 2 per muscle


# The hold's modes decay as exp(-D t / 2I): D / 2I = 1 / (2 x 0.008) = 62.5 /s whatever K and the
# spring, a time constant of 16 ms when the loop keeps up (28 ms if it lags by 4 ms). 80 ms is
# five of those: 0.7 % is left of an excursion, 0.12 deg of one to the partner's peak (17.6 deg
# here), inside the 0.66 deg between the largest balanced angle (2.58 deg) and the bound below.
# A long outage lets the free handle swing past the partner (to about 32 deg), and if the loop
# also lags 4 ms, 5.7 % of that is 1.7 deg; no run measured came near.
SETTLE_TICKS = 80
# The hold's stiffness as designed (hold.py: a 4 Nm push moves the handle by 2.3 deg), Nm/rad;
# a literal, so that a changed constant shows here.
K_HOLD = 100.0
D_HOLD = 1.0  # Nm s/rad, the hold's damping as designed
SPRING = 17.2  # Nm/rad, the virtual spring to the partner


def _held_ticks(motor_Nm: np.ndarray) -> np.ndarray:
    """Ticks whose angle follows SETTLE_TICKS ticks of the hold's torque applied.

    The simulated device applies 0 Nm when the newest command is over 3 ms old (its
    watchdog), when it is NaN, and on the reset's and the stop's 0 Nm commands: then the
    partner pulls the handle freely. In a test process the hold's thread shares the
    interpreter with the server's, so the watchdog acts on a few to over a hundred ticks.
    The hold's claims are about the ticks the hold was in charge of. Tick i's angle is
    sampled before tick i's torque is applied, so it depends on the torques of ticks
    i - SETTLE_TICKS .. i - 1.

    Parameters
    ----------
    motor_Nm : numpy.ndarray, shape (n,)
        The torque the device applied at each simulated 1 ms step, Nm.
    """
    off = np.concatenate([[0], np.cumsum(motor_Nm == 0.0)])  # off[j]: zeros among 0 .. j-1
    i = np.arange(motor_Nm.size)
    return (i >= SETTLE_TICKS) & (off[i] == off[np.maximum(i - SETTLE_TICKS, 0)])


def _hold_once() -> tuple[PositionHold, pd.DataFrame, np.ndarray, list[dict[str, Any]], int]:
    feed = SessionFeed(speed=1)
    reader = LiveReader(feed.writer.name)
    try:
        with (
            SimHi5Server(host="127.0.0.1", seed=0, log_states=True) as srv,
            UdpDevice(*srv.address) as dev,
        ):
            hold = PositionHold(dev, SHORT, feed, max_torque_Nm=15.38)
            hold.start()
            seen = []
            end = time.monotonic() + SHORT.duration_s
            while time.monotonic() < end:
                seen.append(reader.state_sample())
                time.sleep(0.01)
            rec = hold.stop()
            log = srv.state_log()
            motor_off = srv.stats().motor_off_ticks
    finally:
        reader.close()
        feed.close()
    # seq order: one per simulated 1 ms step (the server's skipped ticks neither simulate
    # nor send)
    states = np.array([log[k] for k in sorted(log)])
    return hold, rec, states, seen, motor_off


def test_the_hold_keeps_the_handle_at_zero_and_records_the_torque() -> None:
    """The simulated partner pulls on the spring (up to 18.5 deg x 17.2 Nm/rad = 5.6 Nm);
    where the device applied the hold's torque, the handle sits where the hold's stiffness
    and the spring balance, within that torque over K + spring."""
    bound = math.degrees(5.6 / (K_HOLD + SPRING)) + 0.5  # 0.5 deg: the lag, what outages leave
    for _ in range(3):  # another try only when too few ticks were the hold's (see below)
        hold, rec, states, seen, motor_off = _hold_once()
        assert hold.error is None, hold.error
        held = _held_ticks(states[:, 3])
        # enough ticks, and some with the partner well out (it peaks at 17.6 deg here)
        enough = held.sum() >= 100 and np.degrees(np.abs(states[held, 4])).max() > 10.0
        if enough:
            break
    assert enough, f"{held.sum()} ticks held, {motor_off} at 0 Nm, in 3 tries"
    q_deg = np.degrees(states[:, 0])
    assert np.abs(q_deg[held]).max() < bound, np.abs(q_deg[held]).max()
    # At each held tick the hold's law balances the spring: K q + D dq/dt = spring (target - q)
    # (the handle's inertia aside). The stiffness this implies, fitted over the held ticks
    # (least squares in q), is the hold's: over 18 runs, some beside a CI run, 99.7 to 100.4 Nm/rad
    # (the inertia, the lag behind the moving target and what outages leave); with K = 95 or
    # 90 in the hold it fails. Without D dq/dt the fit spreads over 97.7 to 101.6.
    q, dq, tgt = states[held, 0], states[held, 1], states[held, 4]
    k_fit = np.sum((SPRING * (tgt - q) - D_HOLD * dq) * q) / np.sum(q * q)
    assert abs(k_fit - K_HOLD) < 3.0, k_fit
    # Exactly the law: each torque the device applied at a held tick is clip(-K q - D dq/dt) of
    # a state it sent a few ticks before (1 to 4 in the runs measured; 20 allowed: a command
    # is applied for 3 ms, a state read within 2 ms of its arrival, and the time in transit
    # and in the hold's thread is not bounded). Packets carry float64, so to 1e-12 Nm.
    applied = np.flatnonzero(held & (states[:, 3] != 0.0))
    law = np.clip(-K_HOLD * states[:, 0] - D_HOLD * states[:, 1], -15.38, 15.38)
    lag = [
        next((j for j in range(1, 21) if abs(states[i, 3] - law[i - j]) < 1e-12), None)
        for i in applied
    ]
    assert applied.size >= 100 and None not in lag, lag.count(None)
    assert len(rec) > 30
    ok = rec.dropna()
    # what was recorded is what the device sent (its angle, unchanged)
    logged = np.sort(q_deg)
    at = np.clip(np.searchsorted(logged, ok["robot_deg"]), 1, logged.size - 1)
    gap = np.minimum(abs(logged[at] - ok["robot_deg"]), abs(logged[at - 1] - ok["robot_deg"]))
    assert gap.max() < 1e-9, gap.max()  # deg: the two conversions differ by rounding only
    # the command is the hold's law on what was read (clipped: never beyond the limit)
    assert np.abs(ok["command_Nm"]).max() <= 15.38
    assert ok["measured_torque_Nm"].abs().max() > 0.1  # the partner's pull was measured
    # the requested torque follows the protocol: 0 at rest, +1 Nm (flexion) in the hold
    assert set(np.round(rec["requested_Nm"], 6)) <= {0.0, 1.0, -1.0}
    assert (rec["requested_Nm"] == 1.0).any() and (rec["requested_Nm"] == -1.0).any()
    cal = [s for s in seen if phase_name(s["phase"]) == "calibration"]
    assert len(cal) > 10 and any(math.isfinite(s["measured_Nm"]) for s in cal)
    assert {s["requested_Nm"] for s in cal} >= {0.0, 1.0}  # the screen's prompts


def test_the_held_ticks_wait_for_the_hold_to_settle_after_a_motor_off_tick() -> None:
    motor = np.full(300, 1.0)
    motor[[0, 120]] = 0.0  # the reset's 0 Nm, then one tick of the watchdog
    held = _held_ticks(motor)
    s = SETTLE_TICKS
    assert not held[: s + 1].any() and held[s + 1 : 121].all()  # tick 120's angle: before it
    assert not held[121 : 121 + s].any() and held[121 + s :].all()
    assert not _held_ticks(np.full(s, 1.0)).any()  # no history, nothing held


class _StubDevice:
    """A device whose every read is one fixed sample; it keeps what was written."""

    def __init__(self, angle_rad: float, velocity_rad_s: float) -> None:
        self.sample = Sensors(angle_rad, velocity_rad_s, 0.0, 0.0, 0.0, 0.0)
        self.written: list[float] = []

    def start_trial(self) -> None:
        pass

    def read(self) -> Sensors:
        return self.sample

    def write(self, torque_Nm: float) -> None:
        self.written.append(torque_Nm)


@pytest.mark.parametrize(
    ("angle_rad", "velocity_rad_s", "expected_Nm"),
    [
        (0.01, 0.5, -1.5),  # -100 x 0.01 - 1 x 0.5
        (1.0, 0.0, -15.38),  # -100 Nm, clipped at the motor limit
        (-1.0, -3.0, 15.38),
        (math.nan, 0.0, 0.0),  # no fresh sample: no torque
        (0.0, math.nan, 0.0),
    ],
)
def test_the_hold_law_is_clipped_and_gives_nothing_on_a_stale_sample(
    angle_rad: float, velocity_rad_s: float, expected_Nm: float
) -> None:
    dev = _StubDevice(angle_rad, velocity_rad_s)
    feed = SessionFeed(speed=1)
    try:
        hold = PositionHold(dev, SHORT, feed, max_torque_Nm=15.38)
        hold.start()
        time.sleep(0.03)
        hold.stop()
    finally:
        feed.close()
    assert hold.error is None and len(dev.written) >= 3
    assert dev.written[-1] == 0.0  # the motor off on stop
    assert dev.written[:-1] == pytest.approx([expected_Nm] * (len(dev.written) - 1), abs=1e-12)


def test_measured_torque_beside_the_emg() -> None:
    emg = pd.DataFrame({"lsl_time_s": [0.5, 1.0, 1.5, 3.0], "emg_flexor_mV": [1, 2, 3, 4]})
    held = pd.DataFrame({"lsl_time_s": [0.0, 1.0, 2.0], "measured_torque_Nm": [0.0, 2.0, 4.0]})
    out = add_measured_torque(emg, held)
    np.testing.assert_allclose(out["measured_torque_Nm"][:3], [1.0, 2.0, 3.0])
    assert math.isnan(out["measured_torque_Nm"][3])  # after the hold: not made up
    assert "measured_torque_Nm" not in emg


@pytest.mark.skipif(liblsl_problem() is not None, reason=f"liblsl: {liblsl_problem()}")
def test_a_device_calibration_stores_the_measured_torque(tmp_path: Path) -> None:
    from soie.data.store import SessionStore
    from soie.device.lsl import configure_lsl
    from soie.device.lsl_outlets import SimulatedEmgOutlet
    from soie.session import run_session

    # the LSL tests' configuration (liblsl reads it once per process, before any stream)
    configure_lsl(known_peers=["127.0.0.1"], resolve_scope="machine")

    name = f"soie-test-emg-{uuid.uuid4().hex[:10]}"
    with (
        SimHi5Server(host="127.0.0.1", seed=0) as srv,
        SimulatedEmgOutlet(name, duration_s=60.0, fs_hz=500.0) as out,
    ):
        out.start()
        res = run_session(
            tmp_path,
            "P01",
            device=srv.url,
            speed=0,
            quick=True,
            trials=1,
            emg=f"lsl:{name}",
            lsl_options={"calibration": FITTABLE},
        )
    assert res.calibration_version == 1 and res.stopped is None
    st = SessionStore(tmp_path)
    data = st.read_calibration_data("human-robot-P01", 1)
    assert "measured_torque_Nm" in data and data["measured_torque_Nm"].notna().mean() > 0.8
    assert np.isfinite(data["measured_torque_Nm"]).any()
