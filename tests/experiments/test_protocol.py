"""Tests for soie.experiments.protocol: counts, balance, determinism, the session driver."""

from __future__ import annotations

from collections.abc import Sequence
from itertools import pairwise

import numpy as np
import pandas as pd
import pytest

from soie._errors import InputError
from soie.analysis.emg import Calibration, CalibrationProtocol
from soie.experiments.protocol import (
    CONDITIONS,
    CONTROLLERS,
    CalibrationResult,
    Participant,
    ProtocolSpec,
    TrialSpec,
    cohort_schedule,
    run_session,
    trial_specs,
    williams_square,
)

GAINS = {(c, k): (10.0, 0.1) for c in CONTROLLERS for k in CONDITIONS}


def _blocks(df: pd.DataFrame) -> pd.DataFrame:
    it = df[df["phase"] == "interaction"]
    return it.drop_duplicates(["participant", "block"]).assign(position=lambda d: d["block"] % 4)


def test_paper_counts_per_participant() -> None:
    df = cohort_schedule(12, seed=0)
    assert len(df) == 12 * 90
    for _, s in df.groupby("participant"):
        assert (s["phase"] == "solo").sum() == 10
        assert (s["phase"] == "interaction").sum() == 80
        assert list(s["index"]) == list(range(90))
        # Solo trials come first.
        assert (s["phase"].iloc[:10] == "solo").all()
        it = s[s["phase"] == "interaction"]
        assert sorted(it["block"].unique()) == list(range(8))
        assert (it.groupby("block").size() == 10).all()
        # 4 blocks per controller, in two halves, each condition once per controller.
        per = it.drop_duplicates("block")
        for ctrl in CONTROLLERS:
            b = per[per["controller"] == ctrl]
            assert len(b) == 4 and sorted(b["condition"]) == sorted(CONDITIONS)
            assert b["half"].nunique() == 1
        # Within a block the trial numbers run 0..9 in order.
        for _, blk in it.groupby("block"):
            assert list(blk["trial_in_block"]) == list(range(10))
            assert blk["condition"].nunique() == 1 and blk["controller"].nunique() == 1


def test_noise_levels_follow_the_condition_names() -> None:
    df = cohort_schedule(2, seed=1)
    it = df[df["phase"] == "interaction"]
    assert (it["robot_noisy"] == (it["condition"].str[0] == "N")).all()
    assert (it["human_noisy"] == (it["condition"].str[1] == "N")).all()
    assert set(it.loc[it["robot_noisy"], "robot_bias_deg"]) == {7.01}
    assert set(it.loc[~it["robot_noisy"], "robot_bias_deg"]) == {0.0}
    assert set(it.loc[it["human_noisy"], "human_partner_bias_deg"]) == {3.67}
    assert set(it.loc[~it["human_noisy"], "human_partner_bias_deg"]) == {2.56}


