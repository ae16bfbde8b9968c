"""``soie session run | status | recalibrate | export``: sessions in a crash-safe store."""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

from soie._errors import InputError
from soie.cli._flags import (
    add_reading_flag,
    nonneg_int,
    port_number,
    positive_int,
    print_json,
    reading_from_args,
)

__all__ = ["register", "session_run_settings"]


def _speed(text: str) -> float:
    """argparse type: a finite number >= 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(v) and v >= 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number >= 0")
    if 0 < v < 1e-3:
        raise argparse.ArgumentTypeError(
            f"{text!r}: give 0 (as fast as possible) or a speed of at least 0.001"
        )
    return v


def register(subparsers: Any) -> None:
    """Add ``session`` with its ``run``, ``status`` and ``export`` subcommands."""
    p = subparsers.add_parser(
        "session",
        help="run, resume, check and export experiment sessions (crash-safe store)",
        description=(
            "Experiment sessions that lose nothing: each trial is recorded into the store "
            "(SQLite index, one Parquet file per trial) when it ends; a killed session "
            "resumes at the next trial with the same command."
        ),
    )
    # The actions parse as the command itself does (soie.cli's one-line usage errors).
    sub = p.add_subparsers(dest="session_command", metavar="ACTION", parser_class=type(p))
    sub.required = True

    r = sub.add_parser(
        "run",
        help="run or resume one participant's session",
        description=(
            "Run the protocol for one participant, recording every trial as it ends. Run the "
            "same command again to resume after an interruption; the trial plan (randomised "
            "order, gains) is fixed when the session is created."
        ),
    )
    r.add_argument(
        "--protocol",
        default="human-robot",
        metavar="NAME",
        help="protocol: human-robot (default), robot-robot or human-human",
    )
    r.add_argument(
        "--partner",
        default=None,
        metavar="ID",
        help="human-human: partner 1's ID (the participant is partner 0), e.g. P02",
    )
    r.add_argument(
        "--participant",
        default=None,
        metavar="ID",
        help="participant ID ending in its number 1..cohort, e.g. P01 (robot-robot: the "
        "session's name, default R01)",
    )
    r.add_argument(
        "--hand",
        action="store_true",
        help="robot-robot: an experimenter's relaxed hand is in handle 2",
    )
    r.add_argument("--store", required=True, type=Path, metavar="DIR", help="the session store")
    r.add_argument(
        "--rig",
        type=Path,
        default=None,
        metavar="FILE",
        help="a rig file (soie rig init): UDP address, safety limits, control period, EMG "
        "stream and channels; flags override it",
    )
    r.add_argument(
        "--device",
        default=None,
        metavar="sim|udp://HOST:PORT",
        help="simulated participant and robot (sim, default; the rig's udp_address with --rig) "
        "or a rig over UDP",
    )
    r.add_argument(
        "--speed",
        type=_speed,
        default=1.0,
        metavar="X",
        help="speed-up over real time; 0 = as fast as possible (default %(default)s)",
    )
    r.add_argument(
        "--seed", type=nonneg_int, default=0, metavar="N", help="root seed (default %(default)s)"
    )
    r.add_argument(
        "--cohort",
        type=positive_int,
        default=12,
        metavar="N",
        help="cohort size of the counterbalancing (default %(default)s)",
    )
    r.add_argument(
        "--trials", type=positive_int, default=None, metavar="N", help="only the first N trials"
    )
    add_reading_flag(r)
    r.add_argument(
        "--quick",
        action="store_true",
        help="1 s trials, 0.25 s rests, 0.15 s countdowns (same code path)",
    )
    r.add_argument(
        "--realtime",
        action="store_true",
        help="on a device, run the 1 kHz loop under SCHED_FIFO (Linux, needs the privilege)",
    )
    r.add_argument(
        "--emg",
        default=None,
        metavar="lsl:NAME",
        help="read the EMG from this LSL stream during the trials; publish markers and state",
    )
    r.add_argument(
        "--emg-channels",
        default=None,
        metavar="F,E",
        help="flexor and extensor channel of the EMG stream (labels or indices; default 0,1); "
        "human-human: F1,E1,F2,E2, two per participant (default 0,1,2,3)",
    )
    r.add_argument(
        "--display",
        action="store_true",
        help="open the participant's screen (full screen; pyglet, the display extra)",
    )
    r.add_argument(
        "--screen",
        type=nonneg_int,
        nargs="+",
        default=None,
        metavar="N",
        help="its screen (default 0); human-human: two, partner 0's and partner 1's (default 0 1)",
    )
    r.add_argument("--window", action="store_true", help="the screen in a window, not full")
    r.add_argument(
        "--photodiode", action="store_true", help="draw the photodiode patch (docs/howto/lab.md)"
    )
    r.add_argument(
        "--console",
        action="store_true",
        help="start the experimenter's console with the session (soie console), own process",
    )
    r.add_argument(
        "--console-port",
        type=port_number,
        default=None,
        metavar="N",
        help="its port (8765; 0: any free one)",
    )
    r.add_argument("--json", action="store_true", help="print one JSON line at the end")
    r.set_defaults(handler=_run)

    s = sub.add_parser("status", help="completed, expected, duplicate and corrupt trials")
    s.add_argument("--store", required=True, type=Path, metavar="DIR", help="the session store")
    s.add_argument("--participant", default=None, metavar="ID", help="one participant's session")
    s.add_argument(
        "--protocol",
        default="human-robot",
        metavar="NAME",
        help="protocol of --participant's session: human-robot (default), robot-robot or "
        "human-human (--participant P01-P02: the pair)",
    )
    s.add_argument("--json", action="store_true", help="print one JSON line")
    s.set_defaults(handler=_status)

    c = sub.add_parser(
        "recalibrate",
        help="redo a participant's calibration (a new version; the old one is kept)",
        description=(
            "Calibrate the participant again and store it as a new version; the trials still "
            "to run use it. A resumed session never recalibrates by itself."
        ),
    )
    c.add_argument("--store", required=True, type=Path, metavar="DIR", help="the session store")
    c.add_argument("--participant", required=True, metavar="ID", help="the participant ID")
    c.add_argument(
        "--protocol", default="human-robot", metavar="NAME", help="protocol (human-robot)"
    )
    c.add_argument(
        "--device", default="sim", metavar="sim|udp://HOST:PORT", help="the session's device"
    )
    c.add_argument(
        "--emg",
        default=None,
        metavar="lsl:NAME",
        help="record the calibration holds from this LSL EMG stream (in real time)",
    )
    c.add_argument(
        "--emg-channels",
        default=None,
        metavar="F,E",
        help="flexor and extensor channel of the EMG stream (labels or indices; default 0,1)",
    )
    c.add_argument("--json", action="store_true", help="print one JSON line")
    c.set_defaults(handler=_recalibrate)

    e = sub.add_parser(
        "export",
        help="write the analysis-ready tables (trials, samples, condition means)",
        description=(
            "Write trials.parquet/.csv (one row per intact trial, the columns the human-robot "
            "analysis reads), samples.parquet, condition_means.csv and export.json to DIR."
        ),
    )
    e.add_argument("--store", required=True, type=Path, metavar="DIR", help="the session store")
    e.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    e.add_argument("--participant", default=None, metavar="ID", help="only this participant")
    e.add_argument(
        "--protocol",
        default="human-robot",
        metavar="NAME",
        help="the sessions' protocol: human-robot (default), robot-robot or human-human "
        "(also writes human_data.csv for soie fit-human --data)",
    )
    e.add_argument("--json", action="store_true", help="print export.json as one JSON line")
    e.set_defaults(handler=_export)


def _run(args: argparse.Namespace) -> int:
    if args.protocol in ("robot-robot", "human-human") and args.console:
        raise InputError("--console goes with --protocol human-robot (for now)")
    if args.protocol in ("robot-robot", "human-human") and args.cohort != 12:
        raise InputError("--cohort goes with --protocol human-robot")
    if args.protocol == "robot-robot":
        from soie.cli.session_protocols import run_robot_robot

        return run_robot_robot(args, session_run_settings, report_result)
    if args.protocol == "human-human":
        if args.quick:
            raise InputError("--quick goes with human-robot and robot-robot: use --trials N")
        from soie.cli.session_protocols import run_human_human

        return run_human_human(args, session_run_settings, report_result)
    if args.partner is not None:
        raise InputError("--partner goes with --protocol human-human")
    if args.participant is None:
        raise InputError("--participant is required (e.g. --participant P01)")
    if args.hand:
        raise InputError("--hand goes with --protocol robot-robot")

    def progress(spec: Any, outcome: Any) -> None:
        err = outcome.measures.get("robot_error_deg", math.nan)
        mark = "  MARKED: device fault" if outcome.flags.get("device_fault") else ""
        if outcome.flags.get("valid") is False:
            mark += f"  INVALID: {outcome.flags.get('invalid_reason')}"
        sys.stdout.write(
            f"trial {spec.index + 1:3d} {spec.phase:<11} {spec.controller:<4} "
            f"{spec.condition:<4} recorded (robot error {err:.3f} deg){mark}\n"
        )
        sys.stdout.flush()

    settings = session_run_settings(args)
    if args.display:
        from soie.rig import load_rig

        geometry = load_rig(args.rig).display() if args.rig is not None else {}
        settings["display"] = {
            "windowed": args.window,
            "screen": _one_screen(args.screen),
            "photodiode": args.photodiode,
            "geometry": geometry,
        }
        settings["on_pause_request"] = _ask_experimenter
    elif args.window or args.screen is not None or args.photodiode:
        raise InputError("--window, --screen and --photodiode go with --display")
    if args.console_port is not None and not args.console:
        raise InputError("--console-port goes with --console")
    console = _start_console(args) if args.console else None
    try:
        res = _run_session(args, settings, progress)
    finally:
        if console is not None:  # the session is over: its console goes with it
            console.terminate()
            try:
                console.wait(10)
            except subprocess.TimeoutExpired:
                console.kill()
    return report_result(args, res)


def _start_console(args: argparse.Namespace) -> Any:
    """Start ``soie console`` on the run's store as its own process; print its line."""
    from soie.console.serve import DEFAULT_PORT, spawn_console
    from soie.data.store import SessionStore

    SessionStore(args.store)  # the console attaches to the store: it must exist
    port = DEFAULT_PORT if args.console_port is None else args.console_port
    proc, line = spawn_console(args.store, port=port)
    print(line, file=sys.stderr if args.json else sys.stdout, flush=True)  # --json: one line
    return proc


