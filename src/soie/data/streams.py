"""Stream conventions shared by the live LSL link and recorded XDF files.

One definition each, used by :mod:`soie.device.lsl` (live streams) and :mod:`soie.data.xdf`
(LabRecorder files): the marker vocabulary, the choice of the EMG channels and EMG units.

Markers
-------
A session publishes its events on a Lab Streaming Layer marker stream
(:class:`soie.device.lsl_outlets.MarkerOutlet`, name :data:`MARKER_STREAM_NAME`, type ``Markers``,
one string channel, irregular rate), so that a lab's other recorders (LabRecorder and its
XDF file) hold them on the same clock as the EMG; :mod:`soie.data.xdf` reads them back.

Each marker is one JSON object on one line, ``{"event": EVENT, FIELD: VALUE, ...}``, keys in
the order below, compact separators. The events and their required fields:

=====================  ================================================================
``session_start``      ``session`` (str), ``participant`` (str)
``session_end``        ``session`` (str)
``calibration_start``  ``participant`` (str): the isometric calibration holds begin
``calibration_end``    ``participant`` (str)
``hold_start``         ``direction`` (``"flexion"`` or ``"extension"``), ``level_Nm``
                       (float >= 0, the requested torque magnitude)
``hold_end``           ``direction``, ``level_Nm``: the same values as its ``hold_start``
``trial_start``        ``trial`` (int >= 0), ``condition`` (str, e.g. ``"NS"``),
                       ``controller`` (str, e.g. ``"soie"``)
``trial_end``          ``trial`` (int >= 0), ``valid`` (bool); optional ``reason`` (str,
                       why an invalid trial is invalid)
=====================  ================================================================

Any other field (a block number, a note) may be added: its value must be a JSON string,
number, boolean or null. For example::

    {"event":"hold_start","direction":"flexion","level_Nm":2.0}
    {"event":"trial_end","trial":3,"valid":false,"reason":"EMG stream lost"}

EMG channels
------------
An EMG stream may carry any number of channels; soie reads two, the wrist flexor (FCR) and
the extensor (ECRL), chosen by their labels in the stream's description
(``<desc><channels><channel><label>``) or by their 0-based indices
(:func:`parse_emg_channels`, :func:`select_emg_channels`). Values are converted to mV from
the channel's ``<unit>`` (:func:`emg_unit_scale`); a channel without a unit is taken as mV.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from soie._errors import InputError

__all__ = [
    "DEFAULT_EMG_CHANNELS",
    "DIRECTIONS",
    "EVENTS",
    "MARKER_STREAM_NAME",
    "MARKER_STREAM_TYPE",
    "Marker",
    "decode_marker",
    "emg_unit_scale",
    "encode_marker",
    "parse_emg_channels",
    "select_emg_channels",
]

#: Default name of the session's LSL marker stream.
MARKER_STREAM_NAME = "soie-markers"
#: LSL content type of the marker stream (LabRecorder's convention).
MARKER_STREAM_TYPE = "Markers"
#: The calibration hold directions, as in :class:`soie.analysis.emg.CalibrationProtocol`.
DIRECTIONS: tuple[str, ...] = ("flexion", "extension")
#: Each event and its required fields, in the order they are written.
EVENTS: dict[str, tuple[str, ...]] = {
    "session_start": ("session", "participant"),
    "session_end": ("session",),
    "calibration_start": ("participant",),
    "calibration_end": ("participant",),
    "hold_start": ("direction", "level_Nm"),
    "hold_end": ("direction", "level_Nm"),
    "trial_start": ("trial", "condition", "controller"),
    "trial_end": ("trial", "valid"),
}


@dataclass(frozen=True)
class Marker:
    """One decoded event marker.

    Attributes
    ----------
    event : str
        One of :data:`EVENTS`.
    fields : dict
        Its fields by name (required ones first), plain JSON values; ``level_Nm`` in Nm.
    """

    event: str
    fields: dict[str, Any] = field(default_factory=dict)


def _check_value(event: str, name: str, value: Any) -> Any:
    """One field's value, checked (and normalised: level_Nm to float, trial to int)."""
    where = f"marker {event!r} field {name!r}"
    if name in ("session", "participant", "condition", "controller", "reason"):
        if not isinstance(value, str) or (name != "reason" and not value.strip()):
            raise InputError(f"{where} must be a non-empty string, got {value!r}")
        return value
    if name == "direction":
        if value not in DIRECTIONS:
            raise InputError(f"{where} must be one of {', '.join(DIRECTIONS)}, got {value!r}")
        return value
    if name == "level_Nm":
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        if not ok or not math.isfinite(value) or value < 0:
            raise InputError(f"{where} must be a torque magnitude >= 0 Nm, got {value!r}")
        return float(value)
    if name == "trial":
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise InputError(f"{where} must be an integer >= 0, got {value!r}")
        return int(value)
    if name == "valid":
        if not isinstance(value, bool):
            raise InputError(f"{where} must be true or false, got {value!r}")
        return value
    if value is not None and not isinstance(value, str | int | float | bool):
        raise InputError(f"{where} must be a JSON string, number, boolean or null")
    if isinstance(value, float) and not math.isfinite(value):
        raise InputError(f"{where} must be finite, got {value!r}")
    return value


def _checked(event: str, fields: Mapping[str, Any]) -> dict[str, Any]:
    if event not in EVENTS:
        raise InputError(f"unknown marker event {event!r}: use one of {', '.join(EVENTS)}")
    missing = [name for name in EVENTS[event] if name not in fields]
    if missing:
        raise InputError(f"marker {event!r} needs the field(s) {', '.join(missing)}")
    ordered = [*EVENTS[event], *sorted(k for k in fields if k not in EVENTS[event])]
    return {name: _check_value(event, name, fields[name]) for name in ordered}


