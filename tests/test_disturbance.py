"""The Gauss-Markov sensing disturbance: exact cost against Monte Carlo, limits, search."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import minimize_scalar

from soie import LinearAgent, NoiseModel, paper_defaults
from soie._errors import InputError
from soie.cost import cost_from_moments, exact_cost
from soie.disturbance import GaussMarkov
from soie.methods import MonteCarlo
from soie.moments import propagate
from soie.params import CostParams
from soie.readings import one_agent_noise
from soie.search import optimize_conditions

P = paper_defaults()
AGENT = LinearAgent.from_params(P.agent)


def _zoh(agent: LinearAgent, lam: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Phi = e^{Abar dt}, G = int_0^dt e^{Abar s} ds B, from scipy's expm (independent)."""
    Abar = agent.A - agent.B @ agent.H - lam * agent.B @ np.array([[1.0, agent.rho_s]])
    aug = np.zeros((3, 3))
    aug[:2, :2] = Abar * dt
    aug[:2, 2:] = agent.B * dt
    E = expm(aug)
    return E[:2, :2], E[:2, 2:]


def _mc_cost(
    *,
    lam: float,
    cost: CostParams,
    own_sign: float,
    bias: tuple[float, float],
    white_std: tuple[float, float],
    motor_std: float,
    gm_std: tuple[float, float],
    gm_tau: tuple[float, float],
    m0: np.ndarray,
    P0: np.ndarray,
    n_paths: int,
    rng: np.random.Generator,
) -> tuple[float, float]:
    """Mean Jbar over sampled paths and its standard error, written out step by step.

    The held torque is ``own_sign * L'_pos (delta_nu + nu_k + d_own_k) + H_pos (delta_mu +
    mu_k + d_partner_k) + zeta_k``; own_sign = -1 is the paper's eq_mean, +1 the plant's.
    """
    dt = cost.dt_s
    Phi, G = _zoh(AGENT, lam, dt)
    lp, hp = lam, float(AGENT.H[0, 0])
    a = np.exp(-dt / np.asarray(gm_tau))
    q = np.sqrt(1.0 - a**2) * np.asarray(gm_std)
    Q = np.diag([cost.q_position, cost.q_velocity])
    z = rng.multivariate_normal(m0, P0, size=n_paths) if np.any(P0) else np.tile(m0, (n_paths, 1))
    d = rng.standard_normal((n_paths, 2)) * np.asarray(gm_std)  # stationary start
    J = np.zeros(n_paths)
    for _ in range(cost.n_steps):
        w = rng.standard_normal((n_paths, 3))
        nu = bias[0] + white_std[0] * w[:, 0] + d[:, 0]
        mu = bias[1] + white_std[1] * w[:, 1] + d[:, 1]
        torque = own_sign * lp * nu + hp * mu + motor_std * w[:, 2]
        z = z @ Phi.T + torque[:, None] * G[:, 0]
        d = a * d + q * rng.standard_normal((n_paths, 2))
        J += np.einsum("pi,ij,pj->p", z, Q, z)
    J += cost.n_steps * cost.effort_weight * lam**2
    return float(J.mean()), float(J.std(ddof=1) / np.sqrt(n_paths))


CASES = [
    # (reading, own sigma, partner sigma): each channel alone, both readings for the own
    # channel (where the sign of L' differs), and both channels at once.
    ("paper", 1.5, 0.0),
    ("plant", 1.5, 0.0),
    ("paper", 0.0, 1.0),
    ("plant", 0.0, 1.0),
    ("paper", 1.0, 0.8),
    ("plant", 1.0, 0.8),
]


