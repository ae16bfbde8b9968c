"""The closed-form sums over N steps against doubling (the reference) and a plain loop.

Tolerances: the closed form and the doubling are two exact evaluations of the same sums in
a different order of operations; where the closed form is used (condition number of the
balanced Stein solve at most MAX_CONDITION = 1e4) their measured relative difference on
Table I is below 3e-12 (at lambda just above the fallback), and 1e-13 for lambda >= 0.01,
so rtol 1e-10 (the issue's figure) leaves a margin of 30 or more.
"""

from __future__ import annotations

import numpy as np
import pytest

from soie import LinearAgent, NoiseModel, cost_kernel, exact_cost, paper_defaults, propagate
from soie.cost import cost_from_moments
from soie.cost_1joint import one_joint_step
from soie.disturbance import GaussMarkov
from soie.impedance_map import impedance_map
from soie.moments import step_moments
from soie.optimize import optimal_impedance
from soie.params import CostParams
from soie.power_sums import (
    MAX_CONDITION,
    balance,
    closed_form_cost,
    matrix_power,
    sampled_sums,
    stein_inverse,
)

P = paper_defaults()
AGENT = LinearAgent.from_params(P.agent)
#: The paper's four conditions (own bias, partner bias), deg: Fig. 2's corners.
CONDITIONS = [(0.0, 0.0), (0.0, 3.67), (3.67, 0.0), (7.01, 2.56)]
#: lambda near 0, where the solve is ill-conditioned and the cost falls back to doubling,
#: and across the fallback's edge (cond 3.4e4 at 1e-4, 3.4e3 at 1e-3, 3.3e2 at 1e-2).
NEAR_ZERO = np.array([0.0, 1e-9, 1e-6, 1e-5, 1e-4, 2e-4, 3e-4, 5e-4, 1e-3, 3e-3, 1e-2])
GRID = np.concatenate([NEAR_ZERO, np.linspace(0.0, 1.0, 101)])


@pytest.mark.parametrize(("nu", "mu"), CONDITIONS)
def test_closed_form_equals_doubling_on_the_paper_conditions(nu: float, mu: float) -> None:
    noise = NoiseModel.create(own_bias_deg=nu, partner_bias_deg=mu)
    closed = exact_cost(AGENT, noise, P.cost, GRID)
    doubling = exact_cost(AGENT, noise, P.cost, GRID, solver="doubling")
    np.testing.assert_allclose(closed, doubling, rtol=1e-10)


def test_fallback_is_taken_where_the_condition_number_says_so() -> None:
    Phi, _, _ = step_moments(AGENT, NoiseModel.create(), NEAR_ZERO, P.cost.dt_s)
    s = balance(Phi)
    balanced = Phi * (s[:, None, :] / s[:, :, None])
    _, cond = stein_inverse(balanced)
    # cond ~ 2.4 / min |1 - e_i e_j|: the near-marginal lambdas are ill-conditioned,
    # lambda = 0 singular to working precision; lambda = 1e-2 is well inside.
    assert cond[0] > 1e12 and cond[4] > MAX_CONDITION and cond[-1] < 1e3
    g = np.zeros((NEAR_ZERO.size, 2))
    _, ok = closed_form_cost(Phi, g, Phi * 0, 10, g, Phi * 0, np.eye(2), np.zeros((2, 2)))
    np.testing.assert_array_equal(ok, cond <= MAX_CONDITION)
    assert not ok[0] and ok[-1]


