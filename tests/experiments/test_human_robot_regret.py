"""The sampled reading's regret with simulated participants (a small cohort)."""

from __future__ import annotations

import math

import pytest

from soie._errors import InputError
from soie.experiments.human_robot_regret import run_sampled_regret


@pytest.fixture(scope="module")
def small() -> dict:
    """2 participants, 3 constant lambdas (about 15 s)."""
    return run_sampled_regret(participants=2, seed=0, grid=(0.0, 0.2, 0.3))


def test_regret_is_against_the_best_constant_lambda(small: dict) -> None:
    conds = small["conditions"]
    assert set(conds) == {"SN", "SS", "NS", "NN"}
    for v in conds.values():
        assert v["trials"] == 20  # 2 participants x 10 SOIE trials of the condition
        grid = v["grid_cost"]
        best = min(grid, key=grid.__getitem__)
        assert v["best_lambda"] == pytest.approx(best) and v["cost_best"] == grid[best]
        assert v["regret"] == pytest.approx((v["cost_star"] - v["cost_best"]) / v["cost_star"])
        assert math.isfinite(v["regret_se"]) and v["regret_se"] >= 0
    # Common random numbers: where the sampled lambda* is a grid point (0 at NS and NN, the
    # robot with the 7.01 deg bias free-rides), its trials are the grid's trials, bit for bit.
    for c in ("NS", "NN"):
        assert conds[c]["lambda_star"] == 0.0
        assert conds[c]["grid_cost"][0.0] == conds[c]["cost_star"]
    assert small["worst_regret"] == max(v["regret"] for v in conds.values())


def test_bad_input() -> None:
    with pytest.raises(InputError):
        run_sampled_regret(participants=0)
    with pytest.raises(InputError):
        run_sampled_regret(participants=1, grid=(-1.0,))
