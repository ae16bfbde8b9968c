"""The console's web application: its page, ``/api/state``, ``/ws`` and ``/api/control``.

A Starlette application over a :class:`soie.console.watch.SessionWatch`:

``GET /``
    The page: ``index.html`` with its script and style inlined (all three ship in
    ``soie/console/static``; nothing is loaded from elsewhere).
``GET /api/state``
    The session view (:meth:`soie.console.watch.SessionWatch.state`) as JSON.
``GET /ws``
    A websocket pushing ``{"type": "samples", ...}`` every :data:`SAMPLES_S` (the new trace
    samples) and ``{"type": "state", ...}`` every :data:`STATE_S`. The client may send
    ``{"type": "control", "action": ..., "note": ...}`` (answered with
    ``{"type": "control", "ok": ..., "message": ...}``) or ``{"type": "ping"}``; anything
    else gets ``{"type": "error", "message": ...}`` back and is logged.
``POST /api/control``
    ``{"action": "pause"|"resume"|"abort"|"invalidate", "note": str}``: sent to the session
    runner over the store's control channel (:class:`soie.data.control.ControlChannel`),
    which answers. 200 when done; 400 for a malformed control; 409 when no session runs
    or the control is not valid in the session's state (nothing is sent then); 504 when
    the runner did not answer in :data:`REPLY_S`.

Security: every request and websocket must carry the token (``?token=`` or the
``X-Soie-Token`` header), else 403 and nothing is done; any path but these gets 404.
"""

from __future__ import annotations

import asyncio
import hmac
import json
import logging
import math
from importlib import resources
from typing import Any

from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import HTMLResponse, JSONResponse, PlainTextResponse, Response
from starlette.routing import Route, WebSocketRoute
from starlette.websockets import WebSocket, WebSocketDisconnect

from soie._errors import InputError
from soie.console.watch import SessionWatch
from soie.data.control import VALID_IN, ControlChannel, console_id, parse_control

__all__ = ["REPLY_S", "SAMPLES_S", "STATE_S", "make_app", "page"]

#: Period of the ``samples`` messages, s (25 Hz).
SAMPLES_S = 0.04
#: Period of the ``state`` messages, s.
STATE_S = 0.25
#: Longest wait for the runner's answer to a control, s.
REPLY_S = 5.0
log = logging.getLogger("soie.console")


def page() -> str:
    """The console's page with its script and style inlined."""
    static = resources.files("soie.console").joinpath("static")
    html = static.joinpath("index.html").read_text()
    css = static.joinpath("console.css").read_text()
    js = static.joinpath("console.js").read_text()
    return html.replace("/*STYLE*/", css).replace("/*SCRIPT*/", js)


def _authorised(token: str, given: str | None) -> bool:
    return given is not None and hmac.compare_digest(given.encode(), token.encode())