def test_closed_form_carries_initial_state_and_terminal_terms() -> None:
    cost = CostParams(q_terminal_position=3.0, q_terminal_velocity=0.2)
    noise = NoiseModel.create(own_bias_deg=1.0, partner_bias_deg=2.0)
    lam = np.array([0.0, 1e-4, 0.05, 0.2, 0.7])
    m0 = np.array([2.0, -5.0])
    P0 = np.array([[0.3, 0.01], [0.01, 0.2]])
    mo = propagate(AGENT, noise, lam, dt_s=cost.dt_s, n_steps=cost.n_steps, m0=m0, P0=P0)
    loop = cost_from_moments(mo.mean, mo.cov, lam, cost)
    closed = exact_cost(AGENT, noise, cost, lam, m0=m0, P0=P0)
    doubling = exact_cost(AGENT, noise, cost, lam, m0=m0, P0=P0, solver="doubling")
    np.testing.assert_allclose(closed, doubling, rtol=1e-10)
    # the per-step loop sums in yet another order: ~1e-12 relative
    np.testing.assert_allclose(closed, loop, rtol=1e-10)


def test_closed_form_with_a_gauss_markov_disturbance_and_a_batch_of_wrists() -> None:
    # One condition per row (batch axis), each with its own disturbance (a wrist each).
    noise = NoiseModel.create(
        own_bias_deg=np.array([[0.0], [3.67], [7.01]])[:, None, :],
        partner_bias_deg=np.array([[3.67], [0.0], [2.56]])[:, None, :],
    )
    dist = GaussMarkov(
        own_std_deg=np.array([[0.1], [0.3], [0.0]])[:, None, :],
        own_tau_s=np.array([[0.2], [0.5], [0.1]])[:, None, :],
        partner_std_deg=np.array([[0.2], [0.0], [0.4]])[:, None, :],
        partner_tau_s=np.array([[0.3], [0.1], [1.0]])[:, None, :],
    )
    lam = np.concatenate([NEAR_ZERO, np.linspace(0.0, 1.0, 21)])[:, None]
    closed = exact_cost(AGENT, noise, P.cost, lam, disturbance=dist)
    doubling = exact_cost(AGENT, noise, P.cost, lam, disturbance=dist, solver="doubling")
    assert closed.shape == (3, lam.shape[0])
    np.testing.assert_allclose(closed, doubling, rtol=1e-10)


def test_the_bounds_and_a_two_joint_agent() -> None:
    # lambda on the bounds [lambda_min, lambda_max] of a narrower range, and n = 2.
    cost = CostParams(lambda_min=0.05, lambda_max=0.4)
    noise = NoiseModel.create(own_bias_deg=7.01, partner_bias_deg=2.56)
    lam = np.array([cost.lambda_min, cost.lambda_max])
    np.testing.assert_allclose(
        exact_cost(AGENT, noise, cost, lam),
        exact_cost(AGENT, noise, cost, lam, solver="doubling"),
        rtol=1e-10,
    )
    two = LinearAgent.from_matrices(
        inertia_kgm2=np.array([[0.01, 0.002], [0.002, 0.02]]),
        damping_Nms_per_rad=0.05,
        coupling_stiffness_Nm_per_rad=17.32,
    )
    noise2 = NoiseModel.create(own_bias_deg=[1.0, 2.0], partner_bias_deg=[0.5, 0.0])
    lam2 = np.array([[0.0, 0.0], [0.1, 0.3], [1.0, 0.5]])
    np.testing.assert_allclose(
        exact_cost(two, noise2, P.cost, lam2),
        exact_cost(two, noise2, P.cost, lam2, solver="doubling"),
        rtol=1e-10,
    )


@pytest.mark.parametrize(("nu", "mu"), CONDITIONS)
def test_lambda_star_is_todays(nu: float, mu: float) -> None:
    params = P.with_(own_bias_deg=nu, partner_bias_deg=mu)
    new = optimal_impedance(params)
    agent = LinearAgent.from_params(params.agent)
    noise = NoiseModel.from_params(params.noise)
    # the same search on the doubling cost: lambda* and its cost agree to rtol 1e-10
    ref = exact_cost(agent, noise, params.cost, new.grid_lambda, solver="doubling")
    np.testing.assert_allclose(new.grid_cost, ref, rtol=1e-10)
    ref_star = exact_cost(agent, noise, params.cost, new.lambda_, solver="doubling")
    assert new.cost == pytest.approx(float(ref_star), rel=1e-10)
    assert new.cost <= float(np.min(ref)) * (1 + 1e-10)


