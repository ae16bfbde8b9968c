"""Online adaptation in the two-handle simulation: settling, changes, seeds, bad inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from soie._errors import InputError
from soie.beyond.adapt import adaptation_map, settling_time, simulate_adaptation
from soie.control.adaptive import AdaptationSettings
from soie.impedance_map import ImpedanceMap
from soie.params import HUMAN_ROBOT_CONDITIONS


@pytest.fixture(scope="module")
def imap() -> ImpedanceMap:
    return adaptation_map()


def test_settling_time() -> None:
    t = np.arange(10) * 0.1
    v = np.array([5, 4, 3, 1.05, 0.95, 1.2, 1.0, 1.0, 1.0, 1.0])
    assert settling_time(t, v, 1.0) == pytest.approx(0.6)  # the last exit is at 0.5 s
    assert math.isnan(settling_time(t, np.full(10, 3.0), 1.0))


@pytest.mark.parametrize("name", list(HUMAN_ROBOT_CONDITIONS))
def test_adaptation_settles_on_the_human_robot_conditions(name: str, imap: ImpedanceMap) -> None:
    own, partner = HUMAN_ROBOT_CONDITIONS[name]
    r = simulate_adaptation(own, partner, seconds=8.0, seed=11, impedance=imap)
    off = r.lambda_offline_final
    assert abs(r.lambda_final - off) <= 0.1 * off  # the brief's 10 % band
    assert r.settling_s < 4.0  # warm-up 1 s, ~1 s of filter, < 1 s of rate limit
    d = r.to_dict()
    for key in ("lambda_final", "lambda_offline", "settling_s", "transient_cost"):
        assert key in d
    # The estimates are close to the truth (see the estimator tests for the error budget).
    assert d["own_bias_estimate_deg"] == pytest.approx(own, abs=0.05)
    assert d["partner_bias_estimate_deg"] == pytest.approx(partner, abs=0.05)


def test_adaptation_follows_a_partner_change(imap: ImpedanceMap) -> None:
    r = simulate_adaptation(
        0.0, 2.56, seconds=8.0, change_at_s=4.0, partner_bias_after_deg=3.67, impedance=imap
    )
    assert r.settling_after_change_s is not None and r.settling_after_change_s < 3.0
    assert abs(r.lambda_final - r.lambda_offline_final) <= 0.1 * r.lambda_offline_final


def test_adaptation_follows_an_own_change_with_the_target_reference(imap: ImpedanceMap) -> None:
    st = AdaptationSettings(reference="target")
    r = simulate_adaptation(
        0.0,
        3.67,
        seconds=8.0,
        change_at_s=4.0,
        own_bias_after_deg=7.01,
        impedance=imap,
        settings=st,
    )
    assert r.settling_after_change_s is not None and r.settling_after_change_s < 3.0
    assert abs(r.lambda_final - r.lambda_offline_final) <= 0.1 * r.lambda_offline_final


def test_start_reference_misreads_an_own_change(imap: ImpedanceMap) -> None:
    # The documented limitation: with the start-of-trial reference a later own-bias change
    # is read as a partner change (delta~_hat shifts by -7.01 deg).
    r = simulate_adaptation(
        0.0, 3.67, seconds=8.0, change_at_s=4.0, own_bias_after_deg=7.01, impedance=imap
    )
    assert r.partner_bias_estimate_deg[-1] == pytest.approx(3.67 - 7.01, abs=0.1)


def test_same_seed_same_trial(imap: ImpedanceMap) -> None:
    a = simulate_adaptation(7.01, 2.56, seconds=2.0, seed=3, impedance=imap)
    b = simulate_adaptation(7.01, 2.56, seconds=2.0, seed=3, impedance=imap)
    np.testing.assert_array_equal(a.lambda_adaptive, b.lambda_adaptive)
    np.testing.assert_array_equal(a.error_adaptive_deg, b.error_adaptive_deg)


def test_bad_inputs(imap: ImpedanceMap) -> None:
    with pytest.raises(InputError, match="change"):
        simulate_adaptation(0.0, 1.0, own_bias_after_deg=2.0, impedance=imap)
    with pytest.raises(InputError, match="inside the trial"):
        simulate_adaptation(0.0, 1.0, seconds=2.0, change_at_s=5.0, impedance=imap)
    with pytest.raises(InputError, match="seed"):
        simulate_adaptation(0.0, 1.0, seed=-1, impedance=imap)
    with pytest.raises(InputError, match="own bias must be finite"):
        simulate_adaptation(float("nan"), 1.0, impedance=imap)
    with pytest.raises(InputError, match="bias step must be > 0"):
        adaptation_map(step_deg=0.0)
