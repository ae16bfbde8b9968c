"""Running a session: the plan, trial by trial, into a session store, at a chosen pace.

``soie session run`` drives one participant through the human-robot protocol
(:mod:`soie.experiments.protocol`) and records every trial into a
:class:`soie.data.store.SessionStore` the moment it ends: its 100 Hz time series as one
Parquet file, its measures and flags in the SQLite index, both committed atomically.

Resume
    Killed at any moment, the store keeps every committed trial and nothing half-written;
    the same command resumes at the next trial with the stored plan
    (:mod:`soie.session.plan`). The calibration is never recomputed: it is stored when
    it is made and a resume reuses it (:mod:`soie.session.calibrate`; the result's
    ``calibration_reused``). On ``sim`` the start-gating timeline is recomputed (it is
    deterministic); on a device it happens live (the link at zero torque, the gate on the
    measured handle: :func:`soie.session.phases.device_between_trials`), is recorded with
    each trial, and a resume goes on from the recorded one. Every trial draws its noise
    from its own stream (the simulated participant's ``SeedSequence(seed,
    spawn_key=(participant, 2, trial))``; on a device, the robot's sensing noise from
    ``spawn_key=(participant, 10, trial)``), so a resumed session is bit for bit the
    uninterrupted one.
Devices
    ``sim``: simulated participant and robot (:mod:`soie.experiments.human_robot`).
    ``udp://HOST:PORT``: the robot's handle on a rig over the UDP link, each trial run by
    :func:`soie.session.record.run_device_trial`.
Pacing
    ``speed`` X > 0 runs the session X times faster than real time (rests, start gate,
    countdown and, on ``sim``, the trials themselves); 0 runs it as fast as possible. On a
    device the trials always run in real time; ``speed`` scales the waits between them
    (0: no rest and no gate). The session's state is published all along on the live
    channel (:class:`soie.session.feed.SessionFeed`), with or without a screen or EMG.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from soie._errors import InputError
from soie.data.store import SessionStatus, SessionStore
from soie.experiments.protocol import TrialSpec
from soie.experiments.protocol import run_session as plan_timeline
from soie.model import DEG_PER_RAD
from soie.session.calibrate import session_calibration
from soie.session.controls import SessionControls
from soie.session.feed import SessionFeed
from soie.session.hold import device_calibration
from soie.session.phases import (
    before_trial,
    device_between_trials,
    device_cycle_hook,
    display_flags,
    publish_trial_start,
    recorded_stop_s,
    replay_trial,
    show_calibration,
    show_score,
    why_stopped,
)
from soie.session.plan import (
    plain_value,
    plan_session,
    planned_spec,
    session_id,
)
from soie.session.record import DeviceParticipant, TrialOutcome
from soie.session.source import TrialSource
from soie.session.state import SessionMachine

__all__ = ["SessionRunResult", "open_store", "recalibrate_session", "run_session"]


@dataclass(frozen=True)
class SessionRunResult:
    """What one ``soie session run`` did.

    Attributes
    ----------
    session_id : str
    recorded : list of int
        Trial indices recorded by this run, in order.
    already_done : int
        Trials that were recorded before this run.
    status : SessionStatus
        The store's status after the run.
    marked : int
        Trials of this run flagged ``device_fault``.
    wall_s : float
        Wall time of the run, s.
    stopped : str or None
        Why the session stopped before its end (a lost EMG stream), else None.
    calibration_version : int or None
        The version of the stored calibration the trials used (None: no trial was run).
    calibration_reused : bool
        True when that calibration was read from the store (a resume), not made now.
    """

    session_id: str
    recorded: list[int]
    already_done: int
    status: SessionStatus
    marked: int
    wall_s: float
    stopped: str | None = None
    calibration_version: int | None = None
    calibration_reused: bool = False

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``soie session run --json``."""
        out = self.status.to_dict()
        out.update(
            recorded_now=len(self.recorded),
            already_done=self.already_done,
            marked=self.marked,
            wall_s=self.wall_s,
            stopped=self.stopped,
            calibration_version=self.calibration_version,
            calibration_reused=self.calibration_reused,
        )
        return out