def test_map_grid_costs_equal_doubling() -> None:
    biases = np.array([0.0, 2.0, 5.0, 7.0])
    m = impedance_map(biases, biases, P)
    nu, mu = np.meshgrid(biases, biases, indexing="ij")
    noise = NoiseModel.create(
        own_bias_deg=nu.reshape(-1, 1, 1), partner_bias_deg=mu.reshape(-1, 1, 1)
    )
    lam = np.asarray(m.lambda_, dtype=float).reshape(-1, 1)
    closed = exact_cost(AGENT, noise, P.cost, lam)
    doubling = exact_cost(AGENT, noise, P.cost, lam, solver="doubling")
    np.testing.assert_allclose(closed, doubling, rtol=1e-10)


def test_matrix_power_is_repeated_multiplication() -> None:
    rng = np.random.default_rng(1)
    A = rng.normal(size=(3, 2, 2)) * 0.5
    # a defective (Jordan) block, as Phi is at critical damping
    A[0] = [[0.9, 1.0], [0.0, 0.9]]
    ref = np.broadcast_to(np.eye(2), A.shape).copy()
    for n in range(12):
        np.testing.assert_allclose(matrix_power(A, n), ref, rtol=1e-13, atol=1e-15)
        ref = ref @ A


def test_sampled_sums_closed_and_doubling_agree_and_have_no_sample_loop() -> None:
    rng = np.random.default_rng(2)
    A = rng.normal(size=(4, 3, 3))
    Phi = A / np.max(np.abs(np.linalg.eigvals(A)), axis=-1)[:, None, None]
    Phi[0] *= 0.9
    Phi[1] *= 0.999
    Phi[2] *= 1.0  # on the unit circle: summed by doubling
    Phi[3] = np.eye(3) + np.triu(np.ones((3, 3)), 1) * 0.01  # a free mass: eigenvalues 1
    g = rng.normal(size=(4, 3))
    Wh = rng.normal(size=(4, 3, 3))
    W = Wh @ np.swapaxes(Wh, -1, -2)
    N = 400
    mean, var, second = sampled_sums(Phi, g, W, N)
    m, Pc = np.zeros((4, 3)), np.zeros((4, 3, 3))
    sm, sv, s2 = np.zeros((4, 3)), np.zeros((4, 3)), np.zeros((4, 3))
    for _ in range(N):
        m = np.einsum("bij,bj->bi", Phi, m) + g
        Pc = Phi @ Pc @ np.swapaxes(Phi, -1, -2) + W
        dP = np.diagonal(Pc, axis1=-2, axis2=-1)
        sm, sv, s2 = sm + m, sv + dP, s2 + dP + m * m
    # the loop adds N terms of growing size: agreement ~1e-12 relative
    np.testing.assert_allclose(mean, sm / N, rtol=1e-10, atol=1e-12 * np.abs(sm / N).max())
    np.testing.assert_allclose(var, sv / N, rtol=1e-10)
    np.testing.assert_allclose(second, s2 / N, rtol=1e-10)