@pytest.mark.parametrize(("reading", "own_gm", "partner_gm"), CASES)
def test_exact_cost_matches_monte_carlo(reading: str, own_gm: float, partner_gm: float) -> None:
    cost = CostParams(horizon_s=3.0, dt_s=0.01)
    lam, bias, white, motor, tau = 0.15, (1.0, 2.0), (0.05, 0.05), 0.1, (0.3, 0.5)
    m0 = np.array([0.5, -2.0])
    P0 = np.array([[0.2, 0.01], [0.01, 0.5]])
    noise = NoiseModel.create(
        own_bias_deg=bias[0],
        own_std_deg=white[0],
        partner_bias_deg=bias[1],
        partner_std_deg=white[1],
        motor_std_Nm=motor,
    )
    noise = one_agent_noise(noise, reading)
    gm = GaussMarkov.create(
        own_std_deg=own_gm, own_tau_s=tau[0], partner_std_deg=partner_gm, partner_tau_s=tau[1]
    )
    exact = float(exact_cost(AGENT, noise, cost, lam, m0=m0, P0=P0, disturbance=gm)[()])
    # The one-agent noise of the plant reading has the own bias negated, so the MC's
    # +L' nu torque carries the same mean; the disturbance enters with +L' there.
    sign = -1.0 if reading == "paper" else 1.0
    mc, se = _mc_cost(
        lam=lam,
        cost=cost,
        own_sign=sign,
        bias=bias,
        white_std=white,
        motor_std=motor,
        gm_std=(own_gm, partner_gm),
        gm_tau=tau,
        m0=m0,
        P0=P0,
        n_paths=20_000,
        rng=np.random.default_rng(20240611),
    )
    # The MC mean is Gaussian to a good approximation with 20 000 paths: 4 SE is a
    # two-sided false alarm rate of 6e-5 per case.
    assert abs(exact - mc) < 4.0 * se, (exact, mc, se)
    # The test has power: the disturbance's share of the cost is many SE.
    white_only = float(exact_cost(AGENT, noise, cost, lam, m0=m0, P0=P0)[()])
    assert abs(exact - white_only) > 20.0 * se


def test_sign_of_a_channel_does_not_change_the_moments_of_z() -> None:
    # -L' or +L' on d_own flips only cov(z, d); the paper and plant readings with zero own
    # bias are the same noise, so their costs with a disturbance are the same bits.
    noise = NoiseModel.create(own_bias_deg=0.0, partner_bias_deg=2.0)
    gm = GaussMarkov.create(own_std_deg=1.0, partner_std_deg=0.5)
    lam = np.linspace(0.0, 1.0, 5)
    a = exact_cost(AGENT, one_agent_noise(noise, "paper"), P.cost, lam, disturbance=gm)
    b = exact_cost(AGENT, one_agent_noise(noise, "plant"), P.cost, lam, disturbance=gm)
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize(("own_gm", "partner_gm"), [(1.2, 0.0), (0.0, 0.7), (0.9, 0.6)])
def test_short_tau_is_white_noise_of_the_same_std(own_gm: float, partner_gm: float) -> None:
    # tau = 1e-6 s << dt = 0.01 s: a = exp(-1e4) = 0 in floating point, so d_k are
    # independent N(0, sigma^2) held over each step, exactly the white noise with
    # variance sigma_white^2 + sigma^2. Only rounding in the larger T separates them:
    # rtol 1e-10 (seen: ~3e-14).
    noise = NoiseModel.create(own_bias_deg=1.0, partner_bias_deg=2.0, motor_std_Nm=0.1)
    gm = GaussMarkov.create(
        own_std_deg=own_gm, own_tau_s=1e-6, partner_std_deg=partner_gm, partner_tau_s=1e-6
    )
    white = NoiseModel.create(
        own_bias_deg=1.0,
        own_std_deg=np.hypot(0.05, own_gm),
        partner_bias_deg=2.0,
        partner_std_deg=np.hypot(0.05, partner_gm),
        motor_std_Nm=0.1,
    )
    lam = np.array([0.0, 0.05, 0.3, 1.0])
    np.testing.assert_allclose(
        exact_cost(AGENT, noise, P.cost, lam, disturbance=gm),
        exact_cost(AGENT, white, P.cost, lam),
        rtol=1e-10,
    )


