"""The time-domain human-human experiment (soie.experiments.human_human_dyad)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from soie import InputError
from soie.experiments.human_human_dyad import (
    BLOCKS,
    DyadSettings,
    condition_table,
    pair_effects,
    simulate_human_human,
)
from soie.sim.target import HUMAN_ROBOT_TARGET

# 2 s trials keep the 1 kHz simulation short; the protocol and the code path are the same.
SMALL = DyadSettings(
    pairs=3,
    trials_per_block=3,
    last_trials=2,
    target=replace(HUMAN_ROBOT_TARGET, duration_s=2.0),
)


@pytest.fixture(scope="module")
def small():
    return simulate_human_human(seed=3, settings=SMALL)


def test_shape_and_conditions(small) -> None:
    tr = small.trials
    assert len(tr) == SMALL.pairs * len(BLOCKS) * SMALL.trials_per_block * 2
    # Block XY: partner 0 is in XY, partner 1 in YX.
    for block, cond, partner in (("SN", "SN", 0), ("SN", "NS", 1), ("NN", "NN", 1)):
        sel = tr[(tr["block"] == block) & (tr["partner"] == partner)]
        assert set(sel["condition"]) == {cond}
    assert list(small.table["condition"]) == list(BLOCKS)
    assert (small.table["pairs"] == SMALL.pairs).all()
    assert np.isfinite(small.table.drop(columns="condition").to_numpy(dtype=float)).all()


def test_learning_rule_is_the_running_mean_of_what_was_felt(small) -> None:
    tr = small.trials
    for (_, _, _), g in tr.groupby(["pair", "block", "partner"]):
        g = g.sort_values("trial_in_block")
        felt_b = g["felt_haptic_bias_deg"].to_numpy()
        felt_s = g["felt_haptic_std_deg"].to_numpy()
        est_b = g["haptic_bias_estimate_deg"].to_numpy()
        est_s = g["haptic_std_estimate_deg"].to_numpy()
        assert est_b[0] == 0.0 and est_s[0] == pytest.approx(0.05)  # the prior
        for j in range(1, len(g)):
            assert est_b[j] == pytest.approx(felt_b[:j].mean(), rel=1e-12, abs=1e-15)
            assert est_s[j] == pytest.approx(felt_s[:j].mean(), rel=1e-12)


def test_table_is_the_mean_over_pairs_of_the_last_trials(small) -> None:
    tr = small.trials
    last = tr[tr["trial_in_block"] >= SMALL.trials_per_block - SMALL.last_trials]
    for cond in BLOCKS:
        sel = last[last["condition"] == cond]
        per_pair = sel.groupby(["pair", "participant"])["error_deg"].mean().groupby("pair").mean()
        row = small.table.set_index("condition").loc[cond]
        assert row["error_mean_deg"] == pytest.approx(per_pair.mean(), rel=1e-12)
        assert row["error_se_deg"] == pytest.approx(
            per_pair.std(ddof=1) / math.sqrt(len(per_pair)), rel=1e-12
        )


def test_pair_effects_against_a_hand_computation(small) -> None:
    eff = pair_effects(small.trials, SMALL.last_trials)
    tr = small.trials
    last = tr[tr["trial_in_block"] >= SMALL.trials_per_block - SMALL.last_trials]
    w = (
        last.groupby(["condition", "pair", "participant"])["cocontraction_Nm"]
        .mean()
        .groupby(["condition", "pair"])
        .mean()
        .unstack("condition")
    )
    own = 0.5 * (w["SN"] + w["SS"]) - 0.5 * (w["NS"] + w["NN"])
    from scipy import stats

    d = eff["cocontraction_Nm"]
    assert d["own_noise_effect"] == pytest.approx(own.mean(), rel=1e-12)
    assert d["own_noise_effect_se"] == pytest.approx(own.std(ddof=1) / math.sqrt(len(own)))
    assert d["own_noise_effect_p"] == pytest.approx(stats.ttest_1samp(own, 0.0).pvalue)


def test_same_seed_same_bits_and_chunking_does_not_matter(small) -> None:
    again = simulate_human_human(seed=3, settings=replace(SMALL, chunk_trials=5))
    pd.testing.assert_frame_equal(small.trials, again.trials, check_exact=True)
    other = simulate_human_human(seed=4, settings=SMALL)
    assert not np.array_equal(small.trials["error_deg"], other.trials["error_deg"])


def test_condition_table_needs_the_measured_trials(small) -> None:
    t = condition_table(small.trials, 1)
    assert (t["pairs"] == SMALL.pairs).all()


def test_settings_validate() -> None:
    with pytest.raises(InputError, match="pairs"):
        DyadSettings(pairs=1)
    with pytest.raises(InputError, match="last_trials"):
        DyadSettings(trials_per_block=3, last_trials=4)
    with pytest.raises(InputError, match="spring"):
        DyadSettings(spring_Nm_per_rad=0.0)
    with pytest.raises(InputError, match="seed"):
        simulate_human_human(seed=-1, settings=SMALL)
