"""Tests for soie.experiments.human_human: Fig. 3 prediction, synthetic data, the fit, the run."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from soie.data import dataset_path, read_dataset
from soie.experiments.human_data import CONDITIONS, DATA_COLUMNS, noise_pattern
from soie.experiments.human_human import (
    fit_human,
    make_synthetic_dataset,
    predict_conditions,
    predict_human_human,
    run_human_human,
)
from soie.params import CostParams
from soie.sim.human import HumanHyper, WristParams, cocontraction_from_lambda

TRUTH = HumanHyper()  # the hyper-parameters the shipped data were made with


@pytest.fixture(scope="module")
def shipped() -> pd.DataFrame:
    return read_dataset("synthetic_human_human")


def test_shipped_data_is_the_generator_output_and_labelled(shipped: pd.DataFrame) -> None:
    assert "synthetic" in Path(dataset_path("synthetic_human_human")).name
    assert shipped["source"].str.contains("SYNTHETIC").all()
    made = make_synthetic_dataset(seed=0)
    # The CSV stores the generator's values written with 6 significant digits.
    pd.testing.assert_frame_equal(shipped, made, check_exact=False, rtol=1e-9)
    assert list(shipped.columns[: len(DATA_COLUMNS)]) == list(DATA_COLUMNS)


def test_synthetic_means_are_the_model_at_the_truth(shipped: pd.DataFrame) -> None:
    pred = predict_human_human(TRUTH)
    # Rounded to 6 significant digits.
    np.testing.assert_allclose(
        shipped["cocontraction_mean_Nm"], pred["cocontraction_Nm"], rtol=1e-5
    )
    np.testing.assert_allclose(shipped["error_mean_deg"], pred["error_deg"], rtol=1e-5)
    assert (shipped["cocontraction_sd_Nm"] > 0).all() and (shipped["n"] == 44).all()


def test_fig3_pattern_of_the_model() -> None:
    pred = predict_human_human()
    pat = noise_pattern(pred)
    # The paper's Fig. 3: cocontraction falls with own visual noise and rises with the
    # partner's. (Which effect is larger is reported in the summary, not asserted.)
    assert pat["falls_with_own_noise"] and pat["rises_with_partner_noise"]
    assert set(pat["ordering"].split(" > ")) == set(CONDITIONS)
    # Cocontraction is lambda (180/pi) / kappa.
    np.testing.assert_allclose(
        pred["cocontraction_Nm"], cocontraction_from_lambda(pred["lambda"], gain_per_rad=10.0)
    )


def test_hyper_parameters_are_identifiable() -> None:
    w, c = WristParams(), CostParams()
    x0 = TRUTH.as_array()

    def f(x: np.ndarray) -> np.ndarray:
        lam, err = predict_conditions(x[:1], x[1:2], x[2:3], CONDITIONS, wrist=w, cost=c)
        return np.concatenate([cocontraction_from_lambda(lam[0]), err[0]])

    jac = np.column_stack([(f(x0 + h) - f(x0 - h)) / 2e-4 for h in 1e-4 * np.eye(3)])
    s = np.linalg.svd(jac / np.abs(f(x0))[:, None], compute_uv=False)
    # 8 numbers (4 conditions x 2 measures), 3 parameters: full rank. The smallest
    # singular value is about 1/20 of the largest (both biases and R up together barely
    # change lambda*, which depends on delta/sqrt(R); only the error sets the scale).
    assert s[-1] > 0.01 * s[0]


def test_fit_recovers_the_synthetic_hyper_parameters(shipped: pd.DataFrame) -> None:
    """Self-consistency check, not a validation: the data were made by this very model.

    The shipped means are the closed-form model's own output at Table I, so recovering
    Table I shows only that the swarm, the polish and the search coordinates reach the
    minimum of the model's objective; it says nothing about whether the model fits humans.
    """
    fit = fit_human(shipped, seed=0, n_particles=12, n_iter=25)
    # Swarm, then least squares. The data are the model's output rounded to 6 significant
    # digits (relative 5e-7); with a condition number of about 20 that moves the optimum
    # by about 1e-5 relative, and lambda* itself is resolved to about 1e-6. 1e-3 leaves
    # two orders of magnitude of margin.
    assert fit.hyper.sharp_bias_deg == pytest.approx(TRUTH.sharp_bias_deg, rel=1e-3)
    assert fit.hyper.noisy_bias_deg == pytest.approx(TRUTH.noisy_bias_deg, rel=1e-3)
    assert fit.hyper.effort_weight == pytest.approx(TRUTH.effort_weight, rel=1e-3)
    assert fit.polished.improved and fit.objective < 1e-8


def test_swarm_alone_recovers_the_hyper_parameters(shipped: pd.DataFrame) -> None:
    """Self-consistency of the swarm alone on data made by the same model (see above)."""
    fit = fit_human(shipped, seed=0, polish=False)
    # The swarm alone (24 particles, 60 iterations, as the paper fits by PSO only) stops
    # short along the weak direction of test_hyper_parameters_are_identifiable: over
    # seeds 0-4 it ends within 4 % of the truth on every parameter. 8 % is twice that.
    for got, want in zip(fit.hyper.as_array(), TRUTH.as_array(), strict=True):
        assert got == pytest.approx(want, rel=0.08)
    assert not fit.polished.improved and not fit.polished.ran


def test_fit_on_a_subset_of_conditions(shipped: pd.DataFrame) -> None:
    fit = fit_human(
        shipped[shipped["condition"].isin(["SS", "NN", "SN"])], seed=1, n_particles=10, n_iter=15
    )
    assert list(fit.prediction["condition"]) == ["SN", "SS", "NN"]
    assert np.isfinite(fit.objective)


def test_run_human_human_is_deterministic_and_saves(tmp_path: Path) -> None:
    a = run_human_human(seed=2, quick=True)
    b = run_human_human(seed=2, quick=True)
    assert a.summary == b.summary
    s = a.summary
    assert s["synthetic_data"] and "SYNTHETIC" in s["data"]
    assert set(s["prediction"]) == set(CONDITIONS)
    assert s["truth"]["sharp_bias_deg"] == 2.56
    from soie.figures.fig3_human_human import result_figure

    paths = a.save(tmp_path, figure=result_figure(a))
    assert paths["figure"].name == "fig3_synthetic.png" and paths["figure"].stat().st_size > 0
    assert json.loads((tmp_path / "summary.json").read_text())["fit"]["seed"] == 2


def test_fit_reports_swarm_polish_and_seed_spread(shipped: pd.DataFrame) -> None:
    fit = fit_human(shipped, seed=3, n_particles=8, n_iter=12, n_seeds=5)
    d = fit.to_dict()
    sw, po, ss = d["swarm"], d["polished"], d["seed_spread"]
    # The swarm's own best is the run's, before the polish; the polish never makes it worse.
    assert sw["objective"] == fit.swarm.fun and po["objective"] <= sw["objective"]
    assert po["ran"] and po["improved"] == (po["objective"] < sw["objective"])
    assert d["swarm_best"]["effort_weight"] == sw["effort_weight"]
    trace = np.asarray(sw["trace"])
    assert trace.size == sw["n_iter"] + 1 and np.all(np.diff(trace) <= 0)
    assert trace[-1] == sw["objective"]
    assert ss["seeds"] == [3, 4, 5, 6, 7]
    for name in ("sharp_bias_deg", "noisy_bias_deg", "effort_weight"):
        st = ss["parameters"][name]
        v = np.asarray(st["values"])
        assert v.size == 5 and v[0] == sw[name]  # seed 3 is the main run's swarm
        # The same numbers through numpy: exact up to summation order (1e-12 relative).
        np.testing.assert_allclose(
            [st["mean"], st["sd"], st["min"], st["max"]],
            [v.mean(), v.std(ddof=1), v.min(), v.max()],
            rtol=1e-12,
        )
    # Each seed's swarm is its own run: seed 4 alone gives seed_spread's second value.
    one = fit_human(shipped, seed=4, n_particles=8, n_iter=12, polish=False)
    assert one.hyper.effort_weight == ss["parameters"]["effort_weight"]["values"][1]


def test_fit_with_kappa_free_and_biases_fixed(shipped: pd.DataFrame) -> None:
    fit = fit_human(
        shipped, seed=0, n_particles=8, n_iter=15, free="effort_weight,kappa", identify=True
    )
    assert fit.result.free == ("effort_weight", "stiffness_gain_per_rad")
    assert fit.result.fixed == {"sharp_bias_deg": 2.56, "noisy_bias_deg": 3.67}
    assert fit.hyper.sharp_bias_deg == 2.56
    # Self-consistency again (the data are this model's at R = 4.02, kappa = 10); see
    # tests/fit for the tolerance of the polish.
    assert fit.hyper.effort_weight == pytest.approx(4.02, rel=1e-3)
    assert fit.stiffness_gain_per_rad == pytest.approx(10.0, rel=1e-3)
    assert fit.result.identifiability is not None
    assert fit.result.identifiability["profiles"]["effort_weight"]["kind"] == "slice"