def _run_session(args: argparse.Namespace, settings: dict[str, Any], progress: Any) -> Any:
    from soie.session import run_session

    return run_session(
        args.store,
        args.participant,
        protocol=args.protocol,
        seed=args.seed,
        speed=args.speed,
        cohort=args.cohort,
        quick=args.quick,
        trials=args.trials,
        reading=reading_from_args(args),
        realtime=args.realtime,
        on_trial=None if args.json else progress,
        **settings,
    )


def _one_screen(screens: list[int] | None) -> int:
    """The one ``--screen`` of a one-participant session (0 without the flag)."""
    if screens is None:
        return 0
    if len(screens) != 1:
        raise InputError(f"--screen takes one number here, got {len(screens)}")
    return int(screens[0])


def _ask_experimenter(machine: Any) -> None:
    """Esc on the participant's screen: ask the experimenter, on the terminal, to confirm.

    On a terminal a thread reads the answer (``p`` + Enter pauses after the current trial,
    anything else dismisses it); without one the request is reported and dismissed, since
    nobody can confirm it. The screen never ends a session by itself.
    """
    import threading

    sys.stderr.write("soie: the participant asked for a pause (Esc): type p + Enter to pause\n")
    sys.stderr.flush()
    if not sys.stdin.isatty():
        machine.dismiss_request()
        return

    def answer() -> None:
        line = sys.stdin.readline().strip().lower()
        if line == "p" and machine.pending_request is not None:
            machine.confirm_request()
            sys.stderr.write("soie: pausing after this trial\n")
        else:
            machine.dismiss_request()

    threading.Thread(target=answer, name="soie-confirm-pause", daemon=True).start()


