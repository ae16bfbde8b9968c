"""``soie udp-sim-server``: the simulated Hi5 handle served over UDP (docs/device.md)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from soie._errors import InputError
from soie.cli._flags import nonneg_int

__all__ = ["register", "server_settings"]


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
        "--rig",
        type=Path,
        default=None,
        metavar="FILE",
        help="a rig file (soie rig init): the handle's inertia, limits and sensors, the "
        "spring, the control period and udp_address; flags override it",
    )
    p.add_argument(
        "--port",
        type=_port,
        default=None,
        metavar="P",
        help="UDP port (0: a free one; required without a rig's udp_address)",
    )
    p.add_argument(
        "--host",
        default=None,
        metavar="ADDR",
        help="address to listen on (default 127.0.0.1, or the rig's)",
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
        "--handles",
        type=int,
        choices=(1, 2),
        default=1,
        help="1: one handle on a spring to the target; 2: both handles on the spring to "
        "each other, handle 2 on the next port (docs/device.md, Two handles)",
    )
    p.add_argument(
        "--hand", action="store_true", help="with --handles 2: a relaxed hand in handle 2"
    )
    p.add_argument(
        "--seconds",
        type=_seconds,
        default=7200.0,
        metavar="S",
        help="stop after this long (default %(default)s)",
    )
    p.set_defaults(handler=_serve)


def server_settings(args: argparse.Namespace) -> dict[str, Any]:
    """Keyword arguments of :class:`soie.device.sim_server.SimHi5Server`: flags over ``--rig``.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed ``udp-sim-server`` arguments (``rig``, ``host``, ``port``).

    Returns
    -------
    dict
        ``host``, ``port``; with a rig also ``hi5`` (:class:`soie.sim.hi5.Hi5Params`),
        ``spring_Nm_per_rad`` (Nm/rad) and ``period_s`` (s).
    """
    from soie.rig import load_rig

    out: dict[str, Any] = {}
    host, port = "127.0.0.1", None
    if args.rig is not None:
        from soie.device.udp import parse_udp_url
        from soie.sim.hi5 import Hi5Params

        rig = load_rig(args.rig)
        if rig.udp_address:
            host, port = parse_udp_url(rig.udp_address)
        hi5: dict[str, Any] = dict(rig.hi5_params())
        out.update(
            hi5=Hi5Params(**hi5),
            spring_Nm_per_rad=rig.spring_Nm_per_rad,
            period_s=rig.control_period_s,
        )
    host = args.host if args.host is not None else host
    port = args.port if args.port is not None else port
    if not host:
        raise InputError("--host must not be empty")
    if port is None:
        raise InputError("--port is required (or a --rig with udp_address)")
    out.update(host=host, port=port)
    return out


def _serve(args: argparse.Namespace) -> int:
    from soie.device.sim_server import SimHi5Server
    from soie.sim.target import HUMAN_ROBOT_TARGET, ROBOT_ROBOT_TARGET

    target = HUMAN_ROBOT_TARGET if args.target == "human-robot" else ROBOT_ROBOT_TARGET
    if args.handles == 2:
        return _serve_two(args, target)
    if args.hand:
        raise InputError("--hand goes with --handles 2")
    server = SimHi5Server(
        seed=args.seed,
        target=target,
        max_seconds=args.seconds,
        **server_settings(args),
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


def _serve_two(args: argparse.Namespace, target: Any) -> int:
    """``--handles 2``: the simulated dyad (:class:`soie.device.two_handles.SimDyadServer`)."""
    from soie.device.two_handles import SimDyadServer

    settings = server_settings(args)
    server = SimDyadServer(
        seed=args.seed, target=target, hand=args.hand, max_seconds=args.seconds, **settings
    )
    try:
        sys.stdout.write(f"listening {server.url}\n")
        sys.stdout.flush()
        server.serve(args.seconds)
    finally:
        server.stop()
    parts = []
    for h in (1, 2):
        c = server.link_stats(h)
        parts.append(f"handle {h}: {c.sent} samples, {c.accepted} commands used, {c.lost} lost")
    print(f"served {server.resets} trials; " + "; ".join(parts))
    return 0
