"""The plan of a session: participant numbers, session ids and the stored trial list.

The session's trial list (the randomised controller and condition order of
:func:`soie.experiments.protocol.cohort_schedule`, with the robot's gains) is made once,
when the session is created, and stored; a resumed session runs the stored plan. The
participant ``ID`` (``P01``, ``7``) ends in its number n >= 1: the participant is number
``n - 1`` (0-based) of a cohort of ``cohort`` (12), which fixes the place in the
counterbalancing and the simulated participant drawn.
"""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass, field, fields, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from soie._errors import InputError
from soie.experiments.protocol import ProtocolSpec, TrialSpec, cohort_schedule, trial_specs

if TYPE_CHECKING:
    from soie.experiments.human_robot_sim import HumanRobotSettings

__all__ = [
    "PROTOCOLS",
    "QUICK",
    "SessionPlan",
    "participant_number",
    "plain_value",
    "plan_session",
    "planned_spec",
    "session_id",
    "split_session_id",
]

#: Protocols ``soie session run`` knows.
PROTOCOLS: tuple[str, ...] = ("human-robot", "robot-robot", "human-human")
#: Timing of ``--quick`` sessions, s (trial, rest, countdown); the rest is the paper's.
QUICK: dict[str, float] = {"trial_s": 1.0, "rest_s": 0.25, "countdown_s": 0.15}
_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$")


def plain_value(v: Any) -> Any:
    """A JSON-ready Python scalar: numpy scalars unwrapped, NaN kept, others as text.

    Parameters
    ----------
    v : object
        A bool, integer, float, str or None (Python or numpy); anything else becomes
        ``str(v)``.

    Returns
    -------
    bool, int, float, str or None
    """
    if isinstance(v, bool | np.bool_):
        return bool(v)
    if isinstance(v, int | np.integer):
        return int(v)
    if isinstance(v, float | np.floating):
        return float(v)
    return v if isinstance(v, str) or v is None else str(v)


def participant_number(participant_id: str, cohort: int = 12) -> int:
    """The 0-based cohort number of a participant ID (``P01`` -> 0, ``7`` -> 6).

    Parameters
    ----------
    participant_id : str
        Letters, digits, ``-`` and ``_`` (at most 64), ending in a number n >= 1.
    cohort : int
        Cohort size; n must be at most this.

    Returns
    -------
    int
        ``n - 1``.
    """
    pid = str(participant_id)
    if not _ID.match(pid):
        raise InputError(
            f"participant ID {pid!r} must be letters, digits, - or _ (at most 64), e.g. P01"
        )
    m = re.search(r"(\d+)$", pid)
    if m is None:
        raise InputError(
            f"participant ID {pid!r} must end in the participant's number, e.g. P01 or 7"
        )
    n = int(m.group(1))
    if not 1 <= n <= cohort:
        raise InputError(
            f"participant ID {pid!r}: its number must be 1..{cohort} (--cohort {cohort})"
        )
    return n - 1


def session_id(protocol: str, participant_id: str) -> str:
    """The store's id of a participant's session: ``PROTOCOL-ID``.

    Parameters
    ----------
    protocol : str
        One of :data:`PROTOCOLS`.
    participant_id : str
        The participant ID.
    """
    if protocol not in PROTOCOLS:
        raise InputError(f"unknown protocol {protocol!r}: use {', '.join(PROTOCOLS)}")
    return f"{protocol}-{participant_id}"


def split_session_id(sid: str) -> tuple[str, str]:
    """The protocol and the participant ID of a session id (:func:`session_id`).

    Parameters
    ----------
    sid : str
        A session id.

    Returns
    -------
    (str, str)
        ``(protocol, participant_id)``; ``("", sid)`` for an id of no known protocol.
    """
    for proto in PROTOCOLS:
        if sid.startswith(proto + "-"):
            return proto, sid[len(proto) + 1 :]
    return "", sid


@dataclass(frozen=True, eq=False)
class SessionPlan:
    """Everything fixed when a session is created.

    Attributes
    ----------
    session_id : str
    protocol : str
    participant_id : str
    participant : int
        0-based number in the cohort.
    seed : int
    device_kind : str
        ``"sim"`` or ``"udp"``.
    protocol_spec : ProtocolSpec
        Counts and timing.
    settings : HumanRobotSettings
        The simulated set-up (target length = the trial length).
    specs : list of TrialSpec
        The planned trials, in order.
    planned : list of dict
        What the store keeps per trial: the spec's fields plus ``first_controller`` and
        ``participant_id``.
    store_settings : dict
        The session settings the store checks on resume.
    """

    session_id: str
    protocol: str
    participant_id: str
    participant: int
    seed: int
    device_kind: str
    protocol_spec: ProtocolSpec
    settings: HumanRobotSettings
    specs: list[TrialSpec] = field(repr=False)
    planned: list[dict[str, Any]] = field(repr=False)
    store_settings: dict[str, Any] = field(default_factory=dict)


