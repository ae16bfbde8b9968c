"""The model-plant check: dyad_1khz against the plant, the readings' stated agreements and
disagreements, regrets, determinism and the command line."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from soie.cli import main
from soie.experiments.validate import ValidateResult, run_validate
from soie.experiments.validate_models import (
    SampledMoments,
    compose_steps,
    dyad_1khz,
    reading_moments,
    sampled_sums,
)
from soie.figures.validate import figures
from soie.model import LinearAgent, NoiseModel
from soie.moments import steady_state
from soie.params import paper_defaults
from soie.readings import DEFAULT_MOTOR_STD_NM, one_agent_noise

BIASES = (0.0, 3.0, 7.0)


@pytest.fixture(scope="module")
def small() -> ValidateResult:
    """3 x 3 conditions x 16 controllers x 30 paths, seed 1 (a few seconds)."""
    return run_validate(paths=30, seed=1, biases_deg=BIASES)


def test_dyad_1khz_within_3_standard_errors(small: ValidateResult) -> None:
    t = small.table
    n = len(t)  # 9 conditions x 16 controllers x 2 robots = 288 rows
    for q in ("mean", "variance", "cost"):
        z = t[f"dyad_1khz_{q}_z"].to_numpy(float)
        z = z[np.isfinite(z)]  # (0, 0) rows of the mean: zero error, zero spread
        # If dyad_1khz is the plant's exact law, z is a standard normal: P(|z| > 3) is
        # 0.27 %, 0.8 of 288 rows. The rows share their paths (common random numbers), so
        # the exceedances come in clumps: allow 2 % and none beyond 4 SE. A model error of
        # one SE would push about a sixth of the rows past 3.
        assert np.mean(np.abs(z) > 3.0) <= 0.02, q
        assert np.all(np.abs(z) < 4.0), q
        assert abs(np.mean(z)) < 1.0, q
    assert n == 288


def test_holding_the_feedback_is_what_makes_dyad_1khz_exact(small: ValidateResult) -> None:
    # soie.moments integrates the feedback continuously over the step; the controller holds
    # its torque for 1 ms. On the plant's variance that is a gap of many standard errors.
    t = small.table
    rows = t[t["bias_1_deg"] == 3.0]
    cont, _ = dyad_1khz(
        rows["own_bias_deg"],
        rows["partner_bias_deg"],
        rows["lambda_own"],
        rows["lambda_partner"],
        motor_std_Nm=DEFAULT_MOTOR_STD_NM,
        held_feedback=False,
    )
    meas = rows["measured_variance_deg2"].to_numpy(float)
    se = rows["measured_variance_se_deg2"].to_numpy(float)
    z_cont = (cont.variance[:, 0] - meas) / se
    # continuous feedback damps more than the 1 ms hold: every row's variance is low, by
    # about 5 %, and the 96 rows' mean z is far outside what 96 honest z's give (+-0.31)
    assert np.median(cont.variance[:, 0] / meas - 1.0) < -0.03
    assert np.mean(z_cont) < -1.5
    held = rows["dyad_1khz_variance_z"].to_numpy(float)
    assert abs(np.mean(held)) < 0.6 and abs(np.median(rows["dyad_1khz_variance_ratio"] - 1)) < 0.03


def test_plant_reading_exact_on_the_diagonal() -> None:
    """Equal biases: the partner's error equals its bias at every lambda, as `plant` assumes."""
    p = paper_defaults().with_(motor_std_Nm=DEFAULT_MOTOR_STD_NM)
    agent = LinearAgent.from_params(p.agent)
    lam = np.linspace(0.05, 1.0, 12)
    for b in (1.0, 4.0, 7.0):
        # the plant reading's steady mean is the bias, exactly, at every lambda (model frame
        # q - q*)
        nz = one_agent_noise(
            NoiseModel.create(own_bias_deg=b, partner_bias_deg=b, motor_std_Nm=0.24), "plant"
        )
        ss = steady_state(agent, nz, lam, dt_s=0.01)
        np.testing.assert_allclose(ss.mean[..., 0], b, rtol=1e-12)
        # and in the plant's exact law both robots end at the bias, whatever both lambdas
        l1, l2 = np.meshgrid(lam, lam)
        own, partner = dyad_1khz(b, b, l1, l2, n_samples=10**7)
        np.testing.assert_allclose(own.mean[..., 0], b, rtol=1e-5)
        np.testing.assert_allclose(partner.mean[..., 0], b, rtol=1e-5)


def test_plant_reading_on_the_diagonal_of_the_run(small: ValidateResult) -> None:
    t = small.table
    # The sampled reading's map reaches lambda = 0, so its "low" controller leaves both
    # robots without feedback: a free pair whose measured mean the motor noise moves by
    # tens of degrees (its standard error as large). The rows where some robot feeds back:
    t = t[(t["lambda_own"] > 0) | (t["lambda_partner"] > 0)]
    diag = t[t["bias_1_deg"] == t["bias_2_deg"]]
    off = t[(t["bias_1_deg"] == 7.0) & (t["bias_2_deg"] == 0.0)]
    # over a 10 s trial from zero error only the start-up transient differs: < 0.01 deg
    assert diag["plant_mean_gap_deg"].abs().max() < 0.01
    # off the diagonal the partner's error is not its bias: gaps of degrees
    assert off["plant_mean_gap_deg"].abs().max() > 1.0