#: The slowest pacing a session accepts: a thousand times slower than real time.
MIN_SPEED = 1e-3


def open_store(root: str | Path, *, create: bool = False) -> SessionStore:
    """A session store folder; with ``create`` False it must already hold a store.

    Parameters
    ----------
    root : path
        The ``--store`` folder.
    create : bool
        Create the store if it is missing.
    """
    path = Path(root)
    if not create and not (path / "store.sqlite").is_file():
        raise InputError(f"no session store in {path}: run `soie session run --store {path}`")
    return SessionStore(path)


def run_session(
    store: str | Path | SessionStore,
    participant_id: str,
    *,
    protocol: str = "human-robot",
    device: str = "sim",
    seed: int = 0,
    speed: float = 1.0,
    cohort: int = 12,
    quick: bool = False,
    trials: int | None = None,
    reading: str = "paper",
    realtime: bool = False,
    on_trial: Callable[[TrialSpec, TrialOutcome], None] | None = None,
    emg: str | None = None,
    emg_channels: tuple[str | int, str | int] = (0, 1),
    lsl_options: dict[str, Any] | None = None,
    limits: dict[str, float] | None = None,
    period_s: float = 0.001,
    display: dict[str, Any] | None = None,
    on_pause_request: Callable[[SessionMachine], None] | None = None,
    feed: SessionFeed | None = None,
) -> SessionRunResult:
    """Run (or resume) a participant's session, recording each trial as it ends.

    Parameters
    ----------
    store : path or SessionStore
        The store folder (created if missing).
    participant_id : str
        ``P01`` ... (:func:`soie.session.plan.participant_number`).
    protocol : str
        ``"human-robot"``.
    device : str
        ``"sim"`` or ``"udp://HOST:PORT"``.
    seed : int
        Root seed; part of the session (a resume must give the same).
    speed : float
        Speed-up factor over real time (dimensionless, > 0), or 0 for as fast as possible
        (module docstring).
    cohort : int
        Cohort size of the counterbalancing. 12.
    quick : bool
        Shortened timing (:data:`soie.session.plan.QUICK`); part of the session.
    trials : int, optional
        Only the first N trials; part of the session.
    reading : str
        The reading that picks the robot's gains (:func:`soie.session.plan.plan_session`);
        part of the session.
    realtime : bool
        On a device, run each trial's control loop under SCHED_FIFO (Linux, needs the
        privilege; :func:`soie.device.loop.run_loop`).
    on_trial : callable, optional
        Called as ``on_trial(spec, outcome)`` after each trial is recorded.
    emg : str, optional
        ``lsl:NAME``: read the EMG from that LSL stream during the trials, record it with
        each trial, and publish markers and the controller state
        (:mod:`soie.session.lsl_link`). Trials then last their real duration.
    emg_channels : (str or int, str or int)
        Flexor and extensor channel of the EMG stream (labels or 0-based indices).
    lsl_options : dict, optional
        Further keywords of :class:`soie.session.lsl_link.LslSession` (stream names,
        ``wait_s`` for a recorder).
    limits : dict, optional
        On a device, the controller's safety limits (a rig's
        :meth:`soie.rig.Rig.safety_limits`).
    period_s : float
        On a device, the control period, s (a rig's ``control_period_s``). 0.001.
    display : dict, optional
        Open the participant's screen (:class:`soie.session.feed.SessionFeed`'s
        ``display``: ``windowed``, ``screen``, ``geometry``).
    on_pause_request : callable, optional
        ``on_pause_request(machine)`` when the participant presses Esc: confirm with
        ``machine.confirm_request()`` (the session pauses after the current trial).
    feed : SessionFeed, optional
        The live channel to publish on (a console's); one is made otherwise.

    Returns
    -------
    SessionRunResult
    """
    tic = time.perf_counter()
    if not (isinstance(speed, int | float) and math.isfinite(speed) and speed >= 0):
        raise InputError(f"--speed must be a number >= 0 (0: as fast as possible), got {speed!r}")
    if 0 < speed < MIN_SPEED:
        # Slower than this, the first rest would outlast any session (1e-300: forever).
        raise InputError(
            f"--speed must be 0 (as fast as possible) or at least {MIN_SPEED:g}, got {speed:g}"
        )
    plan = plan_session(
        participant_id,
        protocol=protocol,
        device=device,
        seed=seed,
        cohort=cohort,
        quick=quick,
        trials=trials,
        reading=reading,
    )
    st = store if isinstance(store, SessionStore) else SessionStore(store)
    sid = plan.session_id
    planned = plan.planned
    if sid in st.sessions():
        planned = st.planned(sid)  # the stored plan is the plan; the settings must match
    st.open_session(
        sid,
        protocol=protocol,
        participant=plan.participant_id,
        seed=seed,
        planned=planned,
        settings=plan.store_settings,
    )
    specs = [planned_spec(p) for p in planned]
    done = st.completed(sid)
    todo = [s for s in specs if s.index not in done]
    recorded: list[int] = []
    marked = 0
    cal_version: int | None = None
    reused = False
    stopped: str | None = None
    link = None
    own_feed = feed is None
    if feed is None:
        feed = SessionFeed(
            speed=speed, display=display if todo else None, on_pause_request=on_pause_request
        )
    machine = feed.machine
    markers = (lsl_options or {}).get("marker_name")
    controls = SessionControls(st, sid, feed, streams={"emg": emg, "markers": markers})
    if todo and emg is not None:
        from soie.session.lsl_link import LslSession

        dt = plan.settings.hi5.control_period_s if plan.device_kind == "sim" else period_s
        opts: dict[str, Any] = {"control_period_s": dt, **(lsl_options or {})}
        link = LslSession(sid, emg, emg_channels, **opts)
    try:
        controls.start()
        if todo:
            with TrialSource(plan, device, realtime, limits, period_s) as participant:
                fresh = st.calibration(sid) is None
                if link is not None:
                    link.marker("session_start", session=sid, participant=plan.participant_id)
                    if fresh:
                        link.marker("calibration_start", participant=plan.participant_id)
                    if fresh and link.has_emg:  # on a device, with the handle held at 0
                        participant.calibrate = device_calibration(
                            link, plan.participant_id, participant, feed, limits
                        )
                cal, cal_version, reused = session_calibration(
                    st, sid, participant, plan.protocol_spec.calibration
                )
                if link is not None and fresh:
                    link.marker("calibration_end", participant=plan.participant_id)
                participant.calibrate = lambda protocol: cal  # the timeline reuses it
                if fresh and plan.device_kind == "sim":
                    show_calibration(feed, plan.protocol_spec.calibration)
                timeline = plan_timeline(
                    participant, specs, spec=plan.protocol_spec, execute=False
                ).timeline
                rows: dict[int, dict[str, Any]] = {
                    int(r["index"]): {str(k): v for k, v in r.items()}
                    for r in timeline.to_dict(orient="records")
                }
                first = todo[0].index
                anchor_session = 0.0 if first == 0 else float(rows[first]["rest_start_s"])
                on_device = isinstance(participant, DeviceParticipant)
                if on_device and first > 0:  # a resume goes on from the recorded timeline
                    anchor_session = recorded_stop_s(st, sid, first, anchor_session)
                live = plan.device_kind == "sim" and link is None
                pspec = plan.protocol_spec
                score: float | None = None
                last_condition = None
                participant.stop = controls.stop  # an abort reaches the 1 kHz loop
                for spec in todo:
                    if not controls.go_on():
                        stopped = why_stopped(machine)
                        break
                    row = rows[spec.index]
                    new = last_condition is not None and spec.condition != last_condition
                    gate = publish_trial_start(feed, plan, spec, participant, new_condition=new)
                    if live:
                        gate = before_trial(
                            feed,
                            spec,
                            row,
                            rest_s=pspec.rest_s,
                            countdown_s=pspec.countdown_s,
                            score_deg=score,
                            new_condition=new,
                        )
                        if not controls.go_on():  # paused during the rest: no trial
                            stopped = why_stopped(machine)
                            break
                    elif speed > 0 and on_device:
                        gate = device_between_trials(
                            feed,
                            participant.device,
                            spec,
                            rest_s=pspec.rest_s / speed,
                            countdown_s=pspec.countdown_s / speed,
                            period_s=participant.period_s,
                            score_deg=score,
                            new_condition=new,
                        )
                        if not controls.go_on():  # paused at the gate: no trial
                            stopped = why_stopped(machine)
                            break
                        # the timeline as it happened, in session time (resumes read it)
                        start = anchor_session + gate["wall_s"] * speed
                        row = row | {
                            "rest_start_s": anchor_session,
                            "centre_wait_s": gate["centre_wait_s"] * speed,
                            "countdown_restarts": gate["countdown_restarts"],
                            "start_s": start,
                            "stop_s": start + float(spec.duration_s),
                        }
                    last_condition = spec.condition
                    hook = device_cycle_hook(feed, participant.device) if on_device else None
                    if link is None:
                        outcome = (
                            participant.run_trial(spec, on_cycle=hook)
                            if hook is not None
                            else participant.run_trial(spec)
                        )
                        emg_frame = None
                    else:
                        outcome, emg_frame = _lsl_trial(link, participant, spec, hook)
                    if live:
                        replay_trial(feed, spec, outcome.samples)
                        err = outcome.measures.get("human_error_deg", math.nan)
                        show_score(feed, err, pspec.rest_s)
                    elif speed > 0:  # the trial ran in real time: the next waits count from now
                        anchor_session = float(row["stop_s"])
                    score = outcome.measures.get("human_error_deg")
                    frames = feed.frames_since(spec.index)
                    outcome = display_flags(feed, outcome, frames)
                    measures = dict(outcome.measures)
                    measures.update({f"gate_{k}": plain_value(v) for k, v in gate.items()})
                    for k in (
                        "rest_start_s",
                        "centre_wait_s",
                        "countdown_restarts",
                        "start_s",
                        "stop_s",
                    ):
                        measures[k] = plain_value(row[k])
                    st.record_trial(
                        sid,
                        spec.index,
                        outcome.samples,
                        measures=measures,
                        flags=controls.trial_flags(outcome.flags),
                        emg=emg_frame,
                        frames=frames,
                    )
                    machine.trial_ended()
                    controls.trial_recorded(spec.index)
                    recorded.append(spec.index)
                    marked += bool(outcome.flags.get("device_fault", False))
                    if on_trial is not None:
                        on_trial(spec, TrialOutcome(outcome.samples, measures, outcome.flags))
                    if link is not None and link.lost_reason is not None:
                        stopped = link.lost_reason
                        break
                if stopped is None and not machine.next_trial():
                    stopped = why_stopped(machine)
                if link is not None:
                    link.marker("session_end", session=sid)
    finally:
        controls.close()
        if link is not None:
            link.close()
        if own_feed:
            feed.close()
    return SessionRunResult(
        session_id=sid,
        recorded=recorded,
        already_done=len(done),
        status=st.status(sid),
        marked=marked,
        wall_s=time.perf_counter() - tic,
        stopped=stopped,
        calibration_version=cal_version,
        calibration_reused=reused,
    )


