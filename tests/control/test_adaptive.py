"""The adaptive controller's parts: the estimator on signals of known bias and std, the adapter."""

from __future__ import annotations

import numpy as np
import pytest

from soie._errors import InputError
from soie.control.adaptive import (
    AdaptationSettings,
    AdaptiveController,
    ImpedanceAdapter,
    NoiseEstimate,
    NoiseEstimator,
)
from soie.control.controller import Sensors
from soie.impedance_map import ImpedanceMap, impedance_map
from soie.model import DEG_PER_RAD
from soie.params import SOIEParams
from soie.sim.target import HUMAN_ROBOT_TARGET

DT = 0.001  # s, the 1 kHz control period
K_SPRING = 17.2  # Nm/rad


@pytest.fixture(scope="module")
def imap() -> ImpedanceMap:
    grid = np.arange(0.0, 8.25, 0.5)  # the grid of soie.beyond.adapt.adaptation_map
    return impedance_map(grid, grid, SOIEParams())


def static_dyad_signals(
    own_bias: float,
    partner_bias: float,
    std: float,
    K: float,
    K_p: float,
    seconds: float,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Quasi-static two-agent signals with known biases (deg in, SI out).

    Each handle sits where its spring balances its controller, ``K (q - eta~) = tau`` and
    ``K_p (q~ - eta~') = -tau``, with the true target a slow multisine: no inertial terms,
    so the decoded partner target must give ``delta~ - delta_nu`` exactly on average.
    """
    t = np.arange(round(seconds / DT)) * DT
    eta = HUMAN_ROBOT_TARGET.at(0.0).position_rad(t) * 0.05  # slow and small: quasi-static
    e_own = eta + (own_bias + std * rng.standard_normal(t.size)) / DEG_PER_RAD
    e_par = eta + partner_bias / DEG_PER_RAD
    k = K_SPRING
    # Solve the 2x2 balance for (q, q~) at every sample.
    A = np.array([[K + k, -k], [-k, K_p + k]])
    rhs = np.stack([K * e_own, K_p * e_par])
    q, qp = np.linalg.solve(A, rhs)
    tau = k * (qp - q)
    return t, q, tau, e_own


@pytest.mark.parametrize(("own", "partner", "std"), [(0.0, 3.67, 0.05), (7.01, 2.56, 0.2)])
def test_estimator_recovers_known_biases_and_std(own: float, partner: float, std: float) -> None:
    rng = np.random.default_rng(3)
    K, K_p = 20.0, 30.0
    t, q, tau, eta = static_dyad_signals(own, partner, std, K, K_p, 6.0, rng)
    est = NoiseEstimator(spring_Nm_per_rad=K_SPRING, partner_stiffness_Nm_per_rad=K_p)
    for i in range(t.size):
        est.update(t[i], DT if i else 0.0, q[i], tau[i], eta[i])
    e = est.estimate()
    assert e.ready
    # The start-window fit averages 100 samples of std sigma with a cubic: its intercept has
    # std ~ 4 sigma / sqrt(100) = 0.4 sigma; 3 of those bound it.
    assert e.own_bias_deg == pytest.approx(own, abs=1.2 * std)
    # Delta averages over ~3 tau_f = 0.75 s (~750 samples), and the partner's sensed target
    # carries no noise here: its error is ~ sigma K/(K+k) / sqrt(750); 0.05 sigma is ~3x that.
    assert e.bias_difference_deg == pytest.approx(partner - own, abs=0.05 * std + 1e-6)
    # The second-difference variance over tau = 1 s (~2000 correlated samples) has a ~5 %
    # relative spread in std terms at most; 10 % is two of them.
    assert e.own_std_deg == pytest.approx(std, rel=0.1)


def test_estimator_without_partner_stiffness_is_biased_by_tau_over_K() -> None:
    # The stiff-partner limit misses E[tau] / K~: the test checks the documented size.
    rng = np.random.default_rng(4)
    K, K_p = 20.0, 30.0
    t, q, tau, eta = static_dyad_signals(2.0, 5.0, 0.0, K, K_p, 3.0, rng)
    est = NoiseEstimator(spring_Nm_per_rad=K_SPRING, partner_stiffness_Nm_per_rad=None)
    for i in range(t.size):
        est.update(t[i], DT if i else 0.0, q[i], tau[i], eta[i])
    bias = est.estimate().bias_difference_deg - 3.0
    expected = -np.mean(tau[-500:]) / K_p * DEG_PER_RAD
    assert bias == pytest.approx(expected, rel=0.02)  # filter lag on a slow target only


def test_estimator_target_reference_tracks_own_bias() -> None:
    target = HUMAN_ROBOT_TARGET.at(1.0)
    st = AdaptationSettings(reference="target")
    est = NoiseEstimator(spring_Nm_per_rad=K_SPRING, settings=st, target=target)
    rng = np.random.default_rng(5)
    t = np.arange(3000) * DT
    bias = np.where(t < 1.5, 1.0, 4.0)
    eta = target.position_rad(t) + (bias + 0.05 * rng.standard_normal(t.size)) / DEG_PER_RAD
    for i in range(t.size):
        est.update(t[i], DT if i else 0.0, eta[i], 0.0, eta[i])
    # 1.5 s after the step = 6 tau_f through a 3-stage low-pass: the residual of the step is
    # below 7 % (e^-6 (1 + 6 + 18)); noise is averaged over ~750 samples.
    assert est.estimate().own_bias_deg == pytest.approx(4.0, abs=0.25)


def test_adapter_rate_limit_and_hysteresis(imap: ImpedanceMap) -> None:
    st = AdaptationSettings(rate_limit_per_s=0.5, hysteresis=0.05, warmup_s=0.0)
    ad = ImpedanceAdapter(imap, settings=st, initial_lambda=0.8)
    est = NoiseEstimate(7.01, 2.56, -4.45, 0.05, True)
    lam = [ad.update(k * DT, DT if k else 0.0, est) for k in range(3000)]
    target = float(imap.lookup(7.01, 2.56))
    assert ad.target_lambda == pytest.approx(target)
    steps = np.abs(np.diff(lam))
    assert np.max(steps) <= 0.5 * DT + 1e-15  # never faster than the rate limit
    assert lam[-1] == pytest.approx(target)  # 0.69 / 0.5 = 1.4 s < 3 s
    # A small change of the estimate (inside the 5 % band) moves nothing.
    near = NoiseEstimate(7.01, 2.60, -4.41, 0.05, True)
    before = ad.switches
    for k in range(3000, 3100):
        ad.update(k * DT, DT, near)
    assert ad.switches == before and ad.lambda_ == pytest.approx(target)


def test_adaptive_controller_moves_lambda_once_the_estimate_is_ready(imap: ImpedanceMap) -> None:
    rng = np.random.default_rng(6)
    K, K_p = 20.0, 30.0
    t, q, tau, eta = static_dyad_signals(7.01, 2.56, 0.05, K, K_p, 3.0, rng)
    st = AdaptationSettings(warmup_s=1.0, rate_limit_per_s=1.0)
    ctrl = AdaptiveController(
        imap, spring_Nm_per_rad=K_SPRING, partner_stiffness_Nm_per_rad=K_p, settings=st
    )
    start = ctrl.lambda_
    for i in range(t.size):
        if t[i] < st.warmup_s:
            assert ctrl.lambda_ == start  # no adaptation during the warm-up
        s = Sensors(float(q[i]), 0.0, float(tau[i]), float(eta[i]), 0.0, 0.0)
        u = ctrl.update(t[i], DT if i else 0.0, s)
        assert np.isfinite(u)
    assert ctrl.estimate.ready
    target = float(imap.lookup(7.01, 2.56))
    # 2 s of rate limit at 1 /s cover the distance from the map's largest lambda.
    assert ctrl.lambda_ == pytest.approx(target, rel=0.05)


def test_bad_inputs(imap: ImpedanceMap) -> None:
    with pytest.raises(InputError, match="reference"):
        AdaptationSettings(reference="stars")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="rate_limit_per_s must be > 0"):
        AdaptationSettings(rate_limit_per_s=0.0)
    with pytest.raises(InputError, match="hysteresis must be >= 0"):
        AdaptationSettings(hysteresis=-0.1)
    with pytest.raises(InputError, match="needs the target"):
        NoiseEstimator(spring_Nm_per_rad=17.2, settings=AdaptationSettings(reference="target"))
    with pytest.raises(InputError, match="spring stiffness must be > 0"):
        NoiseEstimator(spring_Nm_per_rad=0.0)
    with pytest.raises(InputError, match="initial lambda must be >= 0"):
        ImpedanceAdapter(imap, initial_lambda=-1.0)
    with pytest.raises(InputError, match="ImpedanceMap"):
        ImpedanceAdapter("map")  # type: ignore[arg-type]
