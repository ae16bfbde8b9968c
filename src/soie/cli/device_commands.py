"""``soie udp-sim-server``: the simulated Hi5 handle served over UDP (docs/device.md)."""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from soie._errors import InputError
from soie.cli._flags import nonneg_int

__all__ = ["register"]


def _port(text: str) -> int:
    """argparse type: a UDP port 0..65535 (0 picks a free one)."""
    v = nonneg_int(text)
    if v > 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port 0..65535")
    return v


def _seconds(text: str) -> float:
    """argparse type: a finite number of seconds > 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a number of seconds > 0")
    return v


def register(subparsers: Any) -> None:
    """Add ``udp-sim-server`` to an argparse subparsers object."""
    p = subparsers.add_parser(
        "udp-sim-server",
        help="serve a simulated Hi5 handle over UDP at 1 kHz (for --device udp://...)",
        description=(
            "A simulated Hi5 handle on the virtual spring to a partner that follows the "
            "target, stepped at 1 kHz from the torque commands it receives, speaking the "
            "packet protocol of docs/device.md. Prints 'listening udp://HOST:PORT', then "
            "serves until --seconds pass or it is interrupted."
        ),
    )
    p.add_argument(
        "--port", type=_port, required=True, metavar="P", help="UDP port (0: a free one)"
    )
    p.add_argument(
        "--host",
        default="127.0.0.1",
        metavar="ADDR",
        help="address to listen on (default %(default)s)",
    )
    p.add_argument(
        "--seed", type=nonneg_int, default=0, metavar="N", help="seed of the target phases"
    )
    p.add_argument(
        "--target",
        choices=("human-robot", "robot-robot"),
        default="human-robot",
        help="which experiment's target (default %(default)s)",
    )
    p.add_argument(
        "--seconds",
        type=_seconds,
        default=7200.0,
        metavar="S",
        help="stop after this long (default %(default)s)",
    )
    p.set_defaults(handler=_serve)


def _serve(args: argparse.Namespace) -> int:
    from soie.device.sim_server import SimHi5Server
    from soie.sim.target import HUMAN_ROBOT_TARGET, ROBOT_ROBOT_TARGET

    target = HUMAN_ROBOT_TARGET if args.target == "human-robot" else ROBOT_ROBOT_TARGET
    if not args.host:
        raise InputError("--host must not be empty")
    server = SimHi5Server(
        host=args.host,
        port=args.port,
        seed=args.seed,
        target=target,
        max_seconds=args.seconds,
    )
    try:
        sys.stdout.write(f"listening {server.url}\n")
        sys.stdout.flush()
        server.serve(args.seconds)
    finally:
        server.stop()
    s = server.stats()
    print(
        f"served {s.states_sent} samples, {s.resets} trials; commands: "
        f"{s.commands.accepted} used, {s.commands.lost} lost, {s.commands.malformed} malformed"
    )
    return 0