def test_zero_std_is_the_white_noise_cost() -> None:
    noise = NoiseModel.create(own_bias_deg=1.0, partner_bias_deg=2.0)
    lam = np.linspace(0.0, 1.0, 7)
    today = exact_cost(AGENT, noise, P.cost, lam)
    zero = GaussMarkov.create(own_std_deg=0.0, partner_std_deg=0.0, own_tau_s=0.1)
    # Zero everywhere: the white-noise path itself, the same bits.
    np.testing.assert_array_equal(exact_cost(AGENT, noise, P.cost, lam, disturbance=zero), today)
    # Zero in one condition of a batch that has a disturbance in another: the augmented
    # path, whose d states stay exactly 0. The same one-joint step and closed form in
    # another arrangement (rounding only, rtol 1e-12), and within the closed form's rtol
    # 1e-10 of the doubling (tests/test_power_sums.py).
    mixed = GaussMarkov.create(own_std_deg=np.array([[0.0], [1.0]])[:, None, :])
    both = exact_cost(AGENT, noise, P.cost, lam, disturbance=mixed)
    assert both.shape == (2, 7)
    np.testing.assert_allclose(both[0], today, rtol=1e-12)
    doubling = exact_cost(AGENT, noise, P.cost, lam, solver="doubling")
    np.testing.assert_allclose(both[0], doubling, rtol=1e-10)
    # At lambda = 0 the own channel does not reach the torque (L' = 0); above, it adds.
    assert both[1][0] == pytest.approx(today[0], rel=1e-12)
    assert np.all(both[1][1:] > today[1:])


def test_propagate_with_disturbance_sums_to_the_exact_cost() -> None:
    noise = NoiseModel.create(own_bias_deg=1.0, partner_bias_deg=2.0)
    gm = GaussMarkov.create(own_std_deg=1.0, partner_std_deg=0.5, own_tau_s=0.2)
    lam = np.array([0.05, 0.4])
    mo = propagate(AGENT, noise, lam, dt_s=P.cost.dt_s, n_steps=P.cost.n_steps, disturbance=gm)
    assert mo.mean.shape == (2, P.cost.n_steps + 1, 2)
    # The mean does not see the zero-mean disturbance.
    plain = propagate(AGENT, noise, lam, dt_s=P.cost.dt_s, n_steps=P.cost.n_steps)
    np.testing.assert_allclose(mo.mean, plain.mean, rtol=1e-12, atol=1e-12)
    # Step-by-step sum vs doubling: the same quantities in another order, rtol 1e-10.
    np.testing.assert_allclose(
        cost_from_moments(mo.mean, mo.cov, lam, P.cost),
        exact_cost(AGENT, noise, P.cost, lam, disturbance=gm),
        rtol=1e-10,
    )


def test_coefficients_and_validation() -> None:
    gm = GaussMarkov.create(own_std_deg=2.0, own_tau_s=0.4, partner_std_deg=0.5, partner_tau_s=1.0)
    a_o, a_p, q_o, q_p = gm.coefficients(0.01)
    assert float(a_o[0]) == pytest.approx(np.exp(-0.025), rel=1e-15)
    assert float(q_o[0]) == pytest.approx(2.0 * np.sqrt(1.0 - np.exp(-0.05)), rel=1e-12)
    # Stationarity: a^2 sigma^2 + q^2 = sigma^2.
    assert float(a_p[0] ** 2 * 0.25 + q_p[0] ** 2) == pytest.approx(0.25, rel=1e-14)
    for bad in (
        {"own_std_deg": -1.0},
        {"partner_tau_s": 0.0},
        {"own_tau_s": -0.1},
        {"partner_std_deg": np.nan},
    ):
        with pytest.raises(InputError):
            GaussMarkov.create(**bad)
    assert GaussMarkov.create().is_zero
    np.testing.assert_array_equal(gm.scaled(0.5).own_std_deg, [1.0])


