"""The child process of :class:`soie.session.soak.LoopbackRig`: the simulated Hi5 server
(and the fault proxy in front of it) on 127.0.0.1, ordered by JSON lines.

A module of its own, importing neither the session nor the experiments layers (nor scipy,
which those bring): the child starts on about half the CPU, and its 1 kHz threads run
sooner beside the controller under test.
"""

from __future__ import annotations

import contextlib
import json
import select
import sys
import time

from soie.device.faults import FaultProxy, FaultRates
from soie.device.sim_server import SimHi5Server

__all__ = ["rig_child"]


def rig_child() -> None:
    """The child process of :class:`soie.session.soak.LoopbackRig`: JSON lines on stdin
    (orders) and stdout.

    Reads one line of settings, starts the server (and the proxy), prints
    ``{"address": [host, port]}``, then obeys ``{"blackout": s}`` and ``{"stop": true}``
    until stopped, stdin closes or ``max_seconds`` passes; prints the counters last.
    """
    cfg = json.loads(sys.stdin.readline())
    max_s = float(cfg["max_seconds"])
    rates = None if cfg["rates"] is None else FaultRates(**cfg["rates"])
    rt = bool(cfg["realtime"])
    server = SimHi5Server(
        seed=int(cfg["seed"]), log_states=bool(cfg["log"]), max_seconds=max_s, realtime=rt
    )
    proxy = None
    try:
        server.start()
        address = server.address
        if rates is not None:
            proxy = FaultProxy(
                address, rates=rates, seed=int(cfg["seed"]), max_seconds=max_s, realtime=rt
            )
            address = proxy.start().address
        sys.stdout.write(json.dumps({"address": list(address)}) + "\n")
        sys.stdout.flush()
        end = time.monotonic() + max_s
        while time.monotonic() < end:
            ready, _, _ = select.select([sys.stdin], [], [], 0.05)
            if not ready:
                continue
            line = sys.stdin.readline()
            if not line:
                break
            msg = json.loads(line)
            if "blackout" in msg and proxy is not None:
                proxy.blackout(float(msg["blackout"]))
            if msg.get("stop"):
                break
    finally:
        if proxy is not None:
            proxy.stop()
        server.stop()
        out = {
            "server": server.stats().to_dict(),
            "proxy": None if proxy is None else proxy.counts(),
            "log": [[seq, *vals] for seq, vals in server.state_log().items()],
        }
        with contextlib.suppress(BrokenPipeError, OSError):  # the parent may be gone
            sys.stdout.write(json.dumps(out) + "\n")
            sys.stdout.flush()
