"""A rig file: one lab's device in TOML, read with the standard library's ``tomllib``.

``soie rig init --out rig.toml`` writes :data:`RIG_TEMPLATE`, a commented template with the
paper's Hi5 values; :func:`load_rig` reads one back into a validated :class:`Rig`. The keys
carry their units in their names (``inertia_kg_m2``, ``coupling_stiffness_Nm_per_rad``), as
the library's parameters do, and the values are plain numbers. Sections and keys:

``[rig]``
    ``name``: a label for the records.
``[plant]``
    ``inertia_kg_m2`` (required), ``coupling_stiffness_Nm_per_rad`` (required: it sets both
    the model's H and the simulated spring k), ``coupling_damping_Nms_per_rad``.
``[limits]``
    ``max_torque_Nm`` (required), ``max_period_s``.
``[sensors]``
    ``torque_sensor_range_Nm`` (required), ``max_angle_rad``, ``max_velocity_rad_s`` (off
    when absent), ``torque_noise_std_Nm``, ``encoder_resolution_rad``.
``[control]``
    ``control_period_s`` (required), ``record_period_s``, ``udp_address``
    (``udp://HOST:PORT``, or empty), ``reading`` (the reading the commands use with this rig
    when no ``--reading`` is given, e.g. ``sampled``; or empty).
``[noise]``
    ``own_bias_deg``, ``own_std_deg``, ``partner_bias_deg``, ``partner_std_deg`` (|value| <=
    180 deg), ``motor_std_Nm``: the condition ``soie optimize --rig`` optimises for.
``[conditions.NAME]``
    ``own_bias_deg``, ``partner_bias_deg`` (both required): the experiment's noise
    conditions (by default the paper's SN, SS, NS, NN).
``[emg]``
    ``stream`` (the LSL stream's name, or empty), ``flexor_channel``, ``extensor_channel``
    (labels or 0-based indices).
``[display]``
    ``pixel_size_mm``, ``screen_width_mm``, ``expected_refresh_hz``, ``gain_mm_per_deg``:
    the participant's screen (:mod:`soie.display.geometry`, which states the mapping).

An unknown section or key, a value of the wrong type (a string where a number goes, say
``"17.32 Nm/rad"``), a key with another unit than the file's (``..._Nm_per_deg``), a value out
of range or a missing required key ends with one :class:`~soie.InputError` line that names the
file, the section and the key. This module is part of the core: it builds plain values
(:meth:`Rig.safety_limits` and :meth:`Rig.hi5_params` give the keyword arguments of
:class:`soie.control.safety.SafetyLimits` and :class:`soie.sim.hi5.Hi5Params`) and
:meth:`Rig.soie_params`.
"""

from __future__ import annotations

import difflib
import math
import re
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from soie._errors import InputError
from soie._io import atomic_write_text
from soie._validate import finite, nonneg, positive
from soie.params import (
    HI5_MAX_TORQUE_NM,
    HI5_TORQUE_SENSOR_RANGE_NM,
    HUMAN_ROBOT_CONDITIONS,
    MAX_CONTROL_PERIOD_S,
    RANGES,
    AgentParams,
    NoiseParams,
    SOIEParams,
)

__all__ = ["RIG_TEMPLATE", "Rig", "load_rig", "write_rig_template"]

#: Largest |bias| and std of a noise condition, deg: the parameter objects' own range.
_MAX_DEG = RANGES["bias_deg"][1]