def encode_marker(event: str, **fields: Any) -> str:
    """The marker string of one event (see the module's vocabulary).

    Parameters
    ----------
    event : str
        One of :data:`EVENTS`.
    **fields : Any
        The event's required fields, and any extra ones (JSON scalars).

    Returns
    -------
    str
        One line of compact JSON, ``event`` first, then the required fields in order, then
        the extra ones sorted by name.

    Raises
    ------
    InputError
        For an unknown event, a missing field or a value of the wrong type.

    Examples
    --------
    >>> encode_marker("hold_start", direction="flexion", level_Nm=2)
    '{"event":"hold_start","direction":"flexion","level_Nm":2.0}'
    """
    body = _checked(event, fields)
    return json.dumps({"event": event, **body}, separators=(",", ":"), allow_nan=False)


def decode_marker(text: str) -> Marker:
    """Read one marker string back.

    Parameters
    ----------
    text : str
        A string of :func:`encode_marker` (whitespace around it is ignored).

    Returns
    -------
    Marker
        The event and its checked fields.

    Raises
    ------
    InputError
        For a string that is not a JSON object, lacks ``event``, or breaks the vocabulary.
    """
    try:
        obj = json.loads(text)
    except (TypeError, ValueError):
        raise InputError(f"marker {str(text)[:60]!r} is not a JSON object") from None
    if not isinstance(obj, dict) or not isinstance(obj.get("event"), str):
        raise InputError(f"marker {str(text)[:60]!r} is not a JSON object with an 'event'")
    event = obj.pop("event")
    return Marker(event=event, fields=_checked(event, obj))


# ------------------------------------------------------------------------------ EMG channels

#: The flexor and extensor channels when none are named: the first two.
DEFAULT_EMG_CHANNELS: tuple[int, int] = (0, 1)

#: Channel unit (lower case) -> factor to mV.
_UNIT_TO_MV = {
    "mv": 1.0,
    "millivolt": 1.0,
    "millivolts": 1.0,
    "uv": 1e-3,
    "\u00b5v": 1e-3,
    "\u03bcv": 1e-3,
    "microvolt": 1e-3,
    "microvolts": 1e-3,
    "v": 1e3,
    "volt": 1e3,
    "volts": 1e3,
}


def parse_emg_channels(text: str) -> tuple[str | int, str | int]:
    """The flexor and extensor channels of ``--emg-channels FLEXOR,EXTENSOR``.

    Parameters
    ----------
    text : str
        Two channel labels (``"FCR,ECRL"``) or 0-based indices (``"0,1"``), comma-separated;
        a part made of digits is an index.

    Returns
    -------
    (str or int, str or int)
        Flexor then extensor channel.

    Raises
    ------
    InputError
        Unless there are exactly two different, non-empty parts.
    """
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != 2 or not all(parts) or parts[0] == parts[1]:
        raise InputError(
            f"EMG channels {text!r} must be two different channels, flexor then extensor: "
            "labels (FCR,ECRL) or 0-based indices (0,1)"
        )
    out = tuple(int(p) if p.isdigit() else p for p in parts)
    return out[0], out[1]


def select_emg_channels(
    channels: tuple[str | int, str | int],
    labels: list[str | None] | None,
    n_channels: int,
    *,
    stream: str = "EMG",
) -> tuple[int, int]:
    """The 0-based indices of the flexor and extensor channels in a stream.

    Parameters
    ----------
    channels : (str or int, str or int)
        Flexor and extensor, each a label or a 0-based index.
    labels : list of str or None, or None
        The stream's channel labels (None where the stream has none).
    n_channels : int
        The stream's channel count.
    stream : str
        The stream's name, for the messages.

    Returns
    -------
    (int, int)
        Flexor and extensor indices, different.

    Raises
    ------
    InputError
        For an index out of range, a label the stream does not have, or one channel twice.
    """
    names = list(labels or [])
    found = []
    for role, ch in zip(("flexor", "extensor"), channels, strict=True):
        if isinstance(ch, int) and not isinstance(ch, bool):
            if not 0 <= ch < n_channels:
                raise InputError(
                    f"{role} channel {ch} is out of range: stream {stream!r} has "
                    f"{n_channels} channels (indices 0..{n_channels - 1})"
                )
            found.append(ch)
            continue
        exact = [i for i, lab in enumerate(names) if lab == ch]
        loose = [i for i, lab in enumerate(names) if lab and lab.lower() == str(ch).lower()]
        hits = exact or loose
        if len(hits) != 1:
            have = ", ".join(str(lab) for lab in names) or "none"
            why = "is not a channel label" if not hits else "matches several channels"
            raise InputError(f"{role} channel {ch!r} {why} of stream {stream!r} (labels: {have})")
        found.append(hits[0])
    if found[0] == found[1]:
        raise InputError(f"the flexor and extensor are the same channel {found[0]} of {stream!r}")
    return found[0], found[1]


def emg_unit_scale(unit: str | None) -> float:
    """Factor that converts an EMG channel's values to mV.

    Parameters
    ----------
    unit : str or None
        The channel's ``<unit>``: mV, uV or V, written as a symbol or in words
        (``microvolts``); None or empty for a channel without one (taken as mV).

    Returns
    -------
    float
        1 for mV, 1e-3 for uV, 1e3 for V (mV per unit).

    Raises
    ------
    InputError
        For another unit (counts, say): such a stream needs its amplifier's scaling first.
    """
    key = (unit or "").strip().lower()
    if not key:
        return 1.0
    if key not in _UNIT_TO_MV:
        raise InputError(
            f"EMG channel unit {unit!r} is not a voltage: use mV, uV or V (scale the "
            "amplifier's output to volts before streaming it)"
        )
    return _UNIT_TO_MV[key]