def test_paper_reading_disagrees_with_the_plant_at_7_7(small: ValidateResult) -> None:
    """At (7, 7) the paper's own and haptic biases cancel in its model, not in the plant.

    With sigma_zeta = 0.2395 Nm the paper picks lambda* = 0.364 (20.8 Nm/rad); its model
    predicts a mean error of 0.64 deg on the 10 s trial (the steady (h - l) 7 / (h + l)), the
    plant gives 7.00 deg (6.997 with the start-up transient) at every lambda of the run.
    """
    t = small.table
    s = t[(t["bias_1_deg"] == 7.0) & (t["bias_2_deg"] == 7.0) & (t["robot"] == 1)]
    row = s[(s["controller"] == "soie") & (s["reading"] == "paper")].iloc[0]
    # lambda* is the minimum of the paper model's exact cost at (7, 7): a direct scan of
    # that cost on a grid of step 1e-3 (independent of the search's zoom) finds it within
    # one step.
    from soie.cost import exact_cost

    params = paper_defaults().with_(
        own_bias_deg=7.0, partner_bias_deg=7.0, motor_std_Nm=DEFAULT_MOTOR_STD_NM
    )
    agent = LinearAgent.from_params(params.agent)
    noise = NoiseModel.from_params(params.noise)
    grid = np.arange(0.0, 1.0, 1e-3)
    scan = exact_cost(agent, noise, params.cost, grid)
    assert row["lambda_own"] == pytest.approx(grid[int(np.argmin(scan))], abs=1e-3)
    # Its mean error is the steady (h - l) 7 / (h + l) of eq_mean (h = 17.32 Nm/rad in Nm
    # per deg, l = lambda in Nm/deg), up to the 10 s trial's start-up (0.01 deg).
    h, lam = 17.32 / (180 / math.pi), float(row["lambda_own"])
    assert abs(row["paper_mean_error_deg"]) == pytest.approx(
        abs(7 * (h - lam) / (h + lam)), abs=0.01
    )
    assert row["measured_mean_error_deg"] == pytest.approx(7.0, abs=0.01)
    # every lambda where some robot feeds back (the sampled reading's "low", both at 0, is a
    # free pair whose mean the noise moves)
    fb = s[(s["lambda_own"] > 0) | (s["lambda_partner"] > 0)]
    assert len(fb) == len(s) - 1
    np.testing.assert_allclose(fb["measured_mean_error_deg"], 7.0, atol=0.01)
    # the paper's model puts it between -3.7 and +3.7 deg over those lambdas: never near 7
    assert np.all(np.abs(s["paper_mean_gap_deg"]) > 3.0)


def test_regrets_exact_and_confirmed(small: ValidateResult) -> None:
    r = small.regrets
    assert set(r["reading"]) == {"paper", "plant", "dyad", "sampled"}
    assert len(r) == 4 * 9
    # the best response is the best: exact regrets are >= 0 (up to the search's tolerance)
    assert r["regret_exact"].min() > -1e-7
    assert r["confirmed"].mean() >= 0.9
    eq = r[r["reading"] == "sampled"]
    assert eq["regret_exact"].abs().max() < 1e-6  # the fixed point is its own best response
    # a robot with a 7 deg bias against an unbiased partner loses most of its cost at
    # every reading's lambda*: its best response is almost limp
    worst = r[(r["bias_1_deg"] == 7.0) & (r["bias_2_deg"] == 0.0) & (r["reading"] == "paper")]
    assert worst["regret_mc"].iloc[0] > 0.5
    assert worst["lambda_best_1"].iloc[0] < 0.05


def test_summary_keys(small: ValidateResult) -> None:
    s = small.summary
    assert s["conditions"] == 9 and s["paths"] == 30
    # the readings' rows, then dyad_1khz (the consistency check, kept for its readers)
    assert list(s["models"]) == ["paper", "plant", "dyad", "sampled", "dyad_1khz"]
    assert set(s["models"]["sampled"]) == set(s["models"]["dyad"])
    for v in s["models"].values():
        for key in (
            "worst_mean_error_gap_deg",
            "worst_cost_rel_gap",
            "median_cost_rel_gap",
            "worst_regret_rel",
        ):
            assert v[key] is None or math.isfinite(v[key])
    assert s["linear_regime"]["max_mean_feedback_Nm"] < s["linear_regime"]["motor_limit_Nm"]