#: section -> key -> (Rig field, kind, required, unit). Kinds: "pos" > 0, "range" > 0 or
#: inf (off), "nonneg" >= 0, "deg" |x| <= 180, "std" 0..180, "str", "url", "channel".
_SCHEMA: dict[str, dict[str, tuple[str, str, bool, str]]] = {
    "rig": {"name": ("name", "str", False, "")},
    "plant": {
        "inertia_kg_m2": ("inertia_kg_m2", "pos", True, "kg m^2"),
        "coupling_stiffness_Nm_per_rad": (
            "coupling_stiffness_Nm_per_rad",
            "nonneg",
            True,
            "Nm/rad",
        ),
        "coupling_damping_Nms_per_rad": (
            "coupling_damping_Nms_per_rad",
            "nonneg",
            False,
            "Nm s/rad",
        ),
    },
    "limits": {
        "max_torque_Nm": ("max_torque_Nm", "pos", True, "Nm"),
        "max_period_s": ("max_period_s", "pos", False, "s"),
    },
    "sensors": {
        "torque_sensor_range_Nm": ("torque_sensor_range_Nm", "pos", True, "Nm"),
        "max_angle_rad": ("max_angle_rad", "range", False, "rad"),
        "max_velocity_rad_s": ("max_velocity_rad_s", "range", False, "rad/s"),
        "torque_noise_std_Nm": ("torque_noise_std_Nm", "nonneg", False, "Nm"),
        "encoder_resolution_rad": ("encoder_resolution_rad", "nonneg", False, "rad"),
    },
    "control": {
        "control_period_s": ("control_period_s", "pos", True, "s"),
        "record_period_s": ("record_period_s", "pos", False, "s"),
        "udp_address": ("udp_address", "url", False, ""),
        "reading": ("reading", "str", False, ""),
    },
    "noise": {
        "own_bias_deg": ("own_bias_deg", "deg", False, "deg"),
        "own_std_deg": ("own_std_deg", "std", False, "deg"),
        "partner_bias_deg": ("partner_bias_deg", "deg", False, "deg"),
        "partner_std_deg": ("partner_std_deg", "std", False, "deg"),
        "motor_std_Nm": ("motor_std_Nm", "nonneg", False, "Nm"),
    },
    "emg": {
        "stream": ("emg_stream", "str", False, ""),
        "flexor_channel": ("emg_flexor_channel", "channel", False, ""),
        "extensor_channel": ("emg_extensor_channel", "channel", False, ""),
    },
    "display": {
        k: (f"display_{k}", "pos", False, u)
        for k, u in (
            ("pixel_size_mm", "mm"),
            ("screen_width_mm", "mm"),
            ("expected_refresh_hz", "Hz"),
            ("gain_mm_per_deg", "mm/deg"),
        )
    },
}
_CONDITION_KEYS = {"own_bias_deg": "deg", "partner_bias_deg": "deg"}
#: SOIEParams field -> the rig key that sets it (for the messages of the parameter checks).
_PARAM_KEYS = {
    "inertia_kgm2": "[plant] inertia_kg_m2",
    "coupling_stiffness_Nm_per_rad": "[plant] coupling_stiffness_Nm_per_rad",
    "coupling_damping_Nms_per_rad": "[plant] coupling_damping_Nms_per_rad",
    **{k: f"[noise] {k}" for k in _SCHEMA["noise"]},
}
_PAPER_CONDITIONS = tuple((k, *v) for k, v in HUMAN_ROBOT_CONDITIONS.items())


