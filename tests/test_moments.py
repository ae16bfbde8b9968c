"""Exact moments against independent computations (scipy)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from soie import LinearAgent, NoiseModel, paper_defaults, propagate, steady_state
from soie.moments import discrete_step, expm_batched

AGENT = LinearAgent.from_params(paper_defaults().agent)
NOISE = NoiseModel.create(own_bias_deg=7.01, partner_bias_deg=2.56)


def test_batched_expm_matches_scipy() -> None:
    rng = np.random.default_rng(1)
    X = rng.normal(size=(40, 4, 4)) * rng.uniform(0.01, 8, size=(40, 1, 1))
    ref = np.stack([scipy.linalg.expm(x) for x in X])
    # Relative to the size of the result: Taylor-18 after scaling has truncation ~1e-23;
    # the squarings amplify rounding to ~1e-13 for norms up to ~30.
    err = np.max(np.abs(expm_batched(X) - ref), axis=(1, 2)) / np.max(np.abs(ref), axis=(1, 2))
    assert np.max(err) < 1e-11


def test_one_step_map_matches_fine_integration() -> None:
    # Phi z0 + G s is the solution at dt of z' = Abar z + B s with s held: integrate it.
    lam = 0.37
    dt = 0.01
    Phi, G = discrete_step(AGENT, lam, dt)
    Abar = AGENT.closed_loop(lam)
    for z0, s in [((1.0, 0.0), 0.0), ((0.0, 1.0), 0.0), ((0.0, 0.0), 1.0), ((0.3, -2.0), 0.7)]:
        sol = scipy.integrate.solve_ivp(
            lambda t, z, s=s: Abar @ z + AGENT.B[:, 0] * s,
            (0, dt),
            z0,
            rtol=1e-12,
            atol=1e-12,
            method="DOP853",
        )
        exact = Phi @ np.asarray(z0) + G[:, 0] * s
        # DOP853 at rtol 1e-12: agreement to ~1e-10 of the state's scale.
        np.testing.assert_allclose(
            exact, sol.y[:, -1], rtol=1e-9, atol=1e-9 * (1 + abs(s) * G.max())
        )


def test_mean_matches_solve_ivp_of_the_continuous_mean_ode() -> None:
    # With constant biases the held input is constant, so the ZOH map is exact for eq_mean:
    # dm/dt = Abar m - B L' delta_nu + B H delta_mu.
    lam = 0.11
    cost = paper_defaults().cost
    mo = propagate(AGENT, NOISE, lam, dt_s=cost.dt_s, n_steps=500)
    Abar = AGENT.closed_loop(lam)
    s_mean, _ = NOISE.torque_moments(AGENT, lam)
    drive = AGENT.B @ s_mean
    sol = scipy.integrate.solve_ivp(
        lambda t, m: Abar @ m + drive,
        (0, 5.0),
        [0.0, 0.0],
        t_eval=mo.time_s,
        rtol=1e-11,
        atol=1e-11,
        method="DOP853",
    )
    # Tight ODE tolerances: the two agree to ~1e-8 deg over 5 s (500 steps).
    np.testing.assert_allclose(mo.mean[:, 0], sol.y[0], atol=1e-7)
    np.testing.assert_allclose(mo.mean[:, 1], sol.y[1], atol=1e-5)


def test_steady_state_matches_scipy_discrete_lyapunov_and_long_propagation() -> None:
    lam = np.array([0.05, 0.11, 0.5, 1.0])
    dt = 0.01
    ss = steady_state(AGENT, NOISE, lam, dt_s=dt)
    assert ss.stable.all()
    Phi, G = discrete_step(AGENT, lam, dt)
    _, s_cov = NOISE.torque_moments(AGENT, lam)
    for i in range(lam.size):
        W = G[i] @ s_cov[i] @ G[i].T
        ref = scipy.linalg.solve_discrete_lyapunov(Phi[i], W)
        # Both are direct solves of the same 4x4 system: agree to rounding.
        np.testing.assert_allclose(ss.cov[i], ref, rtol=1e-8, atol=1e-14)
    # A long horizon of the one-step map converges to it (slowest decay: lambda = 0.05,
    # |eig(Phi)|^N with N = 20000 is ~1e-10).
    mo = propagate(AGENT, NOISE, lam, dt_s=dt, n_steps=20000)
    np.testing.assert_allclose(mo.cov[:, -1], ss.cov, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(mo.mean[:, -1], ss.mean, rtol=1e-6, atol=1e-9)


def test_steady_error_closed_form_with_no_intrinsic_impedance() -> None:
    # SPEC §2: with K = D = 0 the steady error is (h delta_mu - l delta_nu)/(h + l).
    lam = np.linspace(0.02, 1.0, 9)
    h = 17.32 * np.pi / 180
    ss = steady_state(AGENT, NOISE, lam, dt_s=0.01)
    expected = (h * 2.56 - lam * 7.01) / (h + lam)
    np.testing.assert_allclose(ss.mean[:, 0], expected, rtol=1e-10)


def test_undamped_loop_has_no_steady_state() -> None:
    ss = steady_state(AGENT, NOISE, 0.0, dt_s=0.01)
    assert not ss.stable[()]
    assert np.isnan(ss.cov).all()


@pytest.mark.parametrize("lam", [0.0, 0.25, 0.9])
def test_covariance_step_is_the_held_noise_covariance(lam: float) -> None:
    # One step from P = 0: P1 = G Var(s) G' exactly (the held torque is the only noise).
    mo = propagate(AGENT, NOISE, lam, dt_s=0.01, n_steps=1)
    _, G = discrete_step(AGENT, lam, 0.01)
    _, V = NOISE.torque_moments(AGENT, lam)
    np.testing.assert_allclose(mo.cov[1], G @ V @ G.T, rtol=1e-14)
