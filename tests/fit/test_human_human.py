"""Tests for soie.fit.human_human: the search box, its coordinates and the swarm fit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from soie._errors import InputError
from soie.fit.human_human import FitBounds, fit_hyper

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
    fit = fit_hyper(residuals, seed=0, n_particles=12, n_iter=25)
    # Least squares from the swarm's best point reaches the exact zero of the residuals.
    np.testing.assert_allclose(fit.hyper.as_array(), TRUTH, rtol=1e-6)
    assert fit.polished and fit.objective < 1e-12
    swarm = fit_hyper(residuals, seed=0, n_particles=12, n_iter=25, polish=False)
    assert not swarm.polished and swarm.objective == swarm.swarm.fun >= fit.objective
    # The same seed gives the same swarm.
    again = fit_hyper(residuals, seed=0, n_particles=12, n_iter=25, polish=False)
    assert again.hyper == swarm.hyper
