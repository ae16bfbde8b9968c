"""Recording one device trial: invalid samples are NaN, never data, and the measures omit them.

A fake link stands in for the UDP device (no socket): every seventh read has no fresh
sample, as a lossy link would.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from soie._errors import InputError
from soie.analysis.metrics import rms, rms_error
from soie.control import Sensors
from soie.device.packet import KIND_STATE, Packet
from soie.device.udp import NAN_SENSORS, LinkStats
from soie.experiments.protocol import TrialSpec
from soie.session.record import DeviceParticipant, TrialOutcome, run_device_trial


class FakeLink:
    """The UdpDevice interface the recorder uses, with every ``bad_every``-th read stale."""

    def __init__(self, bad_every: int = 7) -> None:
        self.bad_every = bad_every
        self.k = 0
        self.last_packet: Packet | None = None
        self.resets = 0
        self.torques: list[float] = []

    def set_sensing_noise(self, bias_deg: float, std_deg: float, rng: object) -> None:
        self.bias_rad = math.radians(bias_deg)

    def start_trial(self) -> None:
        self.resets += 1
        self.k = 0

    def read(self) -> Sensors:
        self.k += 1
        if self.k % self.bad_every == 0:
            self.last_packet = None
            return NAN_SENSORS
        t = self.k * 0.001
        p = Packet(
            KIND_STATE,
            self.k,
            ack=self.k,
            time_ns=self.k * 1_000_000,
            angle_rad=0.1 * math.sin(t),
            velocity_rad_s=0.1 * math.cos(t),
            interaction_torque_Nm=0.2,
            target_rad=0.12 * math.sin(t),
            target_velocity_rad_s=0.12 * math.cos(t),
            partner_angle_rad=0.11 * math.sin(t),
        )
        self.last_packet = p
        return Sensors(
            p.angle_rad,
            p.velocity_rad_s,
            p.interaction_torque_Nm,
            p.target_rad + self.bias_rad,
            p.target_velocity_rad_s,
            p.target_acceleration_rad_s2,
        )

    def write(self, torque_Nm: float) -> None:
        self.torques.append(torque_Nm)

    def stats(self) -> LinkStats:
        return LinkStats(stale_reads=self.k // self.bad_every)


def _spec(phase: str = "interaction", k: float = 8.74, duration_s: float = 0.2) -> TrialSpec:
    return TrialSpec(
        participant=0,
        index=3,
        phase=phase,
        block=0,
        half=0,
        trial_in_block=3,
        controller="SOIE",
        condition="NS",
        robot_noisy=True,
        human_noisy=False,
        robot_bias_deg=7.01,
        human_partner_bias_deg=2.56,
        robot_stiffness_Nm_per_rad=k,
        robot_damping_Nms_per_rad=0.01 * k,
        duration_s=duration_s,
    )


def test_invalid_samples_are_nan_and_left_out_of_the_measures() -> None:
    link = FakeLink(bad_every=7)
    out = run_device_trial(link, _spec(), rng=np.random.default_rng(0))  # type: ignore[arg-type]
    assert isinstance(out, TrialOutcome) and link.resets == 1
    df = out.samples
    valid = df["valid"].to_numpy()
    assert 0 < valid.sum() < len(df)  # some recorded samples had no fresh data
    cols = ["target_deg", "robot_deg", "human_deg", "interaction_torque_Nm"]
    assert df.loc[~valid, cols].isna().all().all()
    assert df.loc[valid, cols].notna().all().all()
    m = out.measures
    tgt = df["target_deg"].to_numpy()
    # The measures are over the valid samples only: the shared metric, NaN omitted.
    ok = df.loc[valid]
    assert m["robot_error_deg"] == rms_error(tgt, df["robot_deg"].to_numpy())
    assert m["robot_error_deg"] == pytest.approx(
        float(np.sqrt(np.mean((ok["target_deg"] - ok["robot_deg"]) ** 2))), rel=1e-12
    )
    assert m["interaction_torque_rms_Nm"] == pytest.approx(0.2, rel=1e-12)
    assert m["interaction_torque_rms_Nm"] == rms(df["interaction_torque_Nm"].to_numpy())
    assert math.isfinite(m["prediction_error_deg"]) and math.isnan(m["effort_Nm"])
    assert m["valid_fraction"] == pytest.approx(valid.mean())
    f = out.flags
    assert f["device_fault"] and f["invalid_cycles"] > 0 and f["watchdog_trips"] >= 1
    # Each trip has a reason: the stale reads, or a period overrun of a loaded machine.
    assert f["watchdog_trips"] == f["trips_link"] + f["trips_overrun"] + f["trips_sensor"]
    assert f["link_stale_reads"] == link.k // 7
    assert link.torques[-1] == 0.0  # the motor is left at rest after the trial


def test_a_solo_trial_has_no_prediction_and_no_gains_is_refused() -> None:
    out = run_device_trial(
        FakeLink(bad_every=10_000), _spec("solo", k=0.0), rng=np.random.default_rng(0)
    )  # type: ignore[arg-type]
    assert math.isnan(out.measures["prediction_error_deg"])
    # Every sample valid; the watchdog trips only if this machine overran a period.
    assert out.samples["valid"].all() and out.flags["invalid_cycles"] == 0
    assert out.flags["trips_link"] == 0
    with pytest.raises(InputError, match="no robot gains"):
        run_device_trial(FakeLink(), _spec(k=math.nan), rng=np.random.default_rng(0))  # type: ignore[arg-type]


def test_the_device_participant_draws_one_stream_per_trial() -> None:
    part = DeviceParticipant(FakeLink(), seed=3, participant=1)  # type: ignore[arg-type]
    a, b = part.trial_rng(5).random(4), part.trial_rng(5).random(4)
    assert np.array_equal(a, b) and not np.array_equal(a, part.trial_rng(6).random(4))
    assert part.time_to_centre() == 0.0 and part.hold_centre(1.0)
    cal = part.calibrate(None)  # type: ignore[arg-type]
    assert cal.duration_s == 0.0 and math.isnan(cal.flexor.a)
    table = part.run_trials([_spec(duration_s=0.05)])
    assert len(table) == 1 and "robot_error_deg" in table.columns


def test_the_trial_time_counts_from_the_loops_start_on_start_and_the_record() -> None:
    link = FakeLink(bad_every=10_000)
    events: list[tuple[str, float]] = []

    def on_start() -> None:
        events.append(("start", math.nan))

    def on_cycle(t_s: float, q: float, tau: float, tripped: bool) -> None:
        events.append(("cycle", t_s))

    out = run_device_trial(
        link,  # type: ignore[arg-type]
        _spec(duration_s=0.05),
        rng=np.random.default_rng(0),
        on_cycle=on_cycle,
        on_start=on_start,
    )
    # on_start once, after the device's reset and before the first cycle.
    assert link.resets == 1 and events[0][0] == "start"
    assert [e for e, _ in events].count("start") == 1
    cycle_t = [t for e, t in events[1:]]
    assert 0.0 <= cycle_t[0] < 0.002 and np.all(np.diff(cycle_t) > 0)
    # The record's time_s is the recorded cycle's t_s (every tenth cycle), not a later read.
    t = out.samples["time_s"].to_numpy()
    assert t[0] == cycle_t[0] and t[1] == cycle_t[10] and t[2] == cycle_t[20]
