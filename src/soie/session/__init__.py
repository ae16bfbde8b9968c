"""Experiment sessions that lose nothing: the protocol, trial by trial, into a session store.

``soie session run`` drives one participant through the human-robot protocol (a pair
through the human-human one, both robots through the robot-robot one) and records
every trial into a :class:`soie.data.store.SessionStore` the moment it ends; killed at any
moment, the same command resumes at the next trial, bit for bit the uninterrupted session.
The modules, in the order a session's data moves:

- :mod:`soie.session.plan`: participant numbers, session ids, the stored trial list
  (:func:`~soie.session.plan.plan_session`);
- :mod:`soie.session.record`: one trial as it is recorded
  (:class:`~soie.session.record.TrialOutcome`), on a device over UDP
  (:func:`~soie.session.record.run_device_trial`,
  :class:`~soie.session.record.DeviceParticipant`) or simulated;
- :mod:`soie.session.run`: the session runner, its store and its pacing
  (:func:`~soie.session.run.run_session`);
- :mod:`soie.session.calibrate`: the participant's calibration, stored once and reused
  (:func:`~soie.session.calibrate.session_calibration`);
- :mod:`soie.session.export`: the store's status and its analysis-ready tables
  (:func:`~soie.session.export.session_status`,
  :func:`~soie.session.export.export_sessions`);
- :mod:`soie.session.robot_robot`: the robot-robot experiment as a session, both handles
  (:func:`~soie.session.robot_robot.run_robot_robot_session`; a rig's trial:
  :mod:`soie.session.robot_robot_device`);
- :mod:`soie.session.human_human`: the human-human experiment as a pair's session
  (:func:`~soie.session.human_human.run_human_human_session`), its tables
  (:mod:`soie.session.human_human_tables`), its two screens
  (:mod:`soie.session.pair_screens`) and its four EMG channels
  (:mod:`soie.session.pair_emg`);
- :mod:`soie.session.soak`: sessions through a faulty loopback link, and the fault table
  of ``docs/device.md`` (:class:`~soie.session.soak.LoopbackRig`,
  :func:`~soie.session.soak.fault_report`, :func:`~soie.session.soak.fault_table`).

The names listed are also importable from ``soie.session`` itself.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from soie._lazy import attach

if TYPE_CHECKING:
    from soie.session.export import export_sessions, session_status
    from soie.session.plan import (
        PROTOCOLS,
        QUICK,
        SessionPlan,
        participant_number,
        plan_session,
        session_id,
    )
    from soie.session.record import DeviceParticipant, TrialOutcome, run_device_trial
    from soie.session.run import SessionRunResult, open_store, recalibrate_session, run_session
    from soie.session.soak import LoopbackRig, fault_report, fault_table

__all__ = [
    "PROTOCOLS",
    "QUICK",
    "DeviceParticipant",
    "LoopbackRig",
    "SessionPlan",
    "SessionRunResult",
    "TrialOutcome",
    "export_sessions",
    "fault_report",
    "fault_table",
    "open_store",
    "participant_number",
    "plan_session",
    "recalibrate_session",
    "run_device_trial",
    "run_session",
    "session_id",
    "session_status",
]

if not TYPE_CHECKING:  # at run time, the imports above are made on first use
    __getattr__, __dir__ = attach(__name__)

del attach, TYPE_CHECKING