def test_optimum_with_disturbance_is_the_argmin_of_the_exact_cost() -> None:
    own = np.array([0.0, 2.56, 3.67])
    partner = np.array([3.67, 3.67, 2.56])
    noise = NoiseModel.create(own_bias_deg=own[:, None], partner_bias_deg=partner[:, None])
    gm = GaussMarkov.create(
        own_std_deg=np.array([[1.0], [0.5], [0.0]]),
        partner_std_deg=np.array([[0.0], [0.8], [1.5]]),
        own_tau_s=0.4,
        partner_tau_s=0.3,
    )
    res = optimize_conditions(AGENT, noise, P.cost, disturbance=gm)
    fine = np.linspace(0.0, 1.0, 2001)
    for c in range(3):
        nz = NoiseModel.create(own_bias_deg=own[c], partner_bias_deg=partner[c])
        gc = GaussMarkov.create(
            own_std_deg=gm.own_std_deg[c],
            partner_std_deg=gm.partner_std_deg[c],
            own_tau_s=0.4,
            partner_tau_s=0.3,
        )
        grid_cost = exact_cost(AGENT, nz, P.cost, fine, disturbance=gc)
        k = int(np.argmin(grid_cost))
        # The brute-force argmin is within one spacing (5e-4) of the true minimiser.
        assert abs(res.lam[c] - fine[k]) <= 5e-4 + 1e-12
        lo, hi = fine[max(k - 2, 0)], fine[min(k + 2, fine.size - 1)]
        ref = minimize_scalar(
            lambda x, nz=nz, gc=gc: float(exact_cost(AGENT, nz, P.cost, x, disturbance=gc)[()]),
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": 1e-9},
        )
        # The search resolves 1e-4 by its zooms and polishes by a parabola: 1e-6.
        assert res.lam[c] == pytest.approx(ref.x, abs=1e-6)
        assert res.cost[c] == pytest.approx(ref.fun, rel=1e-9)


def test_search_with_zero_disturbance_keeps_its_bits() -> None:
    noise = NoiseModel.create(own_bias_deg=np.array([[0.0], [2.56]]), partner_bias_deg=3.67)
    a = optimize_conditions(AGENT, noise, P.cost)
    b = optimize_conditions(AGENT, noise, P.cost, disturbance=GaussMarkov.create())
    np.testing.assert_array_equal(a.lam, b.lam)
    np.testing.assert_array_equal(a.grid_cost, b.grid_cost)
    with pytest.raises(InputError):
        optimize_conditions(
            AGENT, noise, P.cost, method=MonteCarlo(n_paths=2), disturbance=GaussMarkov.create()
        )


def test_cost_scales_quadratically_with_all_noise_amplitudes() -> None:
    # The identity soie_lambda's R-scaling rests on: zero initial state, all noise
    # (biases, white and Gauss-Markov stds) times s gives the error part times s^2.
    s = 0.6
    cost = replace(P.cost, effort_weight=0.0)
    noise = NoiseModel.create(own_bias_deg=1.0, partner_bias_deg=2.0, motor_std_Nm=0.2)
    scaled = NoiseModel.create(
        own_bias_deg=s,
        own_std_deg=0.05 * s,
        partner_bias_deg=2 * s,
        partner_std_deg=0.05 * s,
        motor_std_Nm=0.2 * s,
    )
    gm = GaussMarkov.create(own_std_deg=1.0, partner_std_deg=0.5)
    lam = np.array([0.1, 0.5])
    np.testing.assert_allclose(
        exact_cost(AGENT, scaled, cost, lam, disturbance=gm.scaled(s)),
        s**2 * exact_cost(AGENT, noise, cost, lam, disturbance=gm),
        rtol=1e-12,
    )
