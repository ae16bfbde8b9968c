"""The sampled reading: its sums, its ties to the dyad reading and to dyad_1khz, its
equilibria, and the reading wherever a lambda is computed."""

from __future__ import annotations

import json

import numpy as np
import pytest

from soie import sampled_kernel
from soie._errors import InputError
from soie.cli import main
from soie.experiments.validate_models import dyad_1khz
from soie.impedance_map import impedance_map
from soie.joint import two_agent_costs
from soie.optimize import optimal_impedance
from soie.params import paper_defaults
from soie.readings import DEFAULT_MOTOR_STD_NM, READINGS, dyad_of, one_agent_noise
from soie.sampled import (
    SampledModel,
    doubling_sums,
    sampled_costs,
    sampled_moments,
)
from soie.sampled_equilibrium import sampled_equilibria


def _loop_sums(model: SampledModel, b1: float, b2: float, lam: tuple[float, float]):
    """The sums by a plain loop over every control period (the reference)."""
    A, Y = model.step(b1, b2, np.array(lam))
    Phi, g, W = A[:4, :4], A[:4, 4], Y[:4, :4]
    m, P = np.zeros(4), np.zeros((4, 4))
    sm, sv, s2 = np.zeros(4), np.zeros(4), np.zeros(4)
    for _ in range(model.n_samples):
        for _ in range(model.record_every):
            m = Phi @ m + g
            P = Phi @ P @ Phi.T + W
        d = np.diag(P)
        sm, sv, s2 = sm + m, sv + d, s2 + d + m * m
    N = model.n_samples
    return sm / N, sv / N, s2 / N


