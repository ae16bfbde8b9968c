"""``soie session run --protocol robot-robot|human-human``: the two-handle protocols."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from typing import Any

from soie._errors import InputError
from soie.cli._flags import reading_from_args

__all__ = ["run_human_human", "run_robot_robot"]


def _pair_display(args: argparse.Namespace) -> dict[str, Any] | None:
    """The two screens of ``--protocol human-human --display`` (``--screen A B``)."""
    if not args.display:
        if args.window or args.screen is not None or args.photodiode:
            raise InputError("--window, --screen and --photodiode go with --display")
        return None
    screens = [0, 1] if args.screen is None else list(args.screen)
    if len(screens) != 2:
        raise InputError(
            f"--screen takes two numbers with --protocol human-human (one per participant), "
            f"got {len(screens)}"
        )
    from soie.rig import load_rig

    geometry = load_rig(args.rig).display() if args.rig is not None else {}
    return {
        "screens": tuple(screens),
        "windowed": args.window,
        "photodiode": args.photodiode,
        "geometry": geometry,
    }


#: ``session_run_settings`` and ``report_result`` of :mod:`soie.cli.session_commands`, passed
#: in by it (this module is its helper and does not import it).
Settings = Callable[[argparse.Namespace], dict[str, Any]]
Report = Callable[[argparse.Namespace, Any], int]


def run_robot_robot(
    args: argparse.Namespace, session_run_settings: Settings, report: Report
) -> int:
    """``session run --protocol robot-robot`` (:mod:`soie.session.robot_robot`)."""
    from soie.session.robot_robot import run_robot_robot_session

    def progress(trial: Any, outcome: Any) -> None:
        err = outcome.measures.get("error_rms_deg", math.nan)
        mark = "  MARKED: device fault" if outcome.flags.get("device_fault") else ""
        sys.stdout.write(
            f"trial {trial.index + 1:3d} {trial.controller:<4} b1 {trial.bias_1_deg:g} "
            f"b2 {trial.bias_2_deg:g} recorded (error {err:.3f} deg){mark}\n"
        )
        sys.stdout.flush()

    if args.display or args.emg or args.emg_channels:
        raise InputError("--display and --emg do not go with --protocol robot-robot")
    settings = session_run_settings(args)
    res = run_robot_robot_session(
        args.store,
        args.participant or "R01",
        seed=args.seed,
        quick=args.quick,
        trials=args.trials,
        realtime=args.realtime,
        on_trial=None if args.json else progress,
        device=settings["device"],
        limits=settings["limits"],
        period_s=settings["period_s"],
        reading=reading_from_args(args),
        hand=args.hand,
    )
    return report(args, res)


def run_human_human(
    args: argparse.Namespace, session_run_settings: Settings, report: Report
) -> int:
    """``session run --protocol human-human`` (:mod:`soie.session.human_human`)."""
    from soie.session.human_human import run_human_human_session

    def progress(row: Any, outcome: Any) -> None:
        e1 = outcome.measures.get("error_deg_1", math.nan)
        e2 = outcome.measures.get("error_deg_2", math.nan)
        mark = "  MARKED: device fault" if outcome.flags.get("device_fault") else ""
        sys.stdout.write(
            f"trial {int(row['index']) + 1:3d} block {row['block']} "
            f"{int(row['trial_in_block']) + 1:2d} recorded (errors {e1:.3f}, {e2:.3f} deg)"
            f"{mark}\n"
        )
        sys.stdout.flush()

    if args.participant is None or args.partner is None:
        raise InputError("--protocol human-human needs --participant ID and --partner ID")
    from soie.session.pair_emg import parse_pair_channels

    if args.emg_channels is not None and args.emg is None:
        raise InputError("--emg-channels needs --emg lsl:NAME")
    pair_channels = parse_pair_channels(args.emg_channels)
    if args.emg is not None:
        from soie.device.lsl import parse_emg_source

        parse_emg_source(args.emg)
    if getattr(args, "reading_given", False) or args.hand:
        raise InputError(
            "--reading and --hand go with --protocol robot-robot or human-robot (a pair of "
            "people has no robot to choose an impedance for)"
        )
    display = _pair_display(args)
    emg, args.emg, args.emg_channels = args.emg, None, None  # a pair's four channels
    settings = session_run_settings(args)
    res = run_human_human_session(
        args.store,
        args.participant,
        args.partner,
        device=settings["device"],
        seed=args.seed,
        trials=args.trials,
        realtime=args.realtime,
        period_s=settings["period_s"],
        on_trial=None if args.json else progress,
        display=display,
        speed=args.speed,
        emg=emg,
        emg_channels=pair_channels,
    )
    return report(args, res)
