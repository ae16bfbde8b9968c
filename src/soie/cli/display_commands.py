"""``soie display --check``: measure the participant's screen."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from soie._errors import InputError
from soie.cli._flags import nonneg_int, print_json

__all__ = ["register"]


def _seconds(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a number of seconds > 0")
    return v


def register(subparsers: Any) -> None:
    """Add ``display``."""
    p = subparsers.add_parser(
        "display",
        help="the participant's screen: measure its refresh and dropped frames",
        description=(
            "Flip the participant's screen for S seconds (after measuring its refresh as the "
            "median of 60 flips) and report the refresh, the frame interval's median and 99th "
            "percentile and the dropped frames (a flip more than 1.5 periods after the last)."
        ),
    )
    p.add_argument("--check", action="store_true", help="measure the screen (required)")
    p.add_argument("--seconds", type=_seconds, default=5.0, metavar="S", help="default 5")
    p.add_argument("--window", action="store_true", help="a window instead of full screen")
    p.add_argument("--screen", type=nonneg_int, default=0, metavar="N", help="screen (0)")
    p.add_argument(
        "--rig", type=Path, default=None, metavar="FILE", help="a rig file: its [display]"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=_display)


def _display(args: argparse.Namespace) -> int:
    if not args.check:
        raise InputError("soie display needs --check (the session opens the screen itself)")
    from soie.display.geometry import ScreenGeometry
    from soie.display.process import check_screen
    from soie.rig import load_rig

    geometry = ScreenGeometry(**load_rig(args.rig).display()) if args.rig else ScreenGeometry()
    d = check_screen(args.seconds, windowed=args.window, screen=args.screen, geometry=geometry)
    if args.json:
        print_json(d)
        return 0
    paced = "" if d["vsync"] else " (no vertical blank: flips paced by the window)"
    print(
        f"refresh {d['refresh_hz']:.2f} Hz{paced}; frame interval median "
        f"{d['frame_interval_median_ms']:.2f} ms, p99 {d['frame_interval_p99_ms']:.2f} ms; "
        f"{d['frames']} frames, {d['dropped_frames']} dropped"
    )
    return 0
