"""``soie console``: the experimenter's console of a session store, in a browser."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from soie.cli._flags import port_number

__all__ = ["register"]


def register(subparsers: Any) -> None:
    """Add ``console``."""
    p = subparsers.add_parser(
        "console",
        help="the experimenter's console: watch and steer a running session from a browser",
        description=(
            "Serve a local web page that shows the session running in the store (or the "
            "store's last state): its phase and trial, its streams' health, live traces of "
            "the last 10 s, its log; and pause, resume, abort or mark a trial invalid. "
            "Prints one line, console: http://HOST:PORT/?token=...; every request needs "
            "the token."
        ),
    )
    p.add_argument("--store", required=True, type=Path, metavar="DIR", help="the session store")
    p.add_argument(
        "--host", default="127.0.0.1", metavar="ADDR", help="address to listen on (127.0.0.1)"
    )
    p.add_argument(
        "--port", type=port_number, default=8765, metavar="N", help="port (8765; 0: any free)"
    )
    p.add_argument(
        "--allow-remote",
        action="store_true",
        help="allow a --host other than loopback: others on the network can then reach it",
    )
    p.set_defaults(handler=_console)


def _console(args: argparse.Namespace) -> int:
    from soie.console.serve import serve

    serve(args.store, host=args.host, port=args.port, allow_remote=args.allow_remote)
    return 0