def session_run_settings(args: argparse.Namespace) -> dict[str, Any]:
    """The device, EMG and safety settings of ``soie session run``: the flags over ``--rig``.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed ``session run`` arguments (``rig``, ``device``, ``emg``, ``emg_channels``).

    Returns
    -------
    dict
        ``device``, ``emg``, ``emg_channels``, ``limits`` (None without a rig) and
        ``period_s`` (s), keyword arguments of :func:`soie.session.run_session`.
    """
    from soie.rig import load_rig

    rig = load_rig(args.rig) if args.rig is not None else None
    device = args.device or (rig.udp_address if rig is not None and rig.udp_address else "sim")
    emg = args.emg
    if emg is None and rig is not None and rig.emg_stream:
        emg = f"lsl:{rig.emg_stream}"
    emg, channels = _emg_settings(
        emg, args.emg_channels, rig.emg_channels() if rig is not None else (0, 1)
    )
    return {
        "device": device,
        "emg": emg,
        "emg_channels": channels,
        "limits": rig.safety_limits() if rig is not None else None,
        "period_s": rig.control_period_s if rig is not None else 0.001,
    }


def _emg_settings(emg: str | None, channels_flag: str | None, default: Any) -> tuple[Any, Any]:
    """The checked ``--emg`` source and ``--emg-channels`` (the default without the flag)."""
    channels = default
    if channels_flag is not None:
        from soie.data.streams import parse_emg_channels

        if emg is None:
            raise InputError("--emg-channels needs --emg lsl:NAME")
        channels = parse_emg_channels(channels_flag)
    if emg is not None:
        from soie.device.lsl import parse_emg_source

        parse_emg_source(emg)
    return emg, channels


