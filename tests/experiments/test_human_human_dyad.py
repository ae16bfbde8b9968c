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


def test_pair_effects_against_a_hand_computation() -> None:
    """A table built by hand whose effects are known: no groupby repeated here."""
    # Pair 0: SN 4, SS 3, NS 2, NN 1; pair 1: SN 8, SS 3, NS 2, NN 3 (cocontraction, Nm).
    # Participant 1 of each pair adds 1 everywhere (it cancels in every effect); the first
    # trial of each block is 100 and must be left out (last_trials = 2 of 3).
    values = {0: {"SN": 4, "SS": 3, "NS": 2, "NN": 1}, 1: {"SN": 8, "SS": 3, "NS": 2, "NN": 3}}
    rows = []
    for pair, conds in values.items():
        for cond, v in conds.items():
            for participant in (0, 1):
                for k in range(3):
                    x = 100.0 if k == 0 else v + participant
                    rows.append(
                        {
                            "condition": cond,
                            "pair": pair,
                            "participant": participant,
                            "trial_in_block": k,
                            "cocontraction_Nm": x,
                            "error_deg": 10 * x,
                        }
                    )
    eff = pair_effects(pd.DataFrame(rows), last_trials=2)
    d = eff["cocontraction_Nm"]
    # own = (SN + SS)/2 - (NS + NN)/2: pair 0 2, pair 1 3; partner = (SN + NN)/2 -
    # (SS + NS)/2: pair 0 0, pair 1 3. Means 2.5 and 1.5; SEs sd/sqrt(2) = 0.5 and 1.5.
    assert d["own_noise_effect"] == pytest.approx(2.5, rel=1e-12)
    assert d["own_noise_effect_se"] == pytest.approx(0.5, rel=1e-12)
    assert d["partner_noise_effect"] == pytest.approx(1.5, rel=1e-12)
    assert d["partner_noise_effect_se"] == pytest.approx(1.5, rel=1e-12)
    # One-sample t with 1 degree of freedom (a Cauchy): t = 5, p = 1 - 2 atan(5) / pi.
    assert d["own_noise_effect_p"] == pytest.approx(1 - 2 * math.atan(5.0) / math.pi, rel=1e-9)
    assert eff["error_deg"]["own_noise_effect"] == pytest.approx(25.0, rel=1e-12)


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
