"""Tests for soie.fit.human_human: the search box, its coordinates and the swarm fit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from soie._errors import InputError
from soie.fit.human_human import FitBounds, Predictor, fit_hyper, fit_parameters, parse_free
from soie.fit.results import FitTargets

TRUTH = np.array([2.56, 3.67, 4.02])


def residuals(h: np.ndarray) -> np.ndarray:
    """A model with the SOIE structure: two ratios d / sqrt(R) and the overall scale d."""
    ratio = h[:, :2] / np.sqrt(h[:, 2:3]) - TRUTH[:2] / math.sqrt(TRUTH[2])
    scale = h[:, :2] - TRUTH[:2]
    return np.concatenate([ratio, 0.1 * scale], axis=1)


def test_search_coordinates_map_back_to_the_hyper_parameters() -> None:
    b = FitBounds()
    x = np.array([np.log10(2.56 / 2.0), np.log10(3.67 / 2.0), np.log10(4.0)])
    np.testing.assert_allclose(b.to_hyper(x), [2.56, 3.67, 4.0], rtol=1e-12)
    lo, hi = b.box()
    # The box's corners cover every bias and R of the bounds, and map back inside them.
    h = b.to_hyper(np.stack([lo, hi]))
    assert np.all(h[:, 0] >= 0.05) and np.all(h[:, 0] <= 10.0)
    assert np.all(h[:, 2] >= 0.1) and np.all(h[:, 2] <= 100.0)


def test_bad_bounds_raise() -> None:
    with pytest.raises(InputError, match="bounds of effort_weight"):
        FitBounds(effort_weight=(1.0, 1.0))
    with pytest.raises(InputError, match="bounds of sharp_bias_deg"):
        FitBounds(sharp_bias_deg=(0.0, 1.0))


def test_fit_recovers_a_known_minimum_and_polish_helps() -> None:
    """Self-consistency: the residuals are zero at TRUTH by construction."""
    fit = fit_hyper(residuals, seed=0, n_particles=12, n_iter=25)
    # Least squares from the swarm's best point reaches the exact zero of the residuals.
    np.testing.assert_allclose(fit.hyper.as_array(), TRUTH, rtol=1e-6)
    assert fit.polished and fit.objective < 1e-12
    swarm = fit_hyper(residuals, seed=0, n_particles=12, n_iter=25, polish=False)
    assert not swarm.polished and swarm.objective == swarm.swarm.fun >= fit.objective
    # The same seed gives the same swarm.
    again = fit_hyper(residuals, seed=0, n_particles=12, n_iter=25, polish=False)
    assert again.hyper == swarm.hyper


def test_swarm_trace_is_non_increasing_and_deterministic() -> None:
    a = fit_hyper(residuals, seed=5, n_particles=8, n_iter=15, polish=False).swarm
    b = fit_hyper(residuals, seed=5, n_particles=8, n_iter=15, polish=False).swarm
    assert a.history.size == a.n_iter + 1 and np.all(np.diff(a.history) <= 0)
    assert a.history[-1] == a.fun
    np.testing.assert_array_equal(a.history, b.history)  # same seed, same bits


def test_parse_free() -> None:
    assert parse_free("effort_weight, kappa") == ("effort_weight", "stiffness_gain_per_rad")
    with pytest.raises(InputError, match="unknown parameter 'bogus'"):
        parse_free("bogus")
    with pytest.raises(InputError, match="twice"):
        parse_free("R,effort_weight")


# -------------------------------------------------------------- the generic fitter


def _closed_form(slope: float) -> Predictor:
    """A closed-form model over (R, kappa) with the structure of the human model.

    lambda = (d / sqrt(R)) ** slope per condition (d: four fixed biases, deg), cocontraction
    ``lambda * 57.3 / kappa`` and error ``d / (1 + lambda)``; independent of soie's SOIE
    optimisation, so the fitter and the Hessian are checked against known algebra.
    """
    d = np.array([2.0, 3.0, 4.0, 5.0])

    def predict(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, kappa = theta[:, 0:1], theta[:, 1:2]
        lam = (d / np.sqrt(r)) ** slope
        return lam * 57.29577951308232 / kappa, d / (1.0 + lam)

    return predict


def _targets(predict: Predictor, truth: np.ndarray) -> FitTargets:
    coc, err = predict(truth[None, :])
    return FitTargets(coc[0], err[0], 0.1, 0.05)


def test_generic_fitter_recovers_r_and_kappa_on_closed_form_data() -> None:
    predict = _closed_form(1.0)
    truth = np.array([4.0, 12.0])
    fit = fit_parameters(
        predict,
        _targets(predict, truth),
        ["effort_weight", "stiffness_gain_per_rad"],
        seed=1,
        n_particles=10,
        n_iter=20,
        n_seeds=2,
        profile_points=13,
    )
    # Exact data, polished by least squares to its zero: 1e-6 relative is far above the
    # solver's tolerance on this smooth, well-conditioned problem.
    np.testing.assert_allclose(fit.theta(), truth, rtol=1e-6)
    assert fit.polished.objective <= fit.swarm.objective
    ident = fit.identifiability
    assert ident is not None
    # With both measures the error fixes lambda, hence R, and then cocontraction fixes
    # kappa: both identified, by the computed criterion.
    assert ident["verdict"] == {
        "effort_weight": "identified",
        "stiffness_gain_per_rad": "identified",
    }
    # Profile minimum at the fit within one grid step (in log10).
    for name, pr in ident["profiles"].items():
        assert pr["kind"] == "slice"  # nothing else free to re-optimise
        step = pr["log10_step"]
        assert abs(np.log10(pr["argmin"]) - np.log10(fit.values[name])) <= step + 1e-12


def test_degenerate_direction_is_flagged_from_cocontraction_alone() -> None:
    # From the cocontraction alone, lambda / kappa = d R^(-1/2) / kappa: the direction
    # ln R = -2 ln kappa leaves it unchanged, so R and kappa are not identified separately and
    # kappa * sqrt(R) (effort_weight / kappa^-2) is what the data fix.
    predict = _closed_form(1.0)
    truth = np.array([4.0, 12.0])
    fit = fit_parameters(
        predict,
        _targets(predict, truth),
        ["effort_weight", "stiffness_gain_per_rad"],
        seed=0,
        n_particles=10,
        n_iter=20,
        n_seeds=1,
        profile_points=5,
    )
    ident = fit.identifiability
    assert ident is not None
    coc = next(
        a
        for a in ident["analyses"]
        if a["measures"] == "cocontraction" and len(a["parameters"]) == 2
    )
    assert coc["degenerate"] == 1
    assert set(coc["verdict"].values()) == {"not identified"}
    v = np.asarray(coc["eigenvectors"][0])  # the smallest eigenvalue's
    # d ln(coc) = -1/2 d ln R - d ln kappa = 0 along v: v proportional to (2, -1) / sqrt(5).
    # Central differences of step h in ln p are off by O(h^2 / 8) ~ 1e-5 relative for these
    # exponentials (sinh(h/2)/h vs sinh(h)/h): 1e-4 covers it.
    np.testing.assert_allclose(np.abs(v), np.array([2.0, 1.0]) / np.sqrt(5.0), atol=1e-4)
    assert v[0] * v[1] < 0
    # What the cocontraction fixes instead: kappa sqrt(R), constant along v.
    assert coc["identifiable_combinations"] == ["stiffness_gain_per_rad / effort_weight^-0.5"]
    # With the error means too the pair is identified (the verdict of the fit's free set).
    assert set(ident["verdict"].values()) == {"identified"}