def test_one_joint_step_is_the_matrix_exponential() -> None:
    # scipy's expm of the augmented matrix [[Abar dt, B dt], [0, 0]] is the reference;
    # the Cayley-Hamilton form is within a few ulps (1e-13 relative leaves a margin).
    from scipy.linalg import expm

    soft = LinearAgent.from_matrices(inertia_kgm2=0.01, coupling_stiffness_Nm_per_rad=0.0)
    # critical damping of the Table I loop: (rho lambda h_b / 2)^2 = (17.32 + lambda) b
    # (b = 180 / (pi I)), solved for lambda numerically below; and a loop with no stiffness.
    b = float(AGENT.B[1, 0])
    lam_c = np.roots([(AGENT.rho_s * b / 2) ** 2, -b, -float(AGENT.H[0, 0]) * b])
    lam_c = float(lam_c[lam_c > 0][0])
    for agent, lam in (
        (AGENT, np.array([0.0, 0.3, 1.0, lam_c, 3.0])),
        (soft, np.array([0.0, 0.5])),
    ):
        Phi, G = one_joint_step(agent, lam, P.cost.dt_s)
        for i, a in enumerate(lam):
            aug = np.zeros((3, 3))
            aug[:2, :2] = agent.closed_loop(float(a)) * P.cost.dt_s
            aug[:2, 2] = agent.B[:, 0] * P.cost.dt_s
            E = expm(aug)
            got = np.array([[Phi[0][i], Phi[1][i]], [Phi[2][i], Phi[3][i]]])
            np.testing.assert_allclose(got, E[:2, :2], rtol=1e-13, atol=1e-15)
            np.testing.assert_allclose([G[0][i], G[1][i]], E[:2, 2], rtol=1e-13, atol=1e-18)
    # at lam_c the closed loop is defective: one double eigenvalue
    ev = np.linalg.eigvals(AGENT.closed_loop(lam_c))
    assert abs(ev[0] - ev[1]) < 1e-5 * abs(ev[0])


def test_soft_loop_cost_uses_the_generic_step_and_agrees() -> None:
    soft = LinearAgent.from_matrices(
        inertia_kgm2=0.01, damping_Nms_per_rad=0.02, coupling_stiffness_Nm_per_rad=0.0
    )
    noise = NoiseModel.create(own_bias_deg=2.0, partner_bias_deg=1.0)
    lam = np.array([0.0, 1e-3, 0.2])
    np.testing.assert_allclose(
        exact_cost(soft, noise, P.cost, lam),
        exact_cost(soft, noise, P.cost, lam, solver="doubling"),
        rtol=1e-10,
    )


def test_one_wrist_per_condition_batch_axis() -> None:
    # A with a batch axis (C, 1, 2, 2), as soie.sim.human batches the wrists, against
    # lambda grids (C, G): the closed form broadcasts it as the doubling does.
    wrists = [
        LinearAgent.from_matrices(
            inertia_kgm2=0.0025, stiffness_Nm_per_rad=k, damping_Nms_per_rad=d, rho_s=0.05
        )
        for k, d in ((0.5, 0.01), (1.5, 0.03), (0.0, 0.0))
    ]
    A = np.stack([w.A for w in wrists])[:, None]
    agent = LinearAgent(A=A, B=wrists[0].B, H=wrists[0].H, rho_s=wrists[0].rho_s)
    noise = NoiseModel.create(
        own_bias_deg=np.array([[1.0], [3.0], [0.0]])[:, None, :], partner_bias_deg=2.0
    )
    lam = np.concatenate([NEAR_ZERO, np.linspace(0.0, 1.0, 11)])[None, :, None]
    closed = exact_cost(agent, noise, P.cost, lam)
    doubling = exact_cost(agent, noise, P.cost, lam, solver="doubling")
    assert closed.shape == (3, lam.shape[1])
    np.testing.assert_allclose(closed, doubling, rtol=1e-10)


@pytest.mark.skipif(not cost_kernel.AVAILABLE, reason="numba is not installed")
def test_compiled_one_joint_sums_equal_the_array_version(monkeypatch: pytest.MonkeyPatch) -> None:
    # The same arithmetic item by item (libm's trigonometry and unfused products instead
    # of numpy's and its BLAS's): a few ulps, 3e-14 measured away from lambda = 0; the
    # items near 0 are summed by doubling in both, over a nearly free oscillation of 2000
    # steps that amplifies an ulp to 1.3e-13 (measured), hence rtol 1e-12.
    cost = CostParams(q_terminal_position=3.0, q_terminal_velocity=0.2)
    noise = NoiseModel.create(
        own_bias_deg=np.array([[1.0], [7.0]])[:, None, :],
        partner_bias_deg=np.array([[2.0], [3.0]])[:, None, :],
        motor_std_Nm=0.1,
    )
    lam = np.concatenate([NEAR_ZERO, np.linspace(0.0, 1.0, 51)])[None, :, None]
    kw = {"m0": [1.0, -2.0], "P0": [[0.2, 0.01], [0.01, 0.1]]}
    compiled = exact_cost(AGENT, noise, cost, lam, **kw)
    monkeypatch.setattr(cost_kernel, "AVAILABLE", False)
    arrays = exact_cost(AGENT, noise, cost, lam, **kw)
    np.testing.assert_allclose(compiled, arrays, rtol=1e-12)
    np.testing.assert_allclose(
        compiled, exact_cost(AGENT, noise, cost, lam, solver="doubling", **kw), rtol=1e-10
    )


