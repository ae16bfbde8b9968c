"""The stream conventions: the marker vocabulary, EMG channel choice and EMG units."""

from __future__ import annotations

import json

import pytest

from soie._errors import InputError
from soie.data.streams import (
    EVENTS,
    decode_marker,
    emg_unit_scale,
    encode_marker,
    parse_emg_channels,
    select_emg_channels,
)


def test_markers_round_trip_in_a_fixed_key_order() -> None:
    text = encode_marker("trial_start", controller="soie", trial=3, condition="NS", block=2)
    assert (
        text == '{"event":"trial_start","trial":3,"condition":"NS","controller":"soie","block":2}'
    )
    marker = decode_marker(text)
    assert marker.event == "trial_start"
    assert marker.fields == {"trial": 3, "condition": "NS", "controller": "soie", "block": 2}
    assert decode_marker(encode_marker("hold_end", direction="extension", level_Nm=3)).fields == {
        "direction": "extension",
        "level_Nm": 3.0,
    }
    end = decode_marker(encode_marker("trial_end", trial=0, valid=False, reason="EMG lost"))
    assert end.fields["reason"] == "EMG lost" and end.fields["valid"] is False


@pytest.mark.parametrize(
    ("event", "fields", "match"),
    [
        ("trial_begin", {}, "unknown marker event"),
        ("trial_start", {"trial": 1, "condition": "NS"}, "needs the field"),
        ("trial_start", {"trial": -1, "condition": "NS", "controller": "x"}, "integer >= 0"),
        ("trial_end", {"trial": 1, "valid": "yes"}, "true or false"),
        ("hold_start", {"direction": "pronation", "level_Nm": 1}, "flexion, extension"),
        ("hold_start", {"direction": "flexion", "level_Nm": -1}, ">= 0 Nm"),
        ("hold_start", {"direction": "flexion", "level_Nm": float("nan")}, ">= 0 Nm"),
        ("session_start", {"session": "", "participant": "P1"}, "non-empty string"),
        ("session_end", {"session": "S", "note": [1]}, "JSON string, number"),
    ],
)
def test_bad_markers_are_one_line(event: str, fields: dict, match: str) -> None:
    with pytest.raises(InputError, match=match) as info:
        encode_marker(event, **fields)
    assert "\n" not in str(info.value)
    with pytest.raises(InputError, match=match):
        decode_marker(json.dumps({"event": event, **fields}))


@pytest.mark.parametrize("text", ["", "hold_start", "[1, 2]", '{"direction": "flexion"}'])
def test_not_a_marker(text: str) -> None:
    with pytest.raises(InputError, match="not a JSON object"):
        decode_marker(text)


def test_every_event_has_required_fields_listed() -> None:
    assert set(EVENTS) >= {"session_start", "trial_start", "trial_end", "hold_start"}


def test_emg_channels() -> None:
    assert parse_emg_channels("FCR, ECRL") == ("FCR", "ECRL")
    assert parse_emg_channels("3,0") == (3, 0)
    for bad in ("FCR", "FCR,FCR", "a,b,c", ",1"):
        with pytest.raises(InputError, match="two different channels"):
            parse_emg_channels(bad)
    labels: list[str | None] = ["EEG1", "ECRL", "FCR", None]
    assert select_emg_channels(("FCR", "ECRL"), labels, 4) == (2, 1)
    assert select_emg_channels(("fcr", 3), labels, 4) == (2, 3)
    assert select_emg_channels((0, 1), None, 2) == (0, 1)
    with pytest.raises(InputError, match="not a channel label of stream 'amp'"):
        select_emg_channels(("FDS", "ECRL"), labels, 4, stream="amp")
    with pytest.raises(InputError, match="out of range"):
        select_emg_channels((0, 4), labels, 4)
    with pytest.raises(InputError, match="same channel"):
        select_emg_channels(("FCR", 2), labels, 4)
    with pytest.raises(InputError, match="several channels"):
        select_emg_channels(("a", 0), ["A", "A", "x"], 3)


def test_emg_units() -> None:
    assert emg_unit_scale(None) == emg_unit_scale("") == emg_unit_scale("mV") == 1.0
    assert emg_unit_scale("microvolts") == emg_unit_scale("\u00b5V") == emg_unit_scale("uV") == 1e-3
    assert emg_unit_scale("V") == 1e3
    with pytest.raises(InputError, match="not a voltage"):
        emg_unit_scale("counts")