@dataclass(frozen=True)
class Rig:
    """One lab's device, validated (defaults: the paper's Hi5 handle, Table I, Methods).

    Attributes
    ----------
    name : str
        A label for the records.
    inertia_kg_m2 : float
        Inertia I of the handle with the wrist, kg m^2. 0.008.
    coupling_stiffness_Nm_per_rad : float
        Connection stiffness, Nm/rad: the model's H[0] and the simulated spring k. 17.32.
    coupling_damping_Nms_per_rad : float
        Connection viscosity H[1], Nm s/rad. 0.
    max_torque_Nm : float
        Motor command saturation, Nm. 15.38.
    max_period_s : float
        Longest acceptable control period, s. 0.002.
    torque_sensor_range_Nm : float
        Torque sensor range (magnitude), Nm. 11.29.
    max_angle_rad, max_velocity_rad_s : float
        Encoder range checks, rad and rad/s; infinite (off) by default.
    torque_noise_std_Nm : float
        Torque sensor noise std per sample, Nm. 0.
    encoder_resolution_rad : float
        Encoder quantisation step, rad. 0.
    control_period_s : float
        Control period, s. 0.001.
    record_period_s : float
        Recording period, s (a multiple of the control period). 0.01.
    udp_address : str
        ``udp://HOST:PORT`` of the real-time rig, or empty.
    reading : str
        The commands' reading without ``--reading`` (``sampled``: for this device), or empty;
        checked where it is read (:func:`soie.readings.check_reading`).
    own_bias_deg, own_std_deg, partner_bias_deg, partner_std_deg : float
        The optimised noise condition, deg: |bias| <= 180, 0 <= std <= 180.
    motor_std_Nm : float
        Motor noise std, Nm.
    conditions : tuple of (str, float, float)
        The experiment's noise conditions: name, own bias (deg), partner bias (deg).
    emg_stream : str
        Name of the EMG amplifier's LSL stream, or empty.
    emg_flexor_channel, emg_extensor_channel : str or int
        Flexor and extensor channel: label or 0-based index.
    display_pixel_size_mm, display_screen_width_mm, display_expected_refresh_hz, \
display_gain_mm_per_deg : float
        The participant's screen (:class:`soie.display.geometry.ScreenGeometry`).
    """

    name: str = ""
    inertia_kg_m2: float = 0.008
    coupling_stiffness_Nm_per_rad: float = 17.32
    coupling_damping_Nms_per_rad: float = 0.0
    max_torque_Nm: float = HI5_MAX_TORQUE_NM
    max_period_s: float = MAX_CONTROL_PERIOD_S
    torque_sensor_range_Nm: float = HI5_TORQUE_SENSOR_RANGE_NM
    max_angle_rad: float = math.inf
    max_velocity_rad_s: float = math.inf
    torque_noise_std_Nm: float = 0.0
    encoder_resolution_rad: float = 0.0
    control_period_s: float = 0.001
    record_period_s: float = 0.01
    udp_address: str = ""
    reading: str = ""
    own_bias_deg: float = 0.0
    own_std_deg: float = 0.05
    partner_bias_deg: float = 0.0
    partner_std_deg: float = 0.05
    motor_std_Nm: float = 0.0
    conditions: tuple[tuple[str, float, float], ...] = field(default=_PAPER_CONDITIONS)
    emg_stream: str = ""
    emg_flexor_channel: str | int = 0
    emg_extensor_channel: str | int = 1
    display_pixel_size_mm: float = 0.2745
    display_screen_width_mm: float = 527.0
    display_expected_refresh_hz: float = 60.0
    display_gain_mm_per_deg: float = 4.0

    def __post_init__(self) -> None:
        for section, keys in _SCHEMA.items():
            for key, (attr, kind, _, unit) in keys.items():
                where = f"[{section}] {key}"
                object.__setattr__(self, attr, _check(where, kind, unit, getattr(self, attr)))
        ratio = self.record_period_s / self.control_period_s
        if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise InputError(
                "[control] record_period_s must be a whole multiple of control_period_s, got "
                f"{self.record_period_s:g} s and {self.control_period_s:g} s"
            )
        conds = []
        for name, own, partner in self.conditions:
            where = f"[conditions.{name}]"
            conds.append(
                (
                    str(name),
                    _check(f"{where} own_bias_deg", "deg", "deg", own),
                    _check(f"{where} partner_bias_deg", "deg", "deg", partner),
                )
            )
        object.__setattr__(self, "conditions", tuple(conds))

    @property
    def spring_Nm_per_rad(self) -> float:
        """The simulated spring k between the handles, Nm/rad: the coupling stiffness."""
        return self.coupling_stiffness_Nm_per_rad

    def soie_params(self) -> SOIEParams:
        """The SOIE parameters of this rig: its plant, coupling and noise; the paper's cost.

        Returns
        -------
        SOIEParams
            Agent inertia and H from ``[plant]``, the noise condition from ``[noise]``, the
            other fields at :func:`soie.params.paper_defaults`.
        """
        agent = AgentParams(
            inertia_kgm2=self.inertia_kg_m2,
            coupling_stiffness_Nm_per_rad=self.coupling_stiffness_Nm_per_rad,
            coupling_damping_Nms_per_rad=self.coupling_damping_Nms_per_rad,
        )
        noise = NoiseParams(
            own_bias_deg=self.own_bias_deg,
            own_std_deg=self.own_std_deg,
            partner_bias_deg=self.partner_bias_deg,
            partner_std_deg=self.partner_std_deg,
            motor_std_Nm=self.motor_std_Nm,
        )
        return SOIEParams(agent=agent, noise=noise)

    def safety_limits(self) -> dict[str, float]:
        """Keyword arguments of :class:`soie.control.safety.SafetyLimits` for this rig.

        Returns
        -------
        dict
            ``max_torque_Nm``, ``torque_sensor_range_Nm`` (Nm), ``max_period_s`` (s),
            ``max_angle_rad`` (rad), ``max_velocity_rad_s`` (rad/s).
        """
        return {
            "max_torque_Nm": self.max_torque_Nm,
            "torque_sensor_range_Nm": self.torque_sensor_range_Nm,
            "max_period_s": self.max_period_s,
            "max_angle_rad": self.max_angle_rad,
            "max_velocity_rad_s": self.max_velocity_rad_s,
        }

    def hi5_params(self) -> dict[str, float]:
        """Keyword arguments of :class:`soie.sim.hi5.Hi5Params` for this rig.

        Returns
        -------
        dict
            ``inertia_kgm2`` (kg m^2), ``motor_max_torque_Nm``, ``torque_sensor_range_Nm``,
            ``torque_noise_std_Nm`` (Nm), ``encoder_resolution_rad`` (rad),
            ``control_period_s``, ``record_period_s`` (s).
        """
        return {
            "inertia_kgm2": self.inertia_kg_m2,
            "motor_max_torque_Nm": self.max_torque_Nm,
            "torque_sensor_range_Nm": self.torque_sensor_range_Nm,
            "torque_noise_std_Nm": self.torque_noise_std_Nm,
            "encoder_resolution_rad": self.encoder_resolution_rad,
            "control_period_s": self.control_period_s,
            "record_period_s": self.record_period_s,
        }

    def noise_conditions(self) -> dict[str, tuple[float, float]]:
        """The experiment's conditions as ``{name: (own bias, partner bias)}``, deg.

        Returns
        -------
        dict
            In the file's order, the form of :data:`soie.params.HUMAN_ROBOT_CONDITIONS`.
        """
        return {name: (own, partner) for name, own, partner in self.conditions}

    def emg_channels(self) -> tuple[str | int, str | int]:
        """Flexor and extensor channel (label or 0-based index)."""
        return self.emg_flexor_channel, self.emg_extensor_channel

    def display(self) -> dict[str, float]:
        """The ``[display]`` keys: keyword arguments of ``ScreenGeometry`` (mm, Hz, mm/deg)."""
        return {k: getattr(self, f"display_{k}") for k in _SCHEMA["display"]}

    def to_dict(self) -> dict[str, Any]:
        """Every value by field name (plain Python: floats, strings, lists)."""
        out = asdict(self)
        out["conditions"] = {name: [own, partner] for name, own, partner in self.conditions}
        return out