@pytest.mark.skipif(not cost_kernel.AVAILABLE, reason="numba is not installed")
def test_read_only_inputs_reuse_the_one_compiled_specialisation() -> None:
    # A broadcast view is read-only; numba would compile (about 5 s) a new specialisation
    # per read-only flag. The wrapper passes writable copies: one signature, the same bits.
    rng = np.random.default_rng(0)
    b = 5
    lam = rng.uniform(0.05, 1.0, b)
    A = np.broadcast_to(AGENT.A, (b, 2, 2))  # read-only
    mean, var = np.full(b, 0.01), np.full(b, 0.02)
    consts = np.array([*AGENT.B[:, 0], *AGENT.H[:, 0], 0.01, 0.01, 1, 0.01, 3, 0.2, 0, 0, 0, 0, 0])
    consts = np.append(consts, 1e4)
    writable = cost_kernel.one_joint_sums(lam, np.array(A), mean, var, consts, 200)
    before = len(cost_kernel._compile().signatures)
    lam_ro, mean_ro = np.broadcast_to(lam, (b,)), np.broadcast_to(mean, (b,))
    read_only = cost_kernel.one_joint_sums(lam_ro, A, mean_ro, var, consts, 200)
    assert len(cost_kernel._compile().signatures) == before == 1
    np.testing.assert_array_equal(read_only[0], writable[0])
    np.testing.assert_array_equal(read_only[1], writable[1])


def test_the_map_in_one_chunk_is_the_map_in_chunks_of_eight() -> None:
    # The closed form is computed item by item, so the whole map in one batch gives the
    # bits of the chunks of 8 conditions (the chunking a pool of workers uses).
    biases = np.arange(8.0)
    one = impedance_map(biases, biases, P)
    pooled = impedance_map(biases, biases, P, workers=2)
    np.testing.assert_array_equal(one.lambda_, pooled.lambda_)
    np.testing.assert_array_equal(one.cost, pooled.cost)


def test_the_closed_form_is_finite_at_the_stiffest_edges_of_the_ranges() -> None:
    # Inertia 1e-5 kg m^2 with 1e5 Nm/rad and 1e4 Nm s/rad (the edges of soie.params.RANGES):
    # e^{s} underflows while cosh sqrt(k) overflows, and their product was NaN. Formed from
    # e^{s +- r} it is finite; it agrees with the doubling to 1e-6 relative (the two sum
    # ~2000 steps of a map whose entries span 300 orders of magnitude differently).
    import warnings

    from soie import LinearAgent, NoiseModel, exact_cost, paper_defaults

    p = paper_defaults().with_(
        own_bias_deg=180,
        partner_bias_deg=-180,
        own_std_deg=180,
        partner_std_deg=180,
        motor_std_Nm=1000,
        inertia_kgm2=1e-5,
        coupling_stiffness_Nm_per_rad=1e5,
        stiffness_Nm_per_rad=1e5,
        damping_Nms_per_rad=1e4,
        rho_s=10,
    )
    agent, noise = LinearAgent.from_params(p.agent), NoiseModel.from_params(p.noise)
    lam = np.array([0.0, 1e-4, 0.01, 0.5, 1.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        closed = exact_cost(agent, noise, p.cost, lam)
    assert np.all(np.isfinite(closed))
    np.testing.assert_allclose(
        closed, exact_cost(agent, noise, p.cost, lam, solver="doubling"), rtol=1e-6
    )