@pytest.mark.parametrize("compiled", [False, True])
@pytest.mark.parametrize("lam", [(0.3, 0.7), (0.0, 0.5), (0.0, 0.0), (1.0, 1.0)])
def test_sums_match_the_loop_over_every_period(compiled: bool, lam: tuple[float, float]) -> None:
    if compiled and not sampled_kernel.AVAILABLE:
        pytest.skip("numba is not installed")
    p = paper_defaults().with_(own_bias_deg=2.0, partner_bias_deg=5.0)
    model = replace_n(SampledModel.robot_robot(p, hand=True), 60)
    own, partner = sampled_moments(model, 2.0, 5.0, lam[0], lam[1], compiled=compiled)
    m, v, s = _loop_sums(model, 2.0, 5.0, lam)
    # The loop adds 600 rounded steps, the doubling 10 levels: they agree to the rounding
    # of the loop (1e-12 relative; (0, 0) is a free mass, handle 2 held by the hand).
    for got, i in ((own, 0), (partner, 1)):
        np.testing.assert_allclose(got.mean, -m[[i, 2 + i]], rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(got.variance, v[[i, 2 + i]], rtol=1e-10)
        np.testing.assert_allclose(got.second, s[[i, 2 + i]], rtol=1e-10)


def replace_n(model: SampledModel, n: int) -> SampledModel:
    from dataclasses import replace

    return replace(model, n_samples=n)


def test_doubling_sums_against_the_definition() -> None:
    rng = np.random.default_rng(3)
    A = 0.3 * rng.normal(size=(2, 5, 5))
    Yh = rng.normal(size=(2, 1, 5, 5))
    Y = Yh @ np.swapaxes(Yh, -1, -2)
    for N in (1, 2, 7, 13):
        P, G, H = doubling_sums(A, Y, N)
        G0, H0, Pj = np.zeros_like(Y), np.zeros_like(Y), np.broadcast_to(np.eye(5), A.shape)
        for j in range(N):
            term = Pj[:, None] @ Y @ np.swapaxes(Pj, -1, -2)[:, None]
            G0, H0 = G0 + term, H0 + j * term
            Pj = Pj @ A
        np.testing.assert_allclose(P, Pj, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(G, G0, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(H, H0, rtol=1e-12, atol=1e-15)
    with pytest.raises(InputError):
        doubling_sums(A, Y, 0)


def test_equals_the_dyad_reading_with_its_settings() -> None:
    """Continuous feedback within 10 ms steps, the dyad reading's spring and haptic noise
    and its 2000-step horizon: the sampled model is the dyad reading's model."""
    p = paper_defaults().with_(own_bias_deg=3.0, partner_bias_deg=1.0, motor_std_Nm=0.24)
    d = dyad_of(p)
    model = SampledModel(dyad=d, period_s=0.01, record_every=1, n_samples=2000, held_feedback=False)
    l1 = np.linspace(0.0, 1.0, 11)[:, None]
    l2 = np.linspace(0.0, 1.0, 7)[None, :]
    got = sampled_costs(model, l1, l2)
    ref = two_agent_costs(d, l1, l2)
    # rtol 1e-12 everywhere but at (0, 0): both robots limp, the pair's common mode is a free
    # mass whose variance grows as s^3, and the doubling of soie.joint's 21 x 21 moment map
    # loses digits there (6e-11 against an extended-precision loop, which the 5 x 5
    # doubling here meets to 5e-12).
    free = (l1 == 0.0) & (l2 == 0.0)
    for g, r in zip(got, ref, strict=True):
        np.testing.assert_allclose(g[~free], r[~free], rtol=1e-12)
        np.testing.assert_allclose(g[free], r[free], rtol=1e-10)
    # and so the equilibrium: the same search on the same costs
    eq = sampled_equilibria(model, [3.0], [1.0], check_others=False, start=(0.5, 0.5))
    fp = optimal_impedance(p, reading="dyad")
    assert eq.lam[0, 0] == pytest.approx(fp.lambda_, abs=1e-5)
    assert eq.lam[0, 1] == pytest.approx(fp.partner_lambda, abs=1e-5)


def test_equals_dyad_1khz_with_the_robot_robot_plant() -> None:
    """At 1 ms with the robot-robot plant's settings the sampled model is validate's
    dyad_1khz (written independently: closed-form Stein sums)."""
    p = paper_defaults().with_(motor_std_Nm=DEFAULT_MOTOR_STD_NM)
    model = SampledModel.robot_robot(p)
    b1 = np.array([0.0, 2.0, 7.0, 7.0])[:, None]
    b2 = np.array([0.0, 5.0, 0.0, 7.0])[:, None]
    l1 = np.linspace(0.05, 1.0, 9)[None, :]
    got = sampled_moments(model, b1, b2, l1, 0.4)
    ref = dyad_1khz(b1, b2, l1, 0.4, motor_std_Nm=DEFAULT_MOTOR_STD_NM)
    for g, r in zip(got, ref, strict=True):
        np.testing.assert_allclose(g.variance, r.variance, rtol=1e-12)
        np.testing.assert_allclose(g.second, r.second, rtol=1e-12)
        # the mean error crosses zero: relative to the mean's scale, the second moment's root
        np.testing.assert_allclose(g.mean, r.mean, rtol=0, atol=1e-12 * np.sqrt(r.second.max()))


def test_motor_noise_never_defaults_to_zero() -> None:
    m = SampledModel.robot_robot(paper_defaults())
    assert m.dyad.own.motor_std_Nm == DEFAULT_MOTOR_STD_NM == m.dyad.partner.motor_std_Nm
    m = SampledModel.robot_robot(paper_defaults().with_(motor_std_Nm=0.1))
    assert m.dyad.own.motor_std_Nm == 0.1
    assert m.horizon_s == pytest.approx(10.0) and m.record_every == 10
    h = SampledModel.robot_robot(paper_defaults(), hand=True, period_s=0.002)
    assert h.record_every == 5 and h.dyad.partner.agent.stiffness_Nm_per_rad == 1.28
    assert h.dyad.own.agent.stiffness_Nm_per_rad == 0.0
    with pytest.raises(InputError, match="divide"):
        SampledModel.robot_robot(paper_defaults(), period_s=0.003)


def test_equilibrium_is_a_fixed_point_and_mirrors() -> None:
    model = SampledModel.robot_robot(paper_defaults())
    eq = sampled_equilibria(model, [1.0, 4.0, 2.0], [4.0, 1.0, 2.0])
    assert set(eq.status) == {"converged"} and eq.checked
    # (4, 1) is (1, 4) with the robots swapped; (2, 2) is symmetric
    np.testing.assert_allclose(eq.lam[1], eq.lam[0, ::-1], rtol=0, atol=1e-12)
    assert eq.lam[2, 0] == pytest.approx(eq.lam[2, 1], abs=1e-12)
    # each lambda is (within the search's tolerance) its robot's best response: a scan of
    # its own cost on a fine grid around it finds nothing lower
    for k in range(3):
        lam1, lam2 = eq.lam[k]
        grid = np.clip(lam1 + np.linspace(-0.02, 0.02, 401), 0.0, 1.0)
        c1, _ = sampled_costs(model, grid, lam2, eq.own_bias_deg[k], eq.partner_bias_deg[k])
        here, _ = sampled_costs(model, lam1, lam2, eq.own_bias_deg[k], eq.partner_bias_deg[k])
        assert here <= c1.min() * (1 + 1e-9)
    assert eq.to_dict(0)["equilibrium_start"] == [0.5, 0.5]


def test_no_other_equilibrium_on_the_validate_grid() -> None:
    """The robot-robot model of soie validate: from the middle and from both corners the
    iteration reaches the same fixed point in all 64 conditions."""
    model = SampledModel.robot_robot(paper_defaults())
    b = np.arange(8.0)
    eq = sampled_equilibria(model, np.repeat(b, 8), np.tile(b, 8))
    assert eq.checked and not eq.several.any() and set(eq.status) == {"converged"}


def test_another_equilibrium_is_reported(monkeypatch: pytest.MonkeyPatch) -> None:
    """A coordination game with three symmetric fixed points (x = B(x) at 0.5 and near 0.1
    and 0.9, B(x) = 0.5 + 0.4 tanh(10 (x - 0.5))): the middle start finds 0.5, a corner
    start another, and it is reported."""
    import soie.sampled_equilibrium as se

    def B(x):
        return 0.5 + 0.4 * np.tanh(10.0 * (np.asarray(x) - 0.5))

    def costs(model, l1, l2, b1=None, b2=None):
        l1, l2 = np.broadcast_arrays(np.asarray(l1, float), np.asarray(l2, float))
        return 100.0 * (l1 - B(l2)) ** 2, 100.0 * (l2 - B(l1)) ** 2

    monkeypatch.setattr(se, "sampled_costs", costs)
    model = SampledModel.robot_robot(paper_defaults())
    eq = sampled_equilibria(model, [1.0], [1.0])
    np.testing.assert_allclose(eq.lam[0], [0.5, 0.5], atol=1e-6)
    assert eq.several[0]
    o = eq.other[0]
    # the other point is a fixed point of both best responses, away from the chosen one
    np.testing.assert_allclose(o, [B(o[1]), B(o[0])], atol=1e-6)
    assert np.max(np.abs(o - 0.5)) > 0.3
    assert eq.to_dict(0)["other_equilibrium"] == o.tolist()


def test_reading_everywhere() -> None:
    assert "sampled" in READINGS
    with pytest.raises(InputError, match="both agents"):
        from soie.model import NoiseModel

        one_agent_noise(NoiseModel.create(own_bias_deg=1.0), "sampled")
    p = paper_defaults().with_(own_bias_deg=3.0, partner_bias_deg=1.0)
    r = optimal_impedance(p, reading="sampled")
    assert r.reading == "sampled" and r.period_s == 0.001 and r.partner_lambda is not None
    m = impedance_map([1.0, 3.0], [1.0, 3.0], p, reading="sampled")
    assert m.lambda_[1, 0] == pytest.approx(r.lambda_, abs=1e-6)
    assert m.to_dict()["period_s"] == 0.001 and m.to_dict()["other_equilibria"] == 0


def test_cli_optimize_gives_reading_and_period(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["optimize", "--own-bias", "7.01", "--partner-bias", "2.56", "--reading", "sampled"]
    assert main([*argv, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["reading"] == "sampled" and out["period_s"] == 0.001
    assert 0.0 <= out["lambda"] <= 1.0 and out["equilibrium_start"] == [0.5, 0.5]
    assert main([*argv, "--period-ms", "2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["period_s"] == 0.002
    assert main([*argv, "--period-ms", "3"]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_rig_reading_key_and_period(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    rig = tmp_path / "rig.toml"
    assert main(["rig", "init", "--out", str(rig)]) == 0
    text = rig.read_text()
    assert 'reading = ""' in text and "control_period_s = 0.001" in text
    rig.write_text(
        text.replace('reading = ""', 'reading = "sampled"').replace(
            "control_period_s = 0.001", "control_period_s = 0.002"
        )
    )
    capsys.readouterr()
    assert main(["optimize", "--rig", str(rig), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    # the rig's reading and period, its spring (17.32 Nm/rad) in the model
    assert out["reading"] == "sampled" and out["period_s"] == 0.002
    assert main(["optimize", "--rig", str(rig), "--reading", "paper", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["reading"] == "paper"  # the flag wins
    rig.write_text(text.replace('reading = ""', 'reading = "nonsense"'))
    assert main(["optimize", "--rig", str(rig)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "[control] reading" in err


def test_session_plan_under_the_sampled_reading() -> None:
    from soie.experiments.human_robot import robot_gains
    from soie.session.plan import plan_session

    plan = plan_session("P01", quick=True, reading="sampled")
    assert plan.settings.reading == "sampled" and plan.store_settings["reading"] == "sampled"
    gains = robot_gains(plan.settings)
    soie = gains[gains["controller"] == "SOIE"].set_index("condition")["stiffness_Nm_per_rad"]
    mine = [t for t in plan.specs if t.controller == "SOIE"]
    assert len(mine) == 40
    for spec in mine:
        assert spec.robot_stiffness_Nm_per_rad == pytest.approx(soie[spec.condition])
    assert "reading" not in plan_session("P01", quick=True, trials=12).store_settings


def test_robot_robot_and_human_robot_under_the_sampled_reading() -> None:
    from soie.experiments.human_partner import HumanPartner, sampled_model
    from soie.experiments.human_robot import robot_gains
    from soie.experiments.human_robot_sim import HumanRobotSettings
    from soie.experiments.robot_robot import run_robot_robot

    r = run_robot_robot(quick=True, reading="sampled", controllers=("soie",))
    assert r.impedance_map.reading == "sampled" and r.impedance_map.period_s == 0.001
    # the map models the run's plant: the hand in handle 2 (the members differ)
    assert r.summary["reading"] == "sampled" and r.summary["hand"]
    s = HumanRobotSettings(reading="sampled")
    m = sampled_model(s)
    h = HumanPartner()
    assert m.horizon_s == pytest.approx(20.0) and m.n_samples == 2000
    assert m.dyad.partner.agent.stiffness_Nm_per_rad == h.wrist_stiffness_Nm_per_rad
    assert m.dyad.partner.cost.effort_weight == h.effort_weight
    assert m.dyad.partner.motor_std_Nm == h.motor_std_Nm and m.dyad.own.motor_std_Nm > 0
    g = robot_gains(s)
    soie = g[g["controller"] == "SOIE"].set_index("condition")
    # the robot with the 7.01 deg bias free-rides against the sharper human
    assert soie.loc["NS", "lambda"] == 0.0 and soie.loc["SS", "lambda"] > 0.2
    assert not soie["degenerate"].any()