def _check(where: str, kind: str, unit: str, value: Any) -> Any:
    """One value checked against its kind; InputError names the key and the unit."""
    if kind == "str":
        if not isinstance(value, str):
            raise InputError(f"{where} must be a string, got {value!r}")
        return value
    if kind == "url":
        if not isinstance(value, str):
            raise InputError(f"{where} must be a string udp://HOST:PORT, got {value!r}")
        if value:
            parts = urlsplit(value)
            try:
                port = parts.port
            except ValueError:
                port = None
            if parts.scheme != "udp" or not parts.hostname or port is None or port < 1:
                raise InputError(f"{where} must be udp://HOST:PORT (port 1..65535), got {value!r}")
        return value
    if kind == "channel":
        if isinstance(value, bool) or not isinstance(value, str | int):
            raise InputError(f"{where} must be a channel label or a 0-based index, got {value!r}")
        if (isinstance(value, int) and value < 0) or (isinstance(value, str) and not value.strip()):
            raise InputError(f"{where} must be a label or an index >= 0, got {value!r}")
        return value
    if isinstance(value, str):
        raise InputError(
            f"{where} must be a number in {unit} (the unit is in the key's name), got {value!r}"
        )
    if kind == "range" and isinstance(value, float) and value == math.inf:
        return value  # a range check that is off
    if kind in ("pos", "range"):
        return positive(where, value)
    v = nonneg(where, value) if kind in ("nonneg", "std") else finite(where, value)
    if kind in ("deg", "std") and abs(v) > _MAX_DEG:
        raise InputError(
            f"{where} must be within {'0' if kind == 'std' else '-180'}..180 deg, got {v:g}"
        )
    return v