def test_same_seed_same_result() -> None:
    a = run_validate(paths=5, seed=3, biases_deg=(0.0, 5.0), readings=["plant"])
    b = run_validate(paths=5, seed=3, biases_deg=(0.0, 5.0), readings=["plant"])
    pd.testing.assert_frame_equal(a.table, b.table)
    pd.testing.assert_frame_equal(a.regrets, b.regrets)
    c = run_validate(paths=5, seed=4, biases_deg=(0.0, 5.0), readings=["plant"])
    assert not np.array_equal(c.table["measured_cost"], a.table["measured_cost"])


def test_sampled_sums_match_the_step_by_step_recursion() -> None:
    rng = np.random.default_rng(0)
    lam = np.array([[0.3, 0.7], [0.0, 0.5], [0.0, 0.0], [1.0, 1.0]])  # (0, 0): a free mass
    own, _ = dyad_1khz(
        np.array([2.0, 0.0, 1.0, 7.0]),
        np.array([5.0, 3.0, 1.0, 0.0]),
        lam[:, 0],
        lam[:, 1],
        motor_std_Nm=0.1,
        n_samples=300,
    )
    # the same sums by a plain loop over the exact 10 ms map of a random stable system
    A = rng.normal(size=(3, 4, 4))
    Phi = 0.9 * A / np.max(np.abs(np.linalg.eigvals(A)), axis=-1)[:, None, None]
    g = rng.normal(size=(3, 4))
    Wh = rng.normal(size=(3, 4, 4))
    W = Wh @ np.swapaxes(Wh, -1, -2)
    P1, g1, W1 = compose_steps(Phi, g, W, 3)
    mean, var, second = sampled_sums(P1, g1, W1, 50)
    m, P = np.zeros((3, 4)), np.zeros((3, 4, 4))
    sm, sv, s2 = np.zeros((3, 4)), np.zeros((3, 4)), np.zeros((3, 4))
    for _ in range(50):
        for _ in range(3):
            m = np.einsum("bij,bj->bi", Phi, m) + g
            P = Phi @ P @ np.swapaxes(Phi, -1, -2) + W
        d = np.diagonal(P, axis1=-2, axis2=-1)
        sm, sv, s2 = sm + m, sv + d, s2 + d + m * m
    np.testing.assert_allclose(mean, sm / 50, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(var, sv / 50, rtol=1e-9)
    np.testing.assert_allclose(second, s2 / 50, rtol=1e-9)
    assert isinstance(own, SampledMoments) and np.all(np.isfinite(own.second))
    assert own.variance[2, 0] > own.variance[3, 0]  # the free mass wanders


def test_reading_models_frames() -> None:
    p = paper_defaults().with_(motor_std_Nm=0.0)
    # alone-ish (partner bias 0), a positive own bias is a positive plant-frame error in
    # every reading
    for r in ("paper", "plant", "dyad"):
        mom = reading_moments(r, p, 5.0, 0.0, 0.5, 0.5)
        assert mom.mean[0] > 0.0, r


def test_figures(small: ValidateResult) -> None:
    figs = figures(small)
    assert set(figs) == {
        "validate_mean_error",
        "validate_cost",
        "validate_variance",
        "regret_map_paper",
        "regret_map_plant",
        "regret_map_dyad",
        "regret_map_sampled",
    }
    import matplotlib.pyplot as plt

    for f in figs.values():
        plt.close(f)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--paths", "2"], "--paths must be >= 3"),
        (["--paths", "0"], "must be >= 1"),
        (["--reading", "nonsense"], "unknown reading"),
        (["--motor-std", "-1"], "--motor-std"),
        (["--motor-std", "inf"], "--motor-std"),
        (["--seed", "-3"], "must be >= 0"),
    ],
)
def test_cli_bad_input_one_line_exit_2(
    tmp_path: object, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    with pytest.raises(SystemExit) as exc:
        rc = main(["validate", "--out", str(tmp_path), *argv])
        raise SystemExit(rc)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err


def test_cli_out_is_a_file(tmp_path: object, capsys: pytest.CaptureFixture[str]) -> None:
    from pathlib import Path

    f = Path(str(tmp_path)) / "file"
    f.write_text("x")
    assert main(["validate", "--out", str(f)]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_cli_run_writes_the_outputs(tmp_path: object, capsys: pytest.CaptureFixture[str]) -> None:
    from pathlib import Path

    out = Path(str(tmp_path)) / "v"
    rc = main(["validate", "--out", str(out), "--paths", "3", "--reading", "plant", "--json"])
    assert rc == 0
    s = json.loads(capsys.readouterr().out)
    assert s["conditions"] == 64 and s["paths"] == 3 and s["readings"] == ["plant"]
    assert set(s["models"]) == {"paper", "plant", "dyad", "sampled", "dyad_1khz"}
    assert s["models"]["paper"]["worst_regret_rel"] is None  # its controllers did not run
    for name in (
        "validate.parquet",
        "validate.csv",
        "regret.parquet",
        "regret.csv",
        "summary.json",
        "validate_mean_error.png",
        "validate_cost.png",
        "regret_map_plant.png",
    ):
        assert (out / name).is_file(), name
    assert len(pd.read_parquet(out / "validate.parquet")) == 64 * 4 * 2  # plant: 4 controllers
