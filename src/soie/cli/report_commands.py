"""``soie reproduce``: the main job."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from soie.cli._flags import add_jobs_flag, nonneg_int

__all__ = ["register"]


def register(sub: Any) -> None:
    """Add ``reproduce`` to an argparse subparsers object."""
    from soie.readings import READINGS
    from soie.report.reproduce import PARTS

    p = sub.add_parser(
        "reproduce",
        help="run the SOIE map and the paper's experiments and write report.html",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=Path("soie-output"),
        metavar="DIR",
        help="output folder (default %(default)s)",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="fewer trials and participants, the same code paths (about a minute)",
    )
    p.add_argument("--seed", type=nonneg_int, default=0, metavar="N", help="seed (default 0)")
    p.add_argument(
        "--parts",
        nargs="+",
        choices=list(PARTS),
        default=None,
        metavar="PART",
        help=f"a subset of: {', '.join(PARTS)}",
    )
    p.add_argument(
        "--reading",
        choices=list(READINGS),
        default="paper",
        metavar="NAME",
        help=f"model reading of the parts: {', '.join(READINGS)} (default paper)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    add_jobs_flag(p)
    p.add_argument(
        "--no-cache",
        action="store_true",
        help="compute every experiment afresh in each part (by default the claims part "
        "reuses, in memory, the experiments the other parts ran with the same settings)",
    )
    p.set_defaults(handler=_reproduce)


def _reproduce(args: argparse.Namespace) -> int:
    from soie.report.reproduce import reproduce

    r = reproduce(
        args.out,
        quick=args.quick,
        seed=args.seed,
        parts=None if args.parts is None else tuple(args.parts),
        progress=not args.no_progress,
        reading=args.reading,
        no_cache=args.no_cache,
        workers=args.workers,
    )
    print(f"wrote {r.report} ({r.summary['seconds']['total']:.1f} s)")
    return 0