def _unknown_key(section: str, key: str, known: dict[str, str]) -> str:
    """The message for a key a rig file does not have (a wrong unit is said so)."""
    for good, unit in known.items():
        stem = re.sub(r"_(kg_m2|N?ms?|Nm|N|deg|rad|s)(_per_\w+|_s)?$", "", good)
        if key == stem or (key.startswith(stem + "_") and stem != good):
            what = f" in {unit}" if unit else ""
            return f"[{section}] {key}: a rig file gives this{what} as {good}"
    close = difflib.get_close_matches(key, list(known), n=1)
    hint = f": did you mean {close[0]}?" if close else f" (keys: {', '.join(known)})"
    return f"[{section}] {key} is not a key of a rig file{hint}"


def load_rig(path: str | Path) -> Rig:
    """Read and validate a rig file (the layout of the module's docstring).

    Parameters
    ----------
    path : str or Path
        The TOML file.

    Returns
    -------
    Rig
        The validated values (defaults for the optional keys left out).

    Raises
    ------
    InputError
        One line naming the file, section and key: bad TOML, an unknown section or key, a
        wrong type or unit, a value out of range, a missing required key.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(
            f"rig file {path} does not exist: write one with `soie rig init`"
        ) from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path.name} is not valid TOML: {exc}") from None
    values: dict[str, Any] = {}
    try:
        for section, table in data.items():
            if section == "conditions":
                values["conditions"] = _conditions(table)
                continue
            if not isinstance(table, dict):
                raise InputError(
                    f"{section} = ... lies outside a section: put it under its [section]"
                )
            if section not in _SCHEMA:
                sections = ", ".join([*_SCHEMA, "conditions.NAME"])
                raise InputError(
                    f"[{section}] is not a section of a rig file (sections: {sections})"
                )
            schema = _SCHEMA[section]
            for key, value in table.items():
                if key not in schema:
                    raise InputError(
                        _unknown_key(section, key, {k: v[3] for k, v in schema.items()})
                    )
                attr, kind, _, unit = schema[key]
                values[attr] = _check(f"[{section}] {key}", kind, unit, value)
        for section, keys in _SCHEMA.items():
            for key, (attr, _, required, unit) in keys.items():
                if required and attr not in values:
                    raise InputError(f"[{section}] {key} ({unit}) is missing: it has no default")
        rig = Rig(**values)
        _check_params(rig)
        return rig
    except InputError as exc:
        raise InputError(f"{path.name}: {exc}") from None


def _check_params(rig: Rig) -> None:
    """Build the rig's SOIEParams now, so that their ranges are checked when it is read; an
    error names the rig file's key instead of the parameter's field."""
    try:
        rig.soie_params()
    except InputError as exc:
        text = str(exc)
        for field_name, key in _PARAM_KEYS.items():
            if text.startswith(field_name + " "):
                text = key + text[len(field_name) :]
                break
        raise InputError(text) from None


def _conditions(table: Any) -> tuple[tuple[str, Any, Any], ...]:
    if not isinstance(table, dict) or not table:
        raise InputError(
            "conditions must be tables [conditions.NAME] with own_bias_deg, partner_bias_deg"
        )
    out = []
    for name, cond in table.items():
        if not re.fullmatch(r"[A-Za-z0-9_-]+", name) or not isinstance(cond, dict):
            raise InputError(f"[conditions.{name}] must be a table named by letters and digits")
        for key in cond:
            if key not in _CONDITION_KEYS:
                raise InputError(_unknown_key(f"conditions.{name}", key, _CONDITION_KEYS))
        for key in _CONDITION_KEYS:
            if key not in cond:
                raise InputError(f"[conditions.{name}] {key} (deg) is missing")
        out.append((name, cond["own_bias_deg"], cond["partner_bias_deg"]))
    return tuple(out)


#: The commented template ``soie rig init`` writes (the paper's Hi5 values).
RIG_TEMPLATE = """\
# soie rig file: the device soie runs on. Written by `soie rig init`, read by the commands
# that take --rig FILE (`soie optimize --rig rig.toml --json`); a flag given on the command
# line overrides the file. Units are in the key names (kg_m2, Nm_per_rad, s, deg): give plain
# numbers. Keys marked (required) must be present; the others default to the values shown,
# the paper's Hi5 handle (Table I and Methods).