def report_result(args: argparse.Namespace, res: Any) -> int:
    if args.json:
        print_json(res.to_dict())
        return 1 if res.stopped else 0
    st = res.status
    if res.calibration_version is not None:
        how = "reused from the store" if res.calibration_reused else "made and stored"
        print(f"calibration v{res.calibration_version}: {how}")
    print(
        f"{res.session_id}: {st.completed_trials}/{st.expected_trials} trials "
        f"({len(res.recorded)} now, {res.already_done} before; {res.marked} marked) "
        f"in {res.wall_s:.1f} s"
    )
    if res.stopped:
        print(f"session stopped: {res.stopped}")
        return 1
    return 0


def _status(args: argparse.Namespace) -> int:
    from soie.session import session_status

    d = session_status(args.store, participant_id=args.participant, protocol=args.protocol)
    if args.json:
        print_json(d)
        return 0
    rows = d["sessions"] if "sessions" in d else [d]
    for r in rows:
        print(
            f"{r['session_id']}: {r['completed_trials']}/{r['expected_trials']} trials, "
            f"{r['duplicates']} duplicates, {r['corrupt']} corrupt, {r['orphans']} orphans, "
            f"next {r['next_trial'] if r['next_trial'] is not None else '-'}"
            + (f", {r['invalid']} invalid" if r.get("invalid") else "")
            + (", paused" if r.get("paused") else "")
            + (", aborted" if r.get("aborted") else "")
        )
    if not rows:
        print(f"no sessions in {args.store}")
    return 0


def _recalibrate(args: argparse.Namespace) -> int:
    from soie.device.lsl import StreamLost
    from soie.session import recalibrate_session

    emg, channels = _emg_settings(args.emg, args.emg_channels, (0, 1))
    try:
        d = recalibrate_session(
            args.store,
            args.participant,
            protocol=args.protocol,
            device=args.device,
            emg=emg,
            emg_channels=channels,
        )
    except StreamLost as exc:  # the holds were cut short
        sys.stderr.write(f"soie: calibration not stored: {exc}\n")
        return 1
    if args.json:
        print_json(d)
        return 0
    old = ", ".join(f"v{v}" for v in d["versions"][:-1]) or "none"
    print(f"{d['session_id']}: calibration v{d['version']} stored (kept: {old})")
    return 0


def _export(args: argparse.Namespace) -> int:
    from soie.session import export_sessions

    if args.out.resolve() == args.store.resolve():
        raise InputError("--out must not be the --store folder")
    d = export_sessions(
        args.store, args.out, participant_id=args.participant, protocol=args.protocol
    )
    if args.json:
        print_json(d)
        return 0
    print(
        f"{d['trials']} trials of {d['sessions']} sessions ({d['skipped_corrupt']} corrupt "
        f"skipped, {d['marked']} marked), {d['samples']} samples: wrote {args.out}"
    )
    return 0
