"""A private X server (Xvfb) for the tests that open a real pyglet window.

They skip, with the reason, when Xvfb, pyglet or a GL driver is missing; with
``SOIE_REQUIRE_DISPLAY=1`` (set by ``.ci/run``, which installs xvfb and Mesa) they fail
instead.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from collections.abc import Iterator

import pytest


def skip_or_fail(reason: str) -> None:
    """Skip the test, or fail it where the display is required (CI)."""
    if os.environ.get("SOIE_REQUIRE_DISPLAY"):
        pytest.fail(f"{reason} (SOIE_REQUIRE_DISPLAY is set)")
    pytest.skip(f"{reason} (CI installs xvfb and Mesa and sets SOIE_REQUIRE_DISPLAY)")


@pytest.fixture(scope="session")
def xvfb() -> Iterator[str]:
    """A fresh Xvfb server's DISPLAY, set in os.environ for this process and its children."""
    if shutil.which("Xvfb") is None:
        skip_or_fail("no Xvfb on this machine")
    try:
        import pyglet  # noqa: F401
    except ImportError:
        skip_or_fail("pyglet is not installed (the display extra)")
    r, w = os.pipe()
    proc = subprocess.Popen(
        ["Xvfb", "-displayfd", str(w), "-screen", "0", "1280x1024x24", "-nolisten", "tcp"],
        pass_fds=(w,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(w)
    number = b""
    deadline = time.monotonic() + 10.0
    os.set_blocking(r, False)
    while time.monotonic() < deadline and not number.endswith(b"\n"):
        try:
            number += os.read(r, 16)
        except BlockingIOError:
            time.sleep(0.02)
        if proc.poll() is not None:
            break
    os.close(r)
    if not number.strip():
        proc.kill()
        skip_or_fail("Xvfb did not start")
    old = os.environ.get("DISPLAY")
    display = f":{number.decode().strip()}"
    os.environ["DISPLAY"] = display
    try:
        yield display
    finally:
        if old is None:
            os.environ.pop("DISPLAY", None)
        else:
            os.environ["DISPLAY"] = old
        proc.terminate()
        proc.wait(5.0)


@pytest.fixture(scope="session")
def no_display():
    """:func:`skip_or_fail`, for tests that find no usable window."""
    return skip_or_fail


def _press_escape() -> None:
    """A real Esc key press and release on the X server (XTest), pointer at the middle."""
    import ctypes
    import ctypes.util

    x11 = ctypes.CDLL(ctypes.util.find_library("X11") or "libX11.so.6")
    xt = ctypes.CDLL(ctypes.util.find_library("Xtst") or "libXtst.so.6")
    x11.XOpenDisplay.restype = ctypes.c_void_p
    x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
    x11.XKeysymToKeycode.argtypes = [ctypes.c_void_p, ctypes.c_ulong]
    x11.XFlush.argtypes = [ctypes.c_void_p]
    x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
    xt.XTestFakeMotionEvent.argtypes = [ctypes.c_void_p] + [ctypes.c_int] * 3 + [ctypes.c_ulong]
    xt.XTestFakeKeyEvent.argtypes = [ctypes.c_void_p, ctypes.c_uint, ctypes.c_int, ctypes.c_ulong]
    d = x11.XOpenDisplay(None)
    assert d, "no X display"
    key = x11.XKeysymToKeycode(d, 0xFF1B)  # XK_Escape
    xt.XTestFakeMotionEvent(d, 0, 640, 512, 0)  # focus follows the pointer (no window manager)
    xt.XTestFakeKeyEvent(d, key, 1, 0)
    xt.XTestFakeKeyEvent(d, key, 0, 0)
    x11.XFlush(d)
    x11.XCloseDisplay(d)


@pytest.fixture(scope="session")
def press_escape(xvfb: str):
    """A function that presses Esc on the Xvfb server (skips without libXtst)."""
    import ctypes.util

    if ctypes.util.find_library("Xtst") is None:
        skip_or_fail("no libXtst to send a key to the window")
    return _press_escape
