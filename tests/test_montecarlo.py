"""The paper's Monte Carlo: converges to the exact moments; seeded and bit-reproducible."""

from __future__ import annotations

import numpy as np
import pytest

from soie import (
    InputError,
    LinearAgent,
    MonteCarlo,
    NoiseModel,
    exact_cost,
    monte_carlo,
    optimal_impedance,
    paper_defaults,
)
from soie.params import HUMAN_ROBOT_CONDITIONS

P = paper_defaults()
AGENT = LinearAgent.from_params(P.agent)
NOISE = NoiseModel.create(own_bias_deg=7.01, partner_bias_deg=2.56)


def test_500_paths_within_4_standard_errors_of_exact() -> None:
    lam = np.array([0.05, 0.11, 0.3, 0.8])
    mc = monte_carlo(AGENT, NOISE, P.cost, lam, n_paths=500, seed=12345)
    exact = exact_cost(AGENT, NOISE, P.cost, lam)
    # 4 standard errors: a fixed seed, so this either always passes or always fails;
    # a correct estimator fails it with probability ~6e-5 per lambda.
    assert np.all(np.abs(mc.cost - exact) < 4 * mc.cost_se)


def test_error_shrinks_as_one_over_sqrt_m() -> None:
    lam = 0.11
    exact = exact_cost(AGENT, NOISE, P.cost, lam)[()]
    se = {}
    err = {}
    for m in (500, 2000, 8000):
        r = monte_carlo(AGENT, NOISE, P.cost, lam, n_paths=m, seed=7)
        se[m] = r.cost_se[()]
        err[m] = abs(r.cost[()] - exact)
        assert err[m] < 4 * se[m]  # as above, per M
    # The standard error scales as 1/sqrt(M): 8000/500 = 16 paths ratio -> SE ratio 4.
    # The SE estimate itself has ~3 % relative noise at M = 500, hence 15 % slack.
    assert se[500] / se[8000] == pytest.approx(4.0, rel=0.15)
    assert se[500] / se[2000] == pytest.approx(2.0, rel=0.15)


def test_monte_carlo_moments_agree_with_exact() -> None:
    from soie import propagate

    lam = 0.2
    r = monte_carlo(AGENT, NOISE, P.cost, lam, n_paths=2000, seed=3, return_moments=True)
    assert r.moments is not None
    ex = propagate(AGENT, NOISE, lam, dt_s=P.cost.dt_s, n_steps=P.cost.n_steps)
    # The mean is deterministic up to the noise average: SE of the mean position is
    # sqrt(P_pos / M); 5 SE bound over all 2000 steps (max over correlated steps).
    sd = np.sqrt(ex.cov[1:, 0, 0] / 2000)
    assert np.max(np.abs(r.moments.mean[1:, 0] - ex.mean[1:, 0]) / sd) < 5
    # Variance: relative SE of a variance estimate is sqrt(2/M) ~ 3.2 %: 5 SE ~ 16 %.
    np.testing.assert_allclose(r.moments.cov[200:, 0, 0], ex.cov[200:, 0, 0], rtol=0.16)


def test_same_seed_same_bits_and_other_seed_differs() -> None:
    lam = np.linspace(0, 1, 5)
    a = monte_carlo(AGENT, NOISE, P.cost, lam, n_paths=64, seed=99)
    b = monte_carlo(AGENT, NOISE, P.cost, lam, n_paths=64, seed=99)
    c = monte_carlo(AGENT, NOISE, P.cost, lam, n_paths=64, seed=100)
    assert a.cost.tobytes() == b.cost.tobytes()
    assert a.cost_se.tobytes() == b.cost_se.tobytes()
    assert not np.array_equal(a.cost, c.cost)


def test_common_random_numbers_across_the_lambda_batch() -> None:
    # One lambda alone sees the same draws as inside a batch: same value to rounding.
    lam = np.array([0.1, 0.2, 0.3])
    batch = monte_carlo(AGENT, NOISE, P.cost, lam, n_paths=50, seed=5)
    alone = monte_carlo(AGENT, NOISE, P.cost, 0.2, n_paths=50, seed=5)
    assert alone.cost[()] == pytest.approx(batch.cost[1], rel=1e-12)


def test_euler_at_the_papers_step_diverges_and_at_1ms_is_labelled() -> None:
    lam = np.array([0.0, 0.11])
    euler10 = monte_carlo(AGENT, NOISE, P.cost, lam, n_paths=20, seed=1, scheme="euler", substeps=1)
    # SPEC §2: explicit Euler at 0.01 s has spectral radius ~1.10 per step: 1.1^2000 overflows.
    assert not np.all(np.isfinite(euler10.cost)) or np.all(euler10.cost > 1e30)
    euler1 = monte_carlo(
        AGENT, NOISE, P.cost, lam, n_paths=200, seed=1, scheme="euler", substeps=10
    )
    exact = exact_cost(AGENT, NOISE, P.cost, lam)
    assert euler1.scheme == "euler" and euler1.substeps == 10
    # At 1 ms Euler is stable for lambda > 0 (radius < 1) and finite, but it is biased: it
    # adds h^2 omega^2 to the squared step gain, which removes ~20 % of the light damping
    # at lambda = 0.11 (zeta ~ 0.07), so the cost is off by far more than the sampling
    # error. At lambda = 0 it grows (radius 1.001 per step, SPEC §2).
    assert np.isfinite(euler1.cost[1])
    assert abs(euler1.cost[1] - exact[1]) > 10 * euler1.cost_se[1]
    assert euler1.cost[0] > 10 * exact[0]


def test_bad_arguments() -> None:
    with pytest.raises(InputError, match="unknown Monte Carlo scheme"):
        monte_carlo(AGENT, NOISE, P.cost, 0.1, scheme="rk4")
    with pytest.raises(InputError, match="integer >= 2"):
        monte_carlo(AGENT, NOISE, P.cost, 0.1, n_paths=1)
    with pytest.raises(InputError, match="--paths"):
        MonteCarlo(n_paths=0)


@pytest.mark.parametrize("condition", list(HUMAN_ROBOT_CONDITIONS))
def test_500_path_optimum_within_002_of_exact(condition: str) -> None:
    nu, mu = HUMAN_ROBOT_CONDITIONS[condition]
    params = P.with_(own_bias_deg=nu, partner_bias_deg=mu)
    exact = optimal_impedance(params)
    mc = optimal_impedance(params, method=MonteCarlo(n_paths=500, seed=2024))
    # The bound: 0.02 in lambda (~1.1 Nm/rad).
    assert abs(mc.lambda_ - exact.lambda_) < 0.02
    assert mc.method == "montecarlo"