[rig]
# A label for the records.
name = "hi5"

[plant]
# Inertia I of the handle with the wrist, kg m^2. (required)
inertia_kg_m2 = 0.008
# Stiffness of the connection between the two agents, Nm/rad. (required)
# This one value sets BOTH the model's H (its first entry, what the SOIE optimisation of
# lambda sees) AND the spring k of the simulated device (between the two handles).
coupling_stiffness_Nm_per_rad = 17.32
# Viscosity of the connection (the second entry of H), Nm s/rad.
coupling_damping_Nms_per_rad = 0.0

[limits]
# Motor command saturation, Nm. (required)
max_torque_Nm = 15.38
# Longest acceptable control period before the watchdog trips, s.
max_period_s = 0.002

[sensors]
# Torque sensor range (magnitude), Nm: a reading at its end trips the watchdog. (required)
torque_sensor_range_Nm = 11.29
# Encoder range checks, rad and rad/s: off unless given.
# max_angle_rad = 1.5
# max_velocity_rad_s = 20.0
# Torque sensor noise std per sample (Nm) and encoder step (rad), for the simulated device.
torque_noise_std_Nm = 0.0
encoder_resolution_rad = 0.0

[control]
# Control period, s (1 kHz). (required)
control_period_s = 0.001
# Recording period, s: a whole multiple of the control period (100 Hz).
record_period_s = 0.01
# The real-time rig's address, udp://HOST:PORT (docs/device.md); "" for none.
udp_address = "udp://127.0.0.1:9870"
# The reading without --reading (docs/readings.md): "sampled" for this device; "" paper.
reading = ""

[noise]
# The noise condition `soie optimize --rig` optimises for: biases and stds of the position
# sensing noise, deg (|bias| <= 180, 0 <= std <= 180), and the motor noise std, Nm.
own_bias_deg = 0.0
own_std_deg = 0.05
partner_bias_deg = 0.0
partner_std_deg = 0.05
motor_std_Nm = 0.0

# The experiment's noise conditions, one table each: the robot's own bias and the human's
# partner bias, deg. The paper's four:
[conditions.SN]
own_bias_deg = 0.0
partner_bias_deg = 3.67

[conditions.SS]
own_bias_deg = 0.0
partner_bias_deg = 2.56

[conditions.NS]
own_bias_deg = 7.01
partner_bias_deg = 2.56

[conditions.NN]
own_bias_deg = 7.01
partner_bias_deg = 3.67

[emg]
# The EMG amplifier's LSL stream (type EMG; `--emg lsl:NAME`), "" for none, and its flexor
# (FCR) and extensor (ECRL) channels: labels of the stream's description or 0-based indices.
stream = "EMG"
flexor_channel = "FCR"
extensor_channel = "ECRL"

[display]
# The participant's screen: the size of one pixel and the screen's width, mm, its refresh,
# Hz (a measured one more than 5 % off is reported), and the wrist-angle mapping: a
# handle angle of x deg is drawn x * gain_mm_per_deg mm right of the screen's centre.
pixel_size_mm = 0.2745
screen_width_mm = 527.0
expected_refresh_hz = 60.0
gain_mm_per_deg = 4.0
"""


def write_rig_template(out: str | Path, *, force: bool = False) -> Path:
    """Write :data:`RIG_TEMPLATE` to a file.

    Parameters
    ----------
    out : str or Path
        The file to write (``rig.toml``).
    force : bool
        Replace an existing file.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    InputError
        When the file exists and `force` is False.
    """
    out = Path(out)
    if out.exists() and not force:
        raise InputError(f"{out} exists: pass --force to replace it")
    return atomic_write_text(out, RIG_TEMPLATE)
