"""The lab suite's console part: the 1 kHz loop with the experimenter's console attached.

The loop of :func:`soie.bench.lab.bench_lab` runs again on a session's live channel, with
the session's controls and liveness record beating into a store
(:class:`soie.session.controls.SessionControls`), while ``soie console`` (its own process)
watches that store and one websocket client (a third process) receives what the console
pushes. Keys:

- ``loop_late_fraction_with_console``: fraction of the loop's cycles more than 0.5 ms late;
- ``console_update_hz``: ``samples`` messages the client received per second (the traces'
  refresh rate; the aim is at least 20);
- ``console_samples_hz``: trace samples it received per second (the console samples the
  live channel at 100 Hz);
- ``console_state_hz``: ``state`` messages per second.

The console is started through the command line (``python -m soie console``), never
imported: only the command line imports it.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from collections.abc import Callable
from typing import Any

__all__ = ["CLIENT", "bench_console"]

#: The websocket client: counts what it receives for ARGV[2] seconds, prints one JSON line.
CLIENT = """
import json, sys, time
from websockets.sync.client import connect
url, secs = sys.argv[1], float(sys.argv[2])
n = {"samples": 0, "state": 0, "values": 0}
with connect(url, max_size=2**24) as ws:
    ws.recv(timeout=10)
    t0 = time.monotonic()
    while time.monotonic() - t0 < secs:
        m = json.loads(ws.recv(timeout=10))
        n[m["type"]] = n.get(m["type"], 0) + 1
        n["values"] += len(m.get("t", []))
    n["seconds"] = time.monotonic() - t0
print(json.dumps(n))
"""


def bench_console(loop: Callable[[Any, float], dict[str, Any]], seconds: float) -> dict[str, Any]:
    """The loop with a console and a client attached (module docstring).

    Parameters
    ----------
    loop : callable
        ``loop(feed, seconds) -> dict`` with ``late_fraction`` (:func:`soie.bench.lab`'s).
    seconds : float
        The loop's duration, s.

    Returns
    -------
    dict
        The keys of the module docstring.
    """
    import json

    from soie.data.store import SessionStore
    from soie.session.controls import SessionControls
    from soie.session.feed import SessionFeed

    sid = "bench-console"
    with tempfile.TemporaryDirectory(prefix="soie-bench-console-") as root:
        store = SessionStore(root)
        plan = [{"index": 0, "duration_s": seconds, "participant_id": "bench"}]
        store.open_session(sid, protocol="bench", participant="bench", seed=0, planned=plan)
        feed = SessionFeed(speed=1)
        controls = SessionControls(store, sid, feed).start()
        cmd = [sys.executable, "-m", "soie", "console", "--store", root, "--port", "0"]
        console = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
        client = None
        try:
            assert console.stdout is not None
            url = console.stdout.readline().strip().removeprefix("console: ")
            base, token = url.split("/?token=")
            ws = base.replace("http://", "ws://") + f"/ws?token={token}"
            client = subprocess.Popen(
                [sys.executable, "-c", CLIENT, ws, str(max(1.0, seconds - 1.0))],
                stdout=subprocess.PIPE,
                text=True,
            )
            rt = loop(feed, seconds)
            got = json.loads(client.communicate(timeout=60)[0])
        finally:
            if client is not None and client.poll() is None:
                client.kill()
            console.terminate()
            console.wait(10)
            controls.close()
            feed.close()
    secs = float(got["seconds"])
    return {
        "loop_late_fraction_with_console": rt["late_fraction"],
        "console_update_hz": got["samples"] / secs,
        "console_samples_hz": got["values"] / secs,
        "console_state_hz": got["state"] / secs,
    }
