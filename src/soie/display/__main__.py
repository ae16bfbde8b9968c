"""``python -m soie.display``: the participant's screen on a session's live channel.

Started by ``soie session run --display``; by hand::

    python -m soie.display --channel NAME [--spool PATH] [--window] [--screen N]
        [--pixel-size-mm X --screen-width-mm W --expected-refresh-hz R --gain-mm-per-deg G]
        [--photodiode] [--no-lsl]

It prints its timing summary (:func:`soie.display.process.timing_summary`) as one JSON
line on stdout when it ends. Bad arguments: one line on stderr, exit 2.
"""

from __future__ import annotations

import argparse
import json
import sys

from soie._errors import InputError
from soie.display.geometry import ScreenGeometry


def main(argv: list[str] | None = None) -> int:
    """Run the display process; its exit status.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (``sys.argv[1:]`` by default).
    """
    ap = argparse.ArgumentParser(prog="python -m soie.display")
    ap.add_argument("--channel", required=True)
    ap.add_argument("--spool")
    ap.add_argument("--window", action="store_true")
    ap.add_argument("--screen", type=int, default=0)
    ap.add_argument("--photodiode", action="store_true")
    ap.add_argument("--no-lsl", action="store_true")
    ap.add_argument("--max-frames", type=int)
    for k in ScreenGeometry.__dataclass_fields__:
        ap.add_argument("--" + k.replace("_", "-"), type=float)
    args = ap.parse_args(argv)
    from soie.display.process import run_display

    try:
        kw = {
            k: getattr(args, k)
            for k in ScreenGeometry.__dataclass_fields__
            if getattr(args, k) is not None
        }
        out = run_display(
            args.channel,
            spool=args.spool,
            windowed=args.window,
            screen=args.screen,
            geometry=ScreenGeometry(**kw),
            lsl=not args.no_lsl,
            photodiode=args.photodiode,
            max_frames=args.max_frames,
        )
    except InputError as exc:
        print(f"soie display: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
