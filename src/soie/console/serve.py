"""Serving the console: the token, the address, uvicorn; and starting it as a process.

The console binds 127.0.0.1 unless told otherwise. Another host needs ``allow_remote``,
and the console then says on stderr that others on the network can reach it (the token
still guards every request). A random token (``secrets.token_urlsafe``) is made at
each start and printed once, in the one line :func:`serve` writes::

    console: http://HOST:PORT/?token=...
"""

from __future__ import annotations

import ipaddress
import os
import secrets
import socket
import subprocess
import sys
from pathlib import Path
from typing import IO, Any

from soie._errors import InputError
from soie.data.store import SessionStore

__all__ = ["DEFAULT_PORT", "PARENT_ENV", "check_host", "console_url", "serve", "spawn_console"]

#: The console's default port.
DEFAULT_PORT = 8765
#: The environment variable naming the session process a console started with it ends with.
PARENT_ENV = "SOIE_CONSOLE_PARENT"


def check_host(host: str, allow_remote: bool) -> bool:
    """Whether ``host`` is a loopback address; refuse another without ``allow_remote``.

    Parameters
    ----------
    host : str
        The address to bind (``localhost``, an IPv4 or IPv6 address, ``0.0.0.0``).
    allow_remote : bool
        ``--allow-remote`` was given.

    Raises
    ------
    soie.InputError
        A host other than loopback without ``allow_remote``.
    """
    try:
        loop = host == "localhost" or ipaddress.ip_address(host).is_loopback
    except ValueError:
        loop = False
    if not loop and not allow_remote:
        raise InputError(
            f"--host {host} makes the console reachable from other machines: add --allow-remote"
        )
    return loop


def console_url(host: str, port: int, token: str) -> str:
    """The console's address with its token.

    Parameters
    ----------
    host : str
    port : int
    token : str
    """
    shown = f"[{host}]" if ":" in host else host
    return f"http://{shown}:{port}/?token={token}"


def serve(
    store: str | Path,
    *,
    host: str = "127.0.0.1",
    port: int = DEFAULT_PORT,
    allow_remote: bool = False,
    token: str | None = None,
    out: IO[str] | None = None,
    lsl: bool = True,
) -> None:
    """Serve the console of the session store ``store`` until interrupted.

    Parameters
    ----------
    store : path
        The session store folder (it must hold a store).
    host : str
        Address to bind. ``127.0.0.1``.
    port : int
        Port (0: any free one). :data:`DEFAULT_PORT`.
    allow_remote : bool
        Allow a host other than loopback (with a warning on stderr).
    token : str, optional
        The token (a new random one by default).
    out : file, optional
        Where the ``console: URL`` line goes (stdout).
    lsl : bool
        Watch the session's LSL streams.
    """
    import uvicorn

    from soie.console.app import make_app
    from soie.console.watch import SessionWatch

    root = Path(store)
    if not (root / "store.sqlite").is_file():
        raise InputError(f"no session store in {root}: give the --store of a session")
    if not check_host(host, allow_remote):
        sys.stderr.write(
            f"soie console: warning: listening on {host}: anyone on this network can reach "
            "the console (the token still guards it)\n"
        )
    token = token or secrets.token_urlsafe(24)
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, int(port)))
    except OSError as exc:
        sock.close()
        raise InputError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None
    sock.listen(128)  # connections wait from now on, before the server runs
    bound = sock.getsockname()[1]
    watch = SessionWatch(SessionStore(root), lsl=lsl)
    app = make_app(watch, token)
    config = uvicorn.Config(
        app,
        log_level="warning",
        ws="websockets-sansio",
        lifespan="off",
        timeout_graceful_shutdown=1,
    )
    server = uvicorn.Server(config)
    _end_with_parent(server)
    stream = out or sys.stdout
    stream.write(f"console: {console_url(host, bound, token)}\n")
    stream.flush()
    try:
        server.run(sockets=[sock])
    finally:
        watch.close()
        sock.close()


def _end_with_parent(server: Any) -> None:
    """Started by a session (:func:`spawn_console`): stop when that process is gone."""
    import threading
    import time

    parent = os.environ.get(PARENT_ENV, "")
    if not parent.isdigit():
        return

    def watch() -> None:
        while os.getppid() == int(parent):
            time.sleep(0.5)
        server.should_exit = True  # the session was killed: its console goes too

    threading.Thread(target=watch, name="console-parent", daemon=True).start()


def spawn_console(
    store: str | Path, *, port: int = DEFAULT_PORT, host: str = "127.0.0.1", timeout_s: float = 30
) -> tuple[subprocess.Popen[Any], str]:
    """Start ``soie console`` as its own process; wait for its address line.

    Parameters
    ----------
    store : path
        The session store.
    port : int
        Its port (0: any free one).
    host : str
        Its address (loopback).
    timeout_s : float
        Longest wait for its line, s.

    Returns
    -------
    proc : subprocess.Popen
        The console's process (the caller ends it).
    line : str
        Its ``console: URL`` line.

    Raises
    ------
    soie.InputError
        It exited or said nothing in time.

    Notes
    -----
    The console is given this process's id (:data:`PARENT_ENV`): it stops when this
    process is gone, even killed.
    """
    import selectors

    cmd = [sys.executable, "-m", "soie", "console", "--store", str(store)]
    cmd += ["--host", host, "--port", str(int(port))]
    # Its stderr is ours: its warnings reach the experimenter, and no pipe can fill up.
    # It ends with this process, even when this one is killed (PARENT_ENV).
    env = {**os.environ, PARENT_ENV: str(os.getpid())}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, bufsize=1, env=env)
    assert proc.stdout is not None
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    line = ""
    if sel.select(timeout_s):
        line = proc.stdout.readline().strip()
    sel.close()
    if not line.startswith("console: "):
        proc.kill()
        proc.wait(5)
        raise InputError("the console did not start (its message is above)")
    return proc, line