def _lsl_trial(
    link: Any, participant: Any, spec: TrialSpec, hook: Any = None
) -> tuple[TrialOutcome, Any]:
    """One trial with its EMG from LSL: markers, real duration, the state live per cycle."""
    link.marker(
        "trial_start", trial=spec.index, condition=spec.condition, controller=spec.controller
    )
    state = link.trial_state(link.now(), float(spec.robot_stiffness_Nm_per_rad) / DEG_PER_RAD)
    on_cycle = state.cycle
    if hook is not None:

        def on_cycle(t_s: float, q: float, tau: float, tripped: bool) -> None:
            state.cycle(t_s, q, tau, tripped)
            hook(t_s, q, tau, tripped)

    outcome = participant.run_trial(spec, on_cycle=on_cycle, on_start=state.start)
    # The trial's time 0 on LSL's clock: on a device the control loop's start, after the
    # device's reset; the cycles' stamps, the samples' lsl_time_s and the EMG window count
    # from it.
    t0 = state.t0_s
    deadline = t0 + float(spec.duration_s)
    for _ in range(1_000_000):  # a simulated trial takes its real time too
        now = link.now()
        state.flush(now)  # the cycles of a simulated trial as their times come
        left = deadline - now
        if left <= 0:
            break
        time.sleep(min(left, 0.01))
    state.flush()
    frame = link.emg_window(t0, deadline)
    samples = outcome.samples.copy()
    samples["lsl_time_s"] = t0 + samples["time_s"].to_numpy(float)
    flags = dict(outcome.flags)
    measures = dict(outcome.measures)
    flags["emg_samples"] = len(frame)
    valid = link.lost_reason is None
    flags["valid"] = valid
    if not valid:
        flags["invalid_reason"] = link.lost_reason
    link.marker("trial_end", trial=spec.index, valid=valid, reason=link.lost_reason or "")
    return TrialOutcome(samples, measures, flags), frame