def make_app(watch: SessionWatch, token: str) -> Starlette:
    """The console's application (module docstring).

    Parameters
    ----------
    watch : SessionWatch
        What it shows.
    token : str
        The secret every request must carry.

    Returns
    -------
    starlette.applications.Starlette
    """
    cid = console_id(token)
    html = page()

    def allowed(conn: Request | WebSocket) -> bool:
        return _authorised(
            token, conn.query_params.get("token") or conn.headers.get("x-soie-token")
        )

    async def control(obj: Any) -> tuple[int, dict[str, Any]]:
        try:
            msg = parse_control(obj, console=cid)
        except InputError as exc:
            return 400, {"ok": False, "message": str(exc)}
        live = watch.store.liveness()
        if live is None or not live["alive"]:
            return 409, {"ok": False, "message": "no session is running in this store"}
        state = watch.state()["state"]
        if state not in VALID_IN[msg.action]:
            why = f"cannot {msg.action} a session that is {state}"
            return 409, {"ok": False, "message": why, "state": state}
        channel = ControlChannel(watch.store.root, live["session_id"])
        name = channel.send(msg)
        reply = await asyncio.to_thread(channel.wait_reply, name, REPLY_S)
        if reply is None:
            if channel.withdraw(name):
                return 504, {"ok": False, "message": "the session did not answer"}
            reply = await asyncio.to_thread(channel.wait_reply, name, REPLY_S)
            if reply is None:
                return 504, {"ok": False, "message": "the session did not answer"}
        return (200 if reply.get("ok") else 409), reply

    async def index(request: Request) -> Response:
        if not allowed(request):
            return PlainTextResponse("forbidden: give the console's token", 403)
        return HTMLResponse(html, headers={"Cache-Control": "no-store"})

    async def api_state(request: Request) -> Response:
        if not allowed(request):
            return PlainTextResponse("forbidden: give the console's token", 403)
        return JSONResponse(watch.state())

    async def api_control(request: Request) -> Response:
        if not allowed(request):
            return PlainTextResponse("forbidden: give the console's token", 403)
        try:
            obj = json.loads(await request.body())
        except (ValueError, RecursionError):  # RecursionError: nested beyond the parser
            log.warning("a control that is not JSON")
            return JSONResponse({"ok": False, "message": "the body is not JSON"}, 400)
        code, body = await control(obj)
        return JSONResponse(body, code)

    async def ws(websocket: WebSocket) -> None:
        if not allowed(websocket):
            await websocket.close(code=1008)  # policy violation: the handshake gets a 403
            return
        await websocket.accept()
        stop = asyncio.Event()

        async def push() -> None:
            last = emg_last = -math.inf
            tick = 0
            clock = asyncio.get_running_loop().time
            due = clock()
            while not stop.is_set():
                msg = watch.samples_since(last, emg_last)
                last = msg["last"] if msg["last"] is not None else last
                emg_last = msg.get("emg_last") or emg_last
                await websocket.send_json(msg)
                if tick % round(STATE_S / SAMPLES_S) == 0:
                    await websocket.send_json({"type": "state"} | watch.state())
                tick += 1
                due = max(due + SAMPLES_S, clock() - SAMPLES_S)  # on deadlines, no drift
                await asyncio.sleep(max(0.0, due - clock()))

        async def listen() -> None:
            while True:
                frame = await websocket.receive()
                if frame["type"] == "websocket.disconnect":
                    raise WebSocketDisconnect(int(frame.get("code", 1000)))
                text = frame.get("text")
                try:
                    if text is None:
                        raise ValueError("a message is a text frame of JSON, not binary")
                    try:
                        obj = json.loads(text)
                    except RecursionError:
                        raise ValueError("the message is nested too deeply") from None
                    if not isinstance(obj, dict) or obj.get("type") not in ("control", "ping"):
                        raise ValueError('a message is {"type": "control"|"ping", ...}')
                except ValueError as exc:
                    log.warning("malformed console message %.80r: %s", text, exc)
                    await websocket.send_json({"type": "error", "message": str(exc)})
                    continue
                if obj["type"] == "ping":
                    await websocket.send_json({"type": "pong"})
                    continue
                code, body = await control({k: v for k, v in obj.items() if k != "type"})
                if code == 400:
                    log.warning("malformed console control: %s", body["message"])
                    await websocket.send_json({"type": "error", "message": body["message"]})
                else:
                    await websocket.send_json({"type": "control", "status": code} | body)

        pusher = asyncio.create_task(push())
        try:
            await listen()
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            stop.set()
            pusher.cancel()

    async def not_found(request: Request, exc: Exception) -> Response:
        if not allowed(request):
            return PlainTextResponse("forbidden: give the console's token", 403)
        return PlainTextResponse("not found", 404)

    async def not_allowed(request: Request, exc: Exception) -> Response:
        if not allowed(request):
            return PlainTextResponse("forbidden: give the console's token", 403)
        return PlainTextResponse("method not allowed", 405)

    routes = [
        Route("/", index, methods=["GET"]),
        Route("/api/state", api_state, methods=["GET"]),
        Route("/api/control", api_control, methods=["POST"]),
        WebSocketRoute("/ws", ws),
    ]
    return Starlette(routes=routes, exception_handlers={404: not_found, 405: not_allowed})