@pytest.mark.parametrize("n", [12, 5, 2])
def test_controller_order_is_balanced(n: int) -> None:
    df = cohort_schedule(n, seed=3)
    first = df.drop_duplicates("participant")["first_controller"].value_counts()
    assert sorted(first.to_list()) == sorted([n - n // 2, n // 2])


def test_condition_positions_are_spread() -> None:
    b = _blocks(cohort_schedule(12, seed=4))
    counts = b.groupby(["controller", "condition", "position"]).size()
    # 12 participants, a 4 x 4 Latin square dealt evenly: every condition in every block
    # position exactly 3 times for each controller.
    assert len(counts) == 2 * 4 * 4
    assert (counts == 3).all()


def test_random_balance_still_covers_every_condition() -> None:
    b = _blocks(cohort_schedule(8, seed=5, spec=ProtocolSpec(balance="random")))
    per = b.groupby(["participant", "controller"])["condition"].apply(sorted)
    assert all(v == sorted(CONDITIONS) for v in per)


def test_schedule_is_deterministic_for_a_seed() -> None:
    a = cohort_schedule(6, seed=7)
    pd.testing.assert_frame_equal(a, cohort_schedule(6, seed=7))
    assert not a.equals(cohort_schedule(6, seed=8))


def test_williams_square_is_latin_and_carryover_balanced() -> None:
    sq = williams_square(4)
    for line in (*sq, *sq.T):
        assert sorted(line) == [0, 1, 2, 3]
    pairs = [(a, b) for row in sq for a, b in pairwise(row)]
    # Each ordered pair of distinct conditions follows once (12 pairs of 4 x 3).
    assert len(set(pairs)) == 12


def test_trial_specs_fill_the_gains() -> None:
    df = cohort_schedule(2, seed=0)
    specs = trial_specs(df, GAINS, participant=1)
    assert len(specs) == 90 and all(s.participant == 1 for s in specs)
    assert specs[0].robot_stiffness_Nm_per_rad == 0.0  # solo: no robot gains
    assert specs[-1].robot_stiffness_Nm_per_rad == 10.0
    with pytest.raises(InputError, match="no robot gains"):
        trial_specs(df, {("SOIE", "SN"): (1.0, 0.0)})


def test_bad_counts_and_names_are_rejected() -> None:
    with pytest.raises(InputError, match="trials_per_block"):
        ProtocolSpec(trials_per_block=0)
    with pytest.raises(InputError, match="unknown condition"):
        ProtocolSpec(conditions=("SN", "XX"))
    with pytest.raises(InputError, match="participants"):
        cohort_schedule(0)


class _Device:
    """A device that runs one trial per call and fails the first countdown of each trial."""

    batch_trials = False

    def __init__(self, *, never_hold: bool = False) -> None:
        self.log: list[str] = []
        self.never_hold = never_hold
        self._held = 0

    def calibrate(self, protocol: CalibrationProtocol) -> CalibrationResult:
        self.log.append("calibrate")
        return CalibrationResult(Calibration(1.0, 0.1), Calibration(1.0, 0.1), protocol.duration_s)

    def time_to_centre(self) -> float:
        self.log.append("centre")
        return 2.0

    def hold_centre(self, seconds: float) -> bool:
        self._held += 1
        ok = not self.never_hold and self._held % 2 == 0
        self.log.append("hold" if ok else "moved")
        return ok

    def run_trials(self, trials: Sequence[TrialSpec]) -> pd.DataFrame:
        assert len(trials) == 1
        self.log.append(f"trial{trials[0].index}")
        return pd.DataFrame({"index": [trials[0].index], "human_error_deg": [1.0]})

    def show_score(self, trial: TrialSpec, error_deg: float) -> None:
        self.log.append("score")


def test_session_gates_every_trial() -> None:
    dev = _Device()
    assert isinstance(dev, Participant)
    specs = trial_specs(cohort_schedule(1, seed=0), GAINS)[:3]
    p = ProtocolSpec()
    res = run_session(dev, specs, spec=p)
    assert dev.log[:6] == ["calibrate", "centre", "moved", "centre", "hold", "trial0"]
    assert dev.log.count("score") == 3
    tl = res.timeline
    assert list(tl["countdown_restarts"]) == [1, 1, 1]
    # Rest 5 s, centre 2 s, a failed countdown (3 s) and a new centring (2 s), the
    # countdown 3 s: 15 s from the end of one trial to the start of the next.
    gaps = tl["start_s"].to_numpy()[1:] - tl["stop_s"].to_numpy()[:-1]
    np.testing.assert_allclose(gaps, 15.0)
    assert tl["start_s"].iloc[0] == pytest.approx(p.calibration.duration_s + 15.0)
    assert res.trials is not None and list(res.trials["index"]) == [0, 1, 2]


def test_session_gives_up_when_the_cursor_never_stays() -> None:
    specs = trial_specs(cohort_schedule(1, seed=0), GAINS)[:1]
    with pytest.raises(InputError, match="never stayed"):
        run_session(_Device(never_hold=True), specs, max_restarts=3)
