"""The fit of the unstated settings to the four human-robot stiffnesses (soie explain)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from soie._errors import InputError
from soie.experiments.explain import (
    FLAT_RMS,
    FitOptions,
    choose_free,
    fit_settings,
)
from soie.experiments.explain_limits import noisy_cap, sharp_ratio
from soie.experiments.explain_model import (
    PRINT_TOLERANCE,
    SETTINGS,
    TARGETS,
    check_free,
    stiffness,
)
from soie.experiments.human_robot import robot_gains
from soie.experiments.human_robot_sim import HumanRobotSettings

#: A small fit: two least-squares starts, a six-particle swarm, five-point profiles.
SMALL = FitOptions(starts=2, particles=6, iterations=3, profile_points=5, max_nfev=80)


@pytest.mark.parametrize("reading", ["paper", "plant", "dyad"])
def test_table_i_stiffness_is_the_human_robot_experiments(reading: str) -> None:
    # Independent path: robot_gains searches each condition on its own (optimal_impedance);
    # the explain model searches the four as one batch. The same search, so 1e-6 Nm/rad
    # (far below the 0.005 Nm/rad print precision) allows only round-off.
    g = robot_gains(HumanRobotSettings(reading=reading))
    soie = g[g["controller"] == "SOIE"].set_index("condition")["stiffness_Nm_per_rad"]
    expected = soie.loc[["SN", "SS", "NS", "NN"]].to_numpy()
    # Table I's motor noise is 0 (the fit's box starts at 1e-3 Nm, tested below).
    assert np.allclose(stiffness({"motor_std_Nm": 0.0}, reading), expected, atol=1e-6)


def test_table_i_paper_values_are_the_issue_numbers() -> None:
    # The issue's numbers for the paper reading, printed to 2 decimals (half a unit: 0.005).
    assert np.allclose(stiffness(None, "paper"), [30.79, 23.96, 6.30, 8.95], atol=0.005)
    assert np.allclose(TARGETS, [40.93, 29.12, 8.74, 11.20])


def test_motor_floor_changes_no_stiffness_visibly() -> None:
    # The box starts at 1e-3 Nm instead of Table I's 0: the change must stay under the
    # 0.005 Nm/rad print precision (it is about 5e-4).
    d = stiffness({"motor_std_Nm": 0.0}) - stiffness()
    assert np.max(np.abs(d)) < PRINT_TOLERANCE / 5


def test_synthetic_targets_are_recovered() -> None:
    # Targets made by the model at known settings: the fit must reproduce them exactly (within
    # the print precision) and recover the settings. lambda* is resolved to ~1e-6 and the
    # least squares stops near ftol = 1e-8, so 1e-3 relative on each setting is a loose,
    # stated tolerance; a wrong model or a fit stuck at a start misses it by far.
    truth = {"effort_weight": 6.0, "haptic_noisy_deg": 4.5}
    targets = stiffness(truth)
    fit = fit_settings(tuple(truth), targets=targets, options=SMALL)
    assert fit.exact_fit
    for k, v in truth.items():
        assert fit.fitted[k] == pytest.approx(v, rel=1e-3)
    assert fit.identified == {"effort_weight": True, "haptic_noisy_deg": True}
    # The profiles are not flat and bottom out at the grid point nearest the truth (5
    # log-spaced points over each box: within one grid step of it).
    for k, p in fit.profiles.items():
        assert p["rise_rms"] > FLAT_RMS
        step = math.log10(p["grid"][1] / p["grid"][0])
        assert abs(math.log10(p["argmin"] / truth[k])) <= step


def test_fixed_settings_are_held_in_the_fit() -> None:
    # A fixed setting changes the targets' model: fitting R with the commented haptic means
    # held recovers the R that made targets at those means (1e-3 relative, as above).
    fixed = {"haptic_sharp_deg": 6.62, "haptic_noisy_deg": 8.63}
    targets = stiffness({**fixed, "effort_weight": 9.0})
    fit = fit_settings("effort_weight", targets=targets, fixed=fixed, options=SMALL, profiles=False)
    assert fit.exact_fit
    assert fit.fitted["effort_weight"] == pytest.approx(9.0, rel=1e-3)
    assert fit.values["haptic_noisy_deg"] == 8.63


def test_a_setting_the_targets_cannot_identify_is_flagged() -> None:
    # Scaling Q (both entries) and R together leaves the argmin unchanged, so the four
    # stiffnesses fix only the ratios R : Q[0,0] : Q[1,1]: the curvature check must find one
    # degenerate direction and call all three not identified, while the fit still reproduces
    # the targets and recovers the ratios (1e-3 relative, as above).
    truth = {"effort_weight": 6.0, "q_position": 1.5, "q_velocity": 0.015}
    fit = fit_settings(tuple(truth), targets=stiffness(truth), options=SMALL)
    assert fit.exact_fit
    assert fit.identified == dict.fromkeys(truth, False)
    assert fit.curvature["degenerate"] == 1
    assert fit.curvature["identifiable_combinations"]
    f = fit.fitted
    assert f["effort_weight"] / f["q_position"] == pytest.approx(6.0 / 1.5, rel=1e-3)
    assert f["q_velocity"] / f["q_position"] == pytest.approx(0.015 / 1.5, rel=1e-3)
    # Each profile has a ridge: more than one grid point (a factor 5.6 apart) at the minimum,
    # the others following inside their boxes.
    assert all(p["ridge_points"] >= 2 for p in fit.profiles.values())


def test_default_free_set_is_identified_and_not_redundant() -> None:
    c = choose_free("paper")
    assert 2 <= len(c["free"]) <= 3
    assert set(c["curvature"]["verdict"].values()) == {"identified"}
    assert not {"effort_weight", "q_position"} <= set(c["free"])
    # The ranking is sorted by the criterion it states.
    best = [r["min_singular_value"] for r in c["ranking"][str(len(c["free"]))]]
    assert best == sorted(best, reverse=True)


def test_sharp_closed_form_matches_the_model() -> None:
    # Closed form: f(SN)/f(SS) = (mu_N/mu_S)^2 whatever R is, f(k) = k (H + k)^3, when the mean
    # error dominates. The model's numerical lambda* (sensing variance and the transient
    # included) must agree within 3% over R in [1, 20] where neither stiffness is at a bound.
    want = (3.67 / 2.56) ** 2
    for r in (1.0, 4.02, 20.0):
        k = stiffness({"effort_weight": r})
        assert sharp_ratio(k[0], k[1])["F"] == pytest.approx(want, rel=0.03)
    s = sharp_ratio(40.93, 29.12)
    assert s["F"] == pytest.approx(40.93 * 58.25**3 / (29.12 * 46.44**3), rel=1e-12)
    h = s["implied_coupling_Nm_per_rad"]
    assert sharp_ratio(40.93, 29.12, h)["F"] == pytest.approx(want, rel=1e-9)


def test_noisy_robot_stays_near_the_zero_of_its_mean_error() -> None:
    # paper reading: lambda* of the noisy robot sits near or below k0 = H mu / nu, the zero of
    # the mean error (2% above it at the smallest R: the sensing variance); the printed NS and
    # NN are 38% and 24% above it.
    cap = noisy_cap(8.74, 11.20)
    for r in (0.1, 1.0, 4.02, 100.0):
        k = stiffness({"effort_weight": r})
        assert k[2] <= 1.02 * cap["cap_NS_Nm_per_rad"]
        assert k[3] <= 1.02 * cap["cap_NN_Nm_per_rad"]
    assert 8.74 > 1.3 * cap["cap_NS_Nm_per_rad"]
    assert cap["needed_sharp_deg"] == pytest.approx(8.74 * 7.01 / 17.32)


def test_check_free_rejects_bad_names() -> None:
    assert check_free("effort_weight, rho_s") == ("effort_weight", "rho_s")
    for bad in ("nope", "rho_s,rho_s", "", ",".join(list(SETTINGS)[:5])):
        with pytest.raises(InputError):
            check_free(bad)
    with pytest.raises(InputError):
        fit_settings("effort_weight", targets=[1.0, 2.0, 3.0])


def test_every_table_i_value_lies_in_its_box() -> None:
    for s in SETTINGS.values():
        assert 0 < s.low <= s.table_i <= s.high
        assert math.isfinite(s.high)