def recalibrate_session(
    store: str | Path | SessionStore,
    participant_id: str,
    *,
    protocol: str = "human-robot",
    device: str = "sim",
    emg: str | None = None,
    emg_channels: tuple[str | int, str | int] = (0, 1),
    lsl_options: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Redo a session's calibration explicitly: a new version, the old ones kept.

    The session's seed, cohort and timing are the stored ones; the trials recorded so far
    are left alone, and the trials still to run use the new calibration.

    Parameters
    ----------
    store : path or SessionStore
        A store holding the session.
    participant_id : str
        The participant ID.
    protocol : str
        ``"human-robot"``.
    device : str
        ``"sim"`` or ``"udp://HOST:PORT"``, of the kind the session was created with.
    emg : str, optional
        ``lsl:NAME``: record the calibration holds from that LSL EMG stream, in real time,
        announced on the marker stream, as ``run_session(..., emg=...)`` does
        (:meth:`soie.session.lsl_link.LslSession.calibrate`).
    emg_channels : (str or int, str or int)
        Flexor and extensor channel of the EMG stream (labels or 0-based indices).
    lsl_options : dict, optional
        Further keywords of :class:`soie.session.lsl_link.LslSession`.

    Returns
    -------
    dict
        ``session_id``, ``version`` (the new one), ``versions`` (all), ``fit`` and
        ``quality`` of the new calibration.

    Raises
    ------
    soie.device.lsl.StreamLost
        When the EMG stream is lost during the calibration (nothing is stored).
    """
    st = store if isinstance(store, SessionStore) else open_store(store)
    sid = session_id(protocol, participant_id)
    info = st.session_settings(sid)
    cfg = info["settings"]
    plan = plan_session(
        participant_id,
        protocol=protocol,
        device=device,
        seed=int(info["seed"]),
        cohort=int(cfg.get("cohort", 12)),
        quick=bool(cfg.get("quick", False)),
        trials=cfg.get("trials"),
        reading=str(cfg.get("reading", "paper")),
    )
    if plan.device_kind != cfg.get("device", plan.device_kind):
        raise InputError(f"session {sid} runs on a {cfg.get('device')} device: give its --device")
    link = None
    if emg is not None:
        from soie.session.lsl_link import LslSession

        link = LslSession(sid, emg, emg_channels, **(lsl_options or {}))
    try:
        with TrialSource(plan, device, False) as participant:
            if link is not None:
                link.marker("calibration_start", participant=plan.participant_id)
                participant.calibrate = device_calibration(link, plan.participant_id, None, None)
            session_calibration(st, sid, participant, plan.protocol_spec.calibration, force=True)
            if link is not None:
                link.marker("calibration_end", participant=plan.participant_id)
    finally:
        if link is not None:
            link.close()
    cals = st.calibrations(sid)
    return {
        "session_id": sid,
        "version": cals[-1]["version"],
        "versions": [c["version"] for c in cals],
        "fit": cals[-1]["fit"],
        "quality": cals[-1]["quality"],
    }
