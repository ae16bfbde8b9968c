"""Tests of the per-cycle impedance controller, its gain schedule and its safety layer."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from soie._errors import InputError
from soie.control import (
    ControllerKind,
    Gains,
    GainSchedule,
    ImpedanceController,
    PlantModel,
    SafetyLimits,
    Sensors,
    impedance_torque,
    saturate,
)
from soie.impedance_map import ImpedanceMap
from soie.model import DEG_PER_RAD

# A hand-made 2 x 2 map: own bias (rows) 0 / 7 deg, partner bias (columns) 0 / 7 deg.
LAM = np.array([[0.2, 0.4], [0.05, 0.1]])


def hand_map() -> ImpedanceMap:
    return ImpedanceMap(
        own_bias_deg=np.array([0.0, 7.0]),
        partner_bias_deg=np.array([0.0, 7.0]),
        lambda_=LAM.copy(),
        cost=np.zeros((2, 2)),
        cost_se=np.zeros((2, 2)),
        at_bound=np.zeros((2, 2), dtype=bool),
        rho_s=0.01,
    )


def still(target: float = 0.0, torque: float = 0.0) -> Sensors:
    """Handle at rest at 0 with a fixed sensed target (derivatives given as 0)."""
    return Sensors(0.0, 0.0, torque, target, 0.0, 0.0)


# ------------------------------------------------------------------------- the law


def test_law_matches_hand_computation() -> None:
    c = ImpedanceController(Gains(lambda_=0.5, rho_s=0.01))
    k = 0.5 * DEG_PER_RAD  # Nm/rad
    d = 0.01 * k
    s = Sensors(0.02, 0.3, 0.1, 0.05, 0.25, -2.0)
    expected = 0.008 * -2.0 - k * (0.02 - 0.05) - d * (0.3 - 0.25)
    # Same operations in a different order: agreement to a few ulps of ~1 Nm.
    assert c.update(0.0, 0.0, s) == pytest.approx(expected, rel=0, abs=1e-14)
    assert c.decoded_target_rad == pytest.approx(0.05 + 0.1 / k, rel=1e-15)


def test_law_function_on_floats_and_arrays_agrees() -> None:
    args = (0.02, 0.3, 0.05, 0.25, -2.0, 28.6, 0.286, 0.008)
    f = impedance_torque(*args)
    a = impedance_torque(*(np.full(3, v) for v in args))
    np.testing.assert_array_equal(a, np.full(3, f))  # same IEEE operations, bit for bit


def test_plant_feedforward_includes_intrinsic_stiffness_and_damping() -> None:
    plant = PlantModel(inertia_kgm2=0.01, stiffness_Nm_per_rad=1.28, damping_Nms_per_rad=0.064)
    c = ImpedanceController(Gains(lambda_=0.0), plant=plant)
    s = Sensors(0.1, 0.2, 0.0, 0.1, 0.2, 3.0)  # on the target: feedback is 0
    assert c.update(0.0, 0.0, s) == pytest.approx(0.01 * 3.0 + 0.064 * 0.2 + 1.28 * 0.1, abs=1e-15)


def test_no_feedforward_option() -> None:
    c = ImpedanceController(Gains(lambda_=0.0), feedforward=False)
    assert c.update(0.0, 0.0, Sensors(0.0, 0.0, 0.0, 0.1, 0.2, 3.0)) == 0.0


def test_sensors_is_frozen() -> None:
    s = still()
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.angle_rad = 1.0  # type: ignore[misc]


# ------------------------------------------------------------------------- saturation


def test_saturation_at_motor_limit() -> None:
    c = ImpedanceController(Gains(lambda_=1.0))
    u = c.update(0.0, 0.0, still(target=1.0))  # 57.3 Nm/rad * 1 rad, far above 15.38 Nm
    assert u == 15.38
    assert c.saturated
    assert c.update(0.001, 0.001, still(target=-1.0)) == -15.38
    assert c.update(0.002, 0.001, still(target=0.01)) == pytest.approx(0.573, abs=1e-3)
    assert not c.saturated


def test_saturate_helper() -> None:
    assert saturate(20.0, 15.38) == 15.38
    assert saturate(-20.0, 15.38) == -15.38
    assert saturate(3.0, 15.38) == 3.0


# ------------------------------------------------------------------------- watchdog


@pytest.mark.parametrize(
    ("sensors", "period", "fault"),
    [
        (Sensors(math.nan, 0.0, 0.0, 0.01, 0.0, 0.0), 0.001, "non-finite sensor"),
        (Sensors(0.0, 0.0, 0.0, math.inf, 0.0, 0.0), 0.001, "non-finite sensor"),
        (Sensors(0.0, 0.0, 0.0, 0.01, 0.0, math.nan), 0.001, "non-finite sensor"),
        (Sensors(0.0, 0.0, 11.29, 0.01, 0.0, 0.0), 0.001, "torque sensor out of range"),
        (Sensors(0.0, 0.0, -12.0, 0.01, 0.0, 0.0), 0.001, "torque sensor out of range"),
        (still(0.01), 0.0021, "period overrun"),
        (still(0.01), -0.001, "period overrun"),
        (still(0.01), math.nan, "period overrun"),
    ],
)
def test_watchdog_trips_to_zero_torque(sensors: Sensors, period: float, fault: str) -> None:
    c = ImpedanceController(Gains(lambda_=0.5))
    assert c.update(0.0, 0.0, still(0.01)) != 0.0
    assert c.update(0.001, period, sensors) == 0.0
    assert c.tripped
    assert c.fault == fault
    assert c.watchdog.trips == 1


def test_watchdog_recovers_after_k_good_cycles() -> None:
    k = 5
    c = ImpedanceController(Gains(lambda_=0.5), limits=SafetyLimits(recovery_cycles=k))
    c.update(0.0, 0.0, still(0.01))
    c.update(0.001, 0.001, Sensors(math.nan, 0.0, 0.0, 0.01, 0.0, 0.0))
    outs = [c.update(0.001 * (i + 2), 0.001, still(0.01)) for i in range(k)]
    assert outs[: k - 1] == [0.0] * (k - 1)  # held at zero for k - 1 good cycles
    assert outs[k - 1] != 0.0  # the k-th good cycle commands torque again
    assert not c.tripped
    assert c.fault == "non-finite sensor"  # the reason stays readable after recovery


def test_bad_cycle_during_recovery_restarts_the_count() -> None:
    c = ImpedanceController(Gains(lambda_=0.5), limits=SafetyLimits(recovery_cycles=3))
    c.update(0.0, 0.0, still(0.01))
    c.update(0.001, 0.005, still(0.01))  # overrun
    c.update(0.002, 0.001, still(0.01))
    c.update(0.003, 0.001, still(0.01))
    c.update(0.004, 0.001, still(0.01, torque=20.0))  # out of range: restart
    assert c.watchdog.trips == 1  # still the same trip
    assert [c.update(0.005 + 0.001 * i, 0.001, still(0.01)) for i in range(2)] == [0.0, 0.0]
    assert c.update(0.008, 0.001, still(0.01)) != 0.0


def test_first_cycle_period_zero_is_fine() -> None:
    c = ImpedanceController(Gains(lambda_=0.5))
    assert c.update(0.0, 0.0, still(0.01)) != 0.0
    assert not c.tripped


def test_optional_angle_limit() -> None:
    c = ImpedanceController(Gains(lambda_=0.5), limits=SafetyLimits(max_angle_rad=1.0))
    assert c.update(0.0, 0.0, Sensors(1.5, 0.0, 0.0, 1.5, 0.0, 0.0)) == 0.0
    assert c.fault == "angle out of range"


# ------------------------------------------------------------------------- differentiation


def test_differentiates_sensed_target_with_measured_period() -> None:
    # A ramp eta = c t sampled with irregular periods; the handle rides on it, so the only
    # torque is from the estimated derivatives: D (v_hat - c) + I a_hat.
    c_rate = 0.4  # rad/s
    ctrl = ImpedanceController(Gains(lambda_=0.5))
    rng = np.random.default_rng(1)
    t = 0.0
    u = math.nan
    for i in range(3000):
        period = 0.0 if i == 0 else float(rng.uniform(0.0005, 0.0015))
        t += period
        s = Sensors(c_rate * t, c_rate, 0.0, c_rate * t)
        u = ctrl.update(t, period, s)
    # Backward differences of a ramp are exact for any period; the 10 Hz low-pass has
    # converged to 1e-12 after 3000 steps (factor (1 - g)^3000, g ~ 0.06), so the residual
    # is rounding of ~1e-16 relative in differences of ~1 rad over ~1 ms: ~1e-10 rad/s.
    assert abs(u) < 1e-9


def test_period_zero_later_does_not_divide_by_zero() -> None:
    ctrl = ImpedanceController(Gains(lambda_=0.5))
    ctrl.update(0.0, 0.0, Sensors(0.0, 0.0, 0.0, 0.0))
    u = ctrl.update(0.0, 0.0, Sensors(0.0, 0.0, 0.0, 0.001))
    assert math.isfinite(u)


# ------------------------------------------------------------------------- gain schedule


def test_gain_lookup_from_map() -> None:
    m = hand_map()
    soie = GainSchedule(m, "soie")
    assert soie.gains(0.0, 7.0).lambda_ == pytest.approx(0.4)
    assert soie.gains(7.0, 0.0).lambda_ == pytest.approx(0.05)
    # Bilinear: the centre is the mean of the four corners.
    assert soie.gains(3.5, 3.5).lambda_ == pytest.approx(LAM.mean(), rel=1e-12)
    # Clipped to the grid outside it.
    assert soie.gains(-1.0, 9.0).lambda_ == pytest.approx(0.4)
    assert GainSchedule(m, ControllerKind.HIGH).gains(7.0, 7.0).lambda_ == 0.4
    assert GainSchedule(m, "low").gains(0.0, 0.0).lambda_ == 0.05
    g = soie.gains(0.0, 0.0)
    assert g.stiffness_Nm_per_rad == pytest.approx(0.2 * 180 / math.pi, rel=1e-15)
    assert g.damping_Nms_per_rad == pytest.approx(0.01 * 0.2 * 180 / math.pi, rel=1e-15)


def test_controller_uses_scheduled_gains_and_switches_condition() -> None:
    ctrl = ImpedanceController(
        GainSchedule(hand_map(), "soie"), own_bias_deg=0.0, partner_bias_deg=7.0
    )
    k = 0.4 * DEG_PER_RAD
    assert ctrl.update(0.0, 0.0, still(0.01)) == pytest.approx(k * 0.01, rel=1e-12)
    ctrl.set_condition(7.0, 7.0)
    assert ctrl.gains.lambda_ == pytest.approx(0.1)
    assert ctrl.update(0.001, 0.001, still(0.01)) == pytest.approx(
        0.1 * DEG_PER_RAD * 0.01, rel=1e-12
    )


def test_fixed_gains_cannot_switch_condition() -> None:
    with pytest.raises(InputError, match="fixed gains"):
        ImpedanceController(Gains(lambda_=0.1)).set_condition(0.0, 1.0)


def test_bad_inputs_are_input_errors() -> None:
    with pytest.raises(InputError, match="unknown controller kind"):
        GainSchedule(hand_map(), "medium")
    with pytest.raises(InputError, match="lambda"):
        Gains(lambda_=-1.0)
    with pytest.raises(InputError, match="recovery_cycles"):
        SafetyLimits(recovery_cycles=0)
    with pytest.raises(InputError, match="GainSchedule or a Gains"):
        ImpedanceController(0.3)  # type: ignore[arg-type]


def test_zero_stiffness_decodes_nan() -> None:
    c = ImpedanceController(Gains(lambda_=0.0))
    c.update(0.0, 0.0, still(0.01, torque=0.1))
    assert math.isnan(c.decoded_target_rad)
