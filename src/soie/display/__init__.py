"""The participant's screen: the scene in millimetres, drawn by pyglet in its own process.

- :mod:`soie.display.geometry`: millimetres on the screen, the wrist-angle mapping, time
  counted in frames (:class:`~soie.display.geometry.ScreenGeometry`,
  :class:`~soie.display.geometry.FrameTiming`);
- :mod:`soie.display.scene`: what each phase draws, a pure function of the live state and
  the frame (:func:`~soie.display.scene.build_scene`);
- :mod:`soie.display.window`: the pyglet window (``pyglet>=2``, the ``display`` extra) that
  reads the session's live channel (:mod:`soie.data.live`), flips, counts dropped frames
  and publishes every flip (``python -m soie.display``, ``soie display --check``).

This room sits below :mod:`soie.session`: it reads the session through the live channel
only, never by importing it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from soie._lazy import attach

if TYPE_CHECKING:
    from soie.display.geometry import FrameTiming, ScreenGeometry
    from soie.display.scene import Scene, Shape, build_scene

__all__ = ["FrameTiming", "Scene", "ScreenGeometry", "Shape", "build_scene"]

if not TYPE_CHECKING:  # at run time, the imports above are made on first use
    __getattr__, __dir__ = attach(__name__)

del attach, TYPE_CHECKING