def _device_kind(device: str) -> str:
    if device == "sim":
        return "sim"
    if str(device).startswith("udp://"):
        from soie.device.udp import parse_udp_url

        parse_udp_url(device)
        return "udp"
    raise InputError(f"unknown device {device!r}: use sim or udp://HOST:PORT")


def plan_session(
    participant_id: str,
    *,
    protocol: str = "human-robot",
    device: str = "sim",
    seed: int = 0,
    cohort: int = 12,
    quick: bool = False,
    trials: int | None = None,
    reading: str = "paper",
) -> SessionPlan:
    """The plan of a participant's session (what the store fixes when it is created).

    Parameters
    ----------
    participant_id : str
        ``P01`` ... (see :func:`participant_number`).
    protocol : str
        ``"human-robot"``.
    device : str
        ``"sim"`` or ``"udp://HOST:PORT"`` (only its kind is part of the plan).
    seed : int
        Root seed: randomisation, simulated participants, trial noise.
    cohort : int
        Cohort size for the counterbalancing (>= 1). 12.
    quick : bool
        1 s trials, 0.25 s rests, 0.15 s countdowns (:data:`QUICK`); same code path.
    trials : int, optional
        Only the first N trials of the protocol.
    reading : str
        The reading that picks the robot's gains (:mod:`soie.readings`; ``sampled``: the
        human partner model at the device's period). Part of the plan.

    Returns
    -------
    SessionPlan
    """
    from soie.experiments.human_robot import gains_dict, robot_gains
    from soie.experiments.human_robot_sim import HumanRobotSettings

    sid = session_id(protocol, participant_id)
    if protocol != "human-robot":
        raise InputError(f"the {protocol} protocol has its own plan (soie.session.{protocol})")
    if isinstance(cohort, bool) or not isinstance(cohort, int) or cohort < 1:
        raise InputError(f"cohort must be an integer >= 1, got {cohort!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")
    number = participant_number(participant_id, cohort)
    kind = _device_kind(device)
    pspec = (
        ProtocolSpec(
            trial_s=QUICK["trial_s"], rest_s=QUICK["rest_s"], countdown_s=QUICK["countdown_s"]
        )
        if quick
        else ProtocolSpec()
    )
    if trials is not None and (
        isinstance(trials, bool) or not isinstance(trials, int) or not 1 <= trials
    ):
        raise InputError(f"--trials must be an integer >= 1, got {trials!r}")
    if trials is not None and trials > pspec.n_trials:
        raise InputError(f"--trials {trials}: the protocol has {pspec.n_trials} trials")
    base = HumanRobotSettings(reading=reading)
    settings = replace(
        base, target=replace(base.target, duration_s=pspec.trial_s), samples="all", chunk_trials=1
    )
    schedule = cohort_schedule(cohort, seed=seed, spec=pspec)
    specs = trial_specs(schedule, gains_dict(robot_gains(settings)), participant=number)
    if trials is not None:
        specs = specs[:trials]
    first = schedule.loc[schedule["participant"] == number, "first_controller"].iloc[0]
    planned = [
        {k: plain_value(v) for k, v in asdict(s).items()}
        | {"first_controller": str(first), "participant_id": str(participant_id)}
        for s in specs
    ]
    store_settings = {
        "cohort": cohort,
        "device": kind,
        "quick": bool(quick),
        "trials": trials,
        "hic": settings.hic,
        "format": 1,
    }
    if reading != "paper":  # the stores made before the key resume unchanged
        store_settings["reading"] = reading
    return SessionPlan(
        session_id=sid,
        protocol=protocol,
        participant_id=str(participant_id),
        participant=number,
        seed=seed,
        device_kind=kind,
        protocol_spec=pspec,
        settings=settings,
        specs=specs,
        planned=planned,
        store_settings=store_settings,
    )


def planned_spec(planned: dict[str, Any]) -> TrialSpec:
    """The :class:`~soie.experiments.protocol.TrialSpec` of one stored plan row.

    Parameters
    ----------
    planned : dict
        One entry of a :class:`SessionPlan`'s ``planned`` (or of the store's plan): the spec's
        fields, with others beside them.

    Returns
    -------
    TrialSpec
    """
    kinds = {"int": int, "str": str, "bool": bool, "float": float}
    return TrialSpec(**{f.name: kinds[str(f.type)](planned[f.name]) for f in fields(TrialSpec)})
