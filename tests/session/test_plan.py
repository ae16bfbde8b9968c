"""Session plans: the protocol's trial list, counterbalancing, participant IDs, session ids."""

from __future__ import annotations

import math

import numpy as np
import pytest

from soie._errors import InputError
from soie.session.plan import (
    QUICK,
    participant_number,
    plain_value,
    plan_session,
    planned_spec,
    session_id,
    split_session_id,
)


def test_plan_is_the_protocol() -> None:
    plan = plan_session("P01")
    specs = plan.specs
    assert len(specs) == 90 and [s.index for s in specs] == list(range(90))
    assert [s.phase for s in specs[:10]] == ["solo"] * 10
    inter = specs[10:]
    # 8 blocks of 10; each half one controller; each condition once per half.
    for b in range(8):
        block = inter[10 * b : 10 * b + 10]
        assert {s.block for s in block} == {b} and len({s.condition for s in block}) == 1
    halves = [{s.controller for s in inter[:40]}, {s.controller for s in inter[40:]}]
    assert halves in ([{"SOIE"}, {"HIC"}], [{"HIC"}, {"SOIE"}])
    assert sorted(s.condition for s in inter[:40:10]) == ["NN", "NS", "SN", "SS"]
    assert all(s.duration_s == 20.0 for s in specs)
    assert plan.planned[0]["participant_id"] == "P01"
    assert plan.planned[0]["first_controller"] in ("SOIE", "HIC")
    quick = plan_session("P01", quick=True, trials=12)
    assert len(quick.specs) == 12 and all(s.duration_s == QUICK["trial_s"] for s in quick.specs)
    # The same order as the full plan: --trials only cuts it short.
    assert [s.condition for s in quick.specs] == [s.condition for s in specs[:12]]


def test_controller_order_is_counterbalanced_over_the_cohort() -> None:
    first = [
        plan_session(f"P{i:02d}", trials=11).planned[0]["first_controller"] for i in range(1, 13)
    ]
    assert first.count("SOIE") == first.count("HIC") == 6


@pytest.mark.parametrize(
    ("pid", "match"),
    [
        ("P00", "1..12"),
        ("P13", "1..12"),
        ("alice", "end in the participant's number"),
        ("../P01", "letters, digits"),
        ("", "letters, digits"),
        ("P 1", "letters, digits"),
    ],
)
def test_bad_participant_ids_are_refused(pid: str, match: str) -> None:
    with pytest.raises(InputError, match=match):
        participant_number(pid)


def test_participant_numbers() -> None:
    assert participant_number("P01") == 0
    assert participant_number("7") == 6
    assert participant_number("site-B_12") == 11
    assert participant_number("P20", cohort=24) == 19


def test_session_ids_round_trip() -> None:
    sid = session_id("human-robot", "P07")
    assert sid == "human-robot-P07" and split_session_id(sid) == ("human-robot", "P07")
    assert split_session_id("other-P07") == ("", "other-P07")
    rr = session_id("robot-robot", "R01")
    assert rr == "robot-robot-R01" and split_session_id(rr) == ("robot-robot", "R01")
    with pytest.raises(InputError, match="unknown protocol"):
        session_id("human-dog", "P07")


def test_the_stored_plan_gives_back_the_specs() -> None:
    plan = plan_session("P03", quick=True, trials=12, device="udp://127.0.0.1:9")
    assert plan.device_kind == "udp" and plan.store_settings["device"] == "udp"
    assert [planned_spec(p) for p in plan.planned] == plan.specs
    with pytest.raises(InputError, match="unknown device"):
        plan_session("P03", device="usb")
    with pytest.raises(InputError, match="udp://HOST:PORT"):
        plan_session("P03", device="udp://127.0.0.1")


def test_plain_values() -> None:
    got = [plain_value(v) for v in (np.bool_(True), np.int64(3), np.float32(0.5), "a", None)]
    assert got == [True, 3, 0.5, "a", None]
    assert [type(v) for v in got[:3]] == [bool, int, float]
    assert plain_value(("x",)) == "('x',)"
    assert math.isnan(plain_value(np.float64("nan")))
