"""Time-varying impedance: exactness of the recursion, the adjoint gradient, the optimum."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import ArrayLike
from scipy.linalg import expm, expm_frechet

from soie._errors import InputError
from soie.beyond.schedule import (
    IMPROVEMENT_RTOL,
    Schedule,
    discrete_step_derivative,
    interpolation_matrix,
    knot_grid,
    optimal_schedule,
    stage_costs,
    time_varying_cost,
)
from soie.cost import exact_cost
from soie.model import LinearAgent, NoiseModel
from soie.params import HUMAN_ROBOT_CONDITIONS, CostParams, SOIEParams, paper_defaults
from soie.search import optimize_conditions

SHORT = CostParams(horizon_s=1.0)  # 100 steps: covers the transient, keeps tests fast


def setup(own: float = 7.01, partner: float = 2.56, cost: CostParams = SHORT):
    p = paper_defaults().with_(own_bias_deg=own, partner_bias_deg=partner, motor_std_Nm=0.02)
    return LinearAgent.from_params(p.agent), NoiseModel.from_params(p.noise), cost


def test_constant_schedule_equals_exact_cost() -> None:
    agent, noise, cost = setup(cost=CostParams())
    for lam, m0 in ((0.11, None), (0.6, [3.0, -10.0])):
        J, _ = time_varying_cost(agent, noise, cost, np.full(cost.n_steps, lam), m0=m0)
        # A step loop against the doubling closed form over 2000 steps: rounding only.
        assert J == pytest.approx(float(exact_cost(agent, noise, cost, lam, m0=m0)), rel=1e-10)


def test_frechet_derivative_matches_scipy() -> None:
    agent, _, _ = setup()
    lam, dt = 0.37, 0.01
    dPhi, dG = discrete_step_derivative(agent, np.array([[lam]]), dt)
    Abar = agent.closed_loop(lam)  # (2, 2) for a scalar lambda
    X = np.zeros((3, 3))
    X[:2, :2] = Abar * dt
    X[:2, 2:] = agent.B * dt
    E = np.zeros((3, 3))
    E[:2, :2] = -agent.B @ agent.gain(np.ones(1)) * dt  # dAbar/dlambda dt
    _, L = expm_frechet(X, E)
    # Two implementations of the same Fréchet derivative (Taylor vs Pade): ~1e-13 relative.
    np.testing.assert_allclose(dPhi[0], L[:2, :2], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(dG[0], L[:2, 2:], rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("m0", [None, [4.0, 0.0]])
def test_adjoint_gradient_matches_finite_differences(m0: list[float] | None) -> None:
    agent, noise, cost = setup()
    rng = np.random.default_rng(7)
    lam = 0.05 + 0.9 * rng.random(cost.n_steps)
    J, grad = time_varying_cost(agent, noise, cost, lam, m0=m0, gradient=True)
    assert grad is not None
    h = 1e-6
    for k in (0, 1, 17, 50, cost.n_steps - 1):
        e = np.zeros_like(lam)
        e[k] = h
        fd = (
            time_varying_cost(agent, noise, cost, lam + e, m0=m0)[0]
            - time_varying_cost(agent, noise, cost, lam - e, m0=m0)[0]
        ) / (2 * h)
        # Central differences: truncation ~h^2 J''' and rounding ~1e-16 J / h ~ 1e-9 of the
        # gradient's scale; 1e-6 relative (with an absolute floor) leaves room for both.
        assert grad[k] == pytest.approx(fd, rel=1e-6, abs=1e-6 * max(1.0, abs(J)))


def test_knot_gradient_through_interpolation() -> None:
    agent, noise, cost = setup()
    knots = knot_grid(cost.horizon_s, 20)
    Bm = interpolation_matrix(knots, np.arange(cost.n_steps) * cost.dt_s)
    theta = np.linspace(0.1, 0.5, 20)
    _, g = time_varying_cost(agent, noise, cost, Bm @ theta, gradient=True)
    assert g is not None
    gk = Bm.T @ g
    h = 1e-6
    e = np.zeros(20)
    e[3] = h
    fd = (
        time_varying_cost(agent, noise, cost, Bm @ (theta + e))[0]
        - time_varying_cost(agent, noise, cost, Bm @ (theta - e))[0]
    ) / (2 * h)
    assert gk[3] == pytest.approx(fd, rel=1e-6)  # as in the per-step check


@pytest.mark.parametrize("name", list(HUMAN_ROBOT_CONDITIONS))
@pytest.mark.parametrize("e0", [0.0, 3.0])
def test_returned_schedule_never_costs_more_by_the_fallback(name: str, e0: float) -> None:
    own, partner = HUMAN_ROBOT_CONDITIONS[name]
    p = paper_defaults().with_(own_bias_deg=own, partner_bias_deg=partner, horizon_s=2.0)
    s = optimal_schedule(p, n_knots=20, initial_error_deg=e0, maxiter=200)
    # The guarantee is the fallback's: the optimiser's point if it improved, else the constant.
    if s.improved:
        assert not s.fallback_used
        assert s.cost_time_varying == s.cost_optimised < s.cost_constant
        np.testing.assert_array_equal(s.lambda_, s.lambda_optimised)
    else:
        assert s.fallback_used
        assert s.cost_time_varying == s.cost_constant
        np.testing.assert_array_equal(s.lambda_, s.lambda_constant)
    assert s.cost_time_varying <= s.cost_constant
    assert np.all((s.lambda_ >= 0.0) & (s.lambda_ <= 1.0))
    # The stage costs add up to the totals (same recursion; rounding only).
    total = np.sum(s.error_time_varying + s.effort_time_varying)
    assert total == pytest.approx(s.cost_time_varying, rel=1e-10)
    if e0 > 0:
        # An initial error is where a schedule pays, and the saving is early.
        assert s.reduction > 0.05 * s.cost_constant
        assert s.windows()["start"]["error"] > 0


def test_constant_optimum_with_initial_error_is_the_exact_optimum() -> None:
    p = paper_defaults().with_(own_bias_deg=7.01, partner_bias_deg=2.56, horizon_s=2.0)
    s = optimal_schedule(p, n_knots=20)
    ref_cost = float(
        exact_cost(
            LinearAgent.from_params(p.agent),
            NoiseModel.from_params(p.noise),
            p.cost,
            s.lambda_constant,
        )
    )
    assert s.cost_constant == pytest.approx(ref_cost, rel=1e-10)  # two evaluation orders


def test_interpolation_and_knots() -> None:
    k = knot_grid(20.0, 30)
    assert k[0] == 0.0 and k[-1] == 20.0 and np.all(np.diff(k) > 0)
    assert k[1] < 0.1  # cosine spacing resolves the first ~0.1 s
    u = knot_grid(20.0, 21, "uniform")
    np.testing.assert_allclose(np.diff(u), 1.0)
    B = interpolation_matrix(u, np.array([0.0, 0.5, 19.99, 20.0]))
    np.testing.assert_allclose(B.sum(axis=1), 1.0)
    np.testing.assert_allclose(B @ u, [0.0, 0.5, 19.99, 20.0])  # linear functions are exact


def test_stage_costs_sum_to_cost() -> None:
    agent, noise, cost = setup()
    lam = np.linspace(0.1, 0.4, cost.n_steps)
    err, eff = stage_costs(agent, noise, cost, lam, m0=[1.0, 0.0])
    J, _ = time_varying_cost(agent, noise, cost, lam, m0=[1.0, 0.0])
    assert np.sum(err + eff) == pytest.approx(J, rel=1e-12)


def test_bad_inputs() -> None:
    agent, noise, cost = setup()
    with pytest.raises(InputError, match="N = 100"):
        time_varying_cost(agent, noise, cost, np.ones(7))
    with pytest.raises(InputError, match="at least 2 knots"):
        knot_grid(1.0, 1)
    with pytest.raises(InputError, match="spacing"):
        knot_grid(1.0, 5, "log")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="one joint"):
        two = LinearAgent.from_matrices(inertia_kgm2=np.eye(2) * 0.008)
        time_varying_cost(two, noise, cost, np.ones(100))


# The optimiser itself, without the fallback -------------------------------------------------

RAD = 180.0 / np.pi  # deg per rad


def reference_cost(p: SOIEParams, lam_steps: np.ndarray, m0: ArrayLike, P0: ArrayLike) -> float:
    """Jbar of a per-step schedule by a plain moment loop, from the model's equations.

    Written from the paper's one-joint model in degrees (not soie's matrices): ``I th'' =
    -(K + Hk) th - (D + Hd) th' - lambda (th + rho th') + s`` with the torque noise
    ``E[s] = -lambda nu_bias + Hk mu_bias``, ``Var(s) = lambda^2 nu_std^2 + Hk^2 mu_std^2 +
    zeta^2`` (Hk in Nm/deg), and the zero-order hold ``[Phi, G] = expm([[Abar, B], [0, 0]]
    dt)`` from :func:`scipy.linalg.expm`.
    """
    a, n, c = p.agent, p.noise, p.cost
    inertia_deg = a.inertia_kgm2 / RAD  # Nm s^2 / deg
    hk = a.coupling_stiffness_Nm_per_rad / RAD  # Nm / deg
    hd = a.coupling_damping_Nms_per_rad / RAD
    k, d = a.stiffness_Nm_per_rad / RAD, a.damping_Nms_per_rad / RAD
    Q = np.diag([c.q_position, c.q_velocity])
    QT = np.diag([c.q_terminal_position, c.q_terminal_velocity])
    m = np.asarray(m0, dtype=float).copy()
    P = np.asarray(P0, dtype=float).copy()
    J = 0.0
    for lam in lam_steps:
        big = np.zeros((3, 3))
        big[0, 1] = 1.0
        big[1, 0] = -(k + hk + lam) / inertia_deg
        big[1, 1] = -(d + hd + lam * a.rho_s) / inertia_deg
        big[1, 2] = 1.0 / inertia_deg
        E = expm(big * c.dt_s)
        Phi, G = E[:2, :2], E[:2, 2]
        s_mean = -lam * n.own_bias_deg + hk * n.partner_bias_deg
        s_var = (lam * n.own_std_deg) ** 2 + (hk * n.partner_std_deg) ** 2 + n.motor_std_Nm**2
        m = Phi @ m + G * s_mean
        P = Phi @ P @ Phi.T + s_var * np.outer(G, G)
        J += m @ Q @ m + np.trace(Q @ P) + c.effort_weight * lam**2
    return float(J + m @ QT @ m + np.trace(QT @ P))


NS = paper_defaults().with_(own_bias_deg=7.01, partner_bias_deg=2.56, horizon_s=2.0)


def two_phase(s: Schedule, lam_rest: float, switch_s: float) -> np.ndarray:
    """A hand-made schedule in the optimiser's own knot family: the constant optimum of the
    initial state at the knots before ``switch_s``, the from-rest optimum after; shape (N,)."""
    theta = np.where(s.knots_s < switch_s, s.lambda_constant, lam_rest)
    return interpolation_matrix(s.knots_s, s.time_s) @ theta


@pytest.mark.parametrize(
    "m0, P0",
    [
        ([3.0, 0.0], np.zeros((2, 2))),  # 3 deg initial position error
        ([0.0, 0.0], np.diag([9.0, 0.0])),  # initial position spread of 3 deg (std)
    ],
    ids=["initial-error", "initial-covariance"],
)
def test_optimiser_beats_the_constant_optimum_from_an_initial_state(
    m0: list[float], P0: np.ndarray
) -> None:
    s = optimal_schedule(NS, n_knots=20, m0=m0, P0=P0, maxiter=200, fallback=False)
    # Costs against the independent loop: scipy's Pade expm vs soie's batched exponential
    # over 200 steps of a contracting map, rounding ~1e-14 relative; 1e-9 leaves room.
    assert s.cost_constant == pytest.approx(
        reference_cost(NS, np.full(NS.cost.n_steps, s.lambda_constant), m0, P0), rel=1e-9
    )
    assert s.cost_optimised == pytest.approx(reference_cost(NS, s.lambda_steps, m0, P0), rel=1e-9)
    assert s.cost_time_varying == s.cost_optimised  # no fallback: the optimiser's point
    # An improvement is known to exist without the optimiser. The constant optimum from an
    # initial state compromises between the transient and the stationary rest, which wants
    # the from-rest optimum; switching to that once the transient is over (0.5 s) costs
    # 14 % (error) and 3.6 % (covariance) less in the reference loop.
    agent, noise = LinearAgent.from_params(NS.agent), NoiseModel.from_params(NS.noise)
    lam_rest = float(optimize_conditions(agent, noise, NS.cost).lam[0])
    hand = reference_cost(NS, two_phase(s, lam_rest, 0.5), m0, P0)
    assert hand < 0.97 * s.cost_constant
    # The optimiser, started from the constant, must do at least as well as that point of
    # its own knot family: a margin of >= 3 % of the cost, 3e7 times the improvement
    # tolerance, which a stalled search (or one that returns its start) misses.
    assert s.cost_optimised <= hand
    assert s.improved and not s.fallback_used


def test_nothing_to_gain_then_not_improved_and_the_constant_is_returned() -> None:
    # No noise and no initial state: the error stays zero and Jbar = R sum lambda_k^2, whose
    # minimum over every schedule in [0.3, 1] is lambda = 0.3 throughout, the constant one.
    p = paper_defaults().with_(own_std_deg=0.0, partner_std_deg=0.0, lambda_min=0.3, horizon_s=2.0)
    exact = p.cost.effort_weight * p.cost.n_steps * 0.3**2
    for fallback in (True, False):
        s = optimal_schedule(p, n_knots=20, fallback=fallback)
        assert s.lambda_constant == pytest.approx(0.3, abs=1e-12)
        assert s.cost_constant == pytest.approx(exact, rel=1e-12)  # sum of 200 equal terms
        assert s.cost_optimised >= s.cost_constant * (1.0 - IMPROVEMENT_RTOL)
        assert not s.improved
        assert s.fallback_used == fallback
    s = optimal_schedule(p, n_knots=20)
    assert s.cost_time_varying == s.cost_constant
    np.testing.assert_array_equal(s.lambda_, s.lambda_constant)


def test_from_rest_the_optimiser_still_gains_a_little() -> None:
    # Zero initial state under stationary noise: the constant optimum is near, not at, the
    # optimum (the bias mean and the covariance build up from zero in the first ~0.1 s, and
    # lambda can relax at the end), so `improved` is a finding here, and a small one.
    s = optimal_schedule(NS, n_knots=20, maxiter=200, fallback=False)
    assert s.cost_optimised == pytest.approx(
        reference_cost(NS, s.lambda_steps, np.zeros(2), np.zeros((2, 2))), rel=1e-9
    )
    assert s.improved
    assert 0.0 < s.reduction < 0.01 * s.cost_constant


def test_fallback_returns_the_constant_when_the_optimiser_ends_worse(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import scipy.optimize

    def worse(fun, x0, **kwargs):  # type: ignore[no-untyped-def]
        # An optimiser that ends at lambda_max everywhere, far above the constant optimum.
        return scipy.optimize.OptimizeResult(
            x=np.ones_like(x0), success=False, message="stub", nit=1, nfev=1
        )

    monkeypatch.setattr(scipy.optimize, "minimize", worse)
    on = optimal_schedule(NS, n_knots=20)
    off = optimal_schedule(NS, n_knots=20, fallback=False)
    worst = reference_cost(NS, np.ones(NS.cost.n_steps), np.zeros(2), np.zeros((2, 2)))
    for s in (on, off):
        assert s.cost_optimised == pytest.approx(worst, rel=1e-9)  # as above
        assert s.cost_optimised > s.cost_constant and not s.improved
    assert on.fallback_used and on.cost_time_varying == on.cost_constant
    assert on.to_dict()["cost_optimised"] == on.cost_optimised
    assert not off.fallback_used and off.cost_time_varying == off.cost_optimised
    assert off.reduction < 0  # without the fallback the returned schedule can cost more
