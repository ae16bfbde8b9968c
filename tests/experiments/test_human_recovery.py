"""Recovering R and kappa from the time-domain human-human experiment."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from soie import InputError
from soie.experiments.human_human_dyad import DyadSettings
from soie.experiments.human_recovery import (
    FITS,
    FREE,
    TOLERANCE,
    dyad_data,
    recover_from_dyad,
    stimulus_predictor,
)
from soie.model import DEG_PER_RAD
from soie.sim.human import predicted_error_deg, soie_lambda
from soie.sim.senses import cloud_correlation_time_s
from soie.sim.target import HUMAN_ROBOT_TARGET
from soie.sim.visual import cloud_offset_rms_deg

# Short trials and few pairs: the same code path as the 22-pair run.
SMALL = DyadSettings(
    pairs=3, trials_per_block=3, last_trials=2, target=replace(HUMAN_ROBOT_TARGET, duration_s=2.0)
)


def test_the_stimulus_model_against_a_direct_computation() -> None:
    conds = ("SN", "SS", "NS", "NN")
    predict = stimulus_predictor(conds)
    theta = np.array([[4.02, 10.0], [2.0, 25.0]])
    coc, err = predict(theta)
    cloud = cloud_offset_rms_deg()
    for p, (r, kappa) in enumerate(theta):
        for c, cond in enumerate(conds):
            own = cloud if cond[0] == "N" else 0.0
            partner = cloud if cond[1] == "N" else 0.0
            tau = cloud_correlation_time_s()
            kw = dict(
                own_cloud_std_deg=own,
                partner_cloud_std_deg=partner,
                own_cloud_tau_s=tau,
                partner_cloud_tau_s=tau,
            )
            lam = soie_lambda(0.0, 0.0, r, **kw)
            assert coc[p, c] == pytest.approx(float(lam) * DEG_PER_RAD / kappa, rel=1e-6)
            assert err[p, c] == pytest.approx(
                float(predicted_error_deg(0.0, 0.0, lam, **kw)), rel=1e-6
            )


def test_the_felt_model_uses_the_felt_haptic_std() -> None:
    conds = ("SN", "NN")
    felt = [0.3, 0.7]
    coc, _ = stimulus_predictor(conds, haptic_std_deg=felt)(np.array([[4.02, 10.0]]))
    cloud = cloud_offset_rms_deg()
    for c, cond in enumerate(conds):
        own = cloud if cond[0] == "N" else 0.0
        tau = cloud_correlation_time_s()
        lam = soie_lambda(
            0.0, 0.0, 4.02, own_cloud_std_deg=own, own_cloud_tau_s=tau, partner_std_deg=felt[c]
        )
        assert coc[0, c] == pytest.approx(float(lam) * DEG_PER_RAD / 10.0, rel=1e-6)
    with pytest.raises(InputError, match="one haptic std"):
        stimulus_predictor(conds, haptic_std_deg=[0.3])


@pytest.fixture(scope="module")
def small():
    return recover_from_dyad((0, 1), settings=SMALL, n_particles=6, n_iter=4)


def test_verdict_is_computed_from_the_recovered_values(small) -> None:
    d = small.to_dict()
    assert d["truth"] == {"effort_weight": 4.02, "stiffness_gain_per_rad": 10.0}
    for kind in FITS:
        e = d[kind]
        for name in FREE:
            v = e["parameters"][name]
            rel = np.array(v["polished"]) / d["truth"][name] - 1.0
            np.testing.assert_allclose(v["relative_error"], rel, rtol=1e-12)
            assert v["passed"] == bool(np.all(np.abs(rel) <= TOLERANCE))
            assert v["sd"] == pytest.approx(np.std(v["polished"], ddof=1))
        assert e["passed"] == all(e["parameters"][n]["passed"] for n in FREE)
    assert d["passed"] == d["stimulus"]["passed"]
    assert d[FITS[0]]["identifiability"] is not None


def test_cocontraction_only_ignores_the_error(small) -> None:
    # The second fit's objective is its cocontraction misfit alone: the mean over the
    # conditions and the two measures of the squared scaled residual, the error's set to 0,
    # recomputed here from the fitted values, the closed form and the data table.
    only = small.fits["stimulus_cocontraction"][0]
    table = small.data[0]
    conds = tuple(table["condition"])
    pop = SMALL.population
    predict = stimulus_predictor(conds, wrist=pop.wrist, cloud=SMALL.cloud)
    coc, _ = predict(np.array([[only.values[n] for n in FREE]]))
    sd = table["cocontraction_sd_Nm"].to_numpy(dtype=float)
    scale = math.sqrt(np.mean(sd**2))  # the RMS of the sds (the typical spread)
    resid = (coc[0] - table["cocontraction_mean_Nm"].to_numpy(dtype=float)) / scale
    assert only.objective == pytest.approx(0.5 * np.mean(resid**2), rel=1e-9)


def test_data_table_is_the_dyad_table() -> None:
    from soie.experiments.human_human_dyad import simulate_human_human

    dy = simulate_human_human(seed=0, settings=SMALL)
    t = dyad_data(dy)
    assert list(t["condition"]) == list(dy.table["condition"])
    np.testing.assert_array_equal(t["error_mean_deg"], dy.table["error_mean_deg"])
    assert "SIMULATED" in t["source"].iloc[0]


def test_cli_refuses_one_pair(tmp_path) -> None:
    p = subprocess.run(
        [sys.executable, "-m", "soie", "recover-human", "--out", str(tmp_path), "--pairs", "1"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1
    assert "--pairs" in p.stderr


@pytest.mark.slow
def test_recovery_from_the_22_pair_experiment(tmp_path) -> None:
    # The full check: 5 seeds of 22 pairs. Its outcome is reported, not asserted: the
    # verdict must follow from the numbers, and the run must be reproducible.
    p = subprocess.run(
        [sys.executable, "-m", "soie", "recover-human", "--out", str(tmp_path), "--json"],
        capture_output=True,
        text=True,
        timeout=1500,
    )
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    for kind in FITS:
        for name in FREE:
            v = d[kind]["parameters"][name]
            assert len(v["polished"]) == 5
            # The relative errors against the generating values, computed here.
            truth = d["truth"][name]
            np.testing.assert_allclose(
                v["relative_error"], np.array(v["polished"]) / truth - 1.0, rtol=1e-12
            )
            assert v["passed"] == all(abs(x) <= TOLERANCE for x in v["relative_error"])
    # The verdict is the stated criterion on the recovered values, recomputed here: both
    # parameters within 10 % of the generating value in every seed.
    rel = [
        abs(p / d["truth"][n] - 1.0) for n in FREE for p in d[FITS[0]]["parameters"][n]["polished"]
    ]
    assert d["passed"] == (max(rel) <= 0.10)
