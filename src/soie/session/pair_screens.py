"""Both participants' screens of a human-human session: one live channel and window each.

``soie session run --protocol human-human --display --screen A B`` opens one participant's
screen (:mod:`soie.display`) per partner, each on its own live channel
(:class:`soie.session.feed.SessionFeed`): partner 0's on screen A, partner 1's on screen B.
Each screen shows its participant's own cursor (their handle) and the target in their own
visual condition: the sharp disk, or in a noisy condition the cloud of dots, drawn from the
trial's stream ``SeedSequence(seed, spawn_key=(participant, 12, trial))`` (the
participant's 0-based number). Between trials each shows the rest; after each trial its
participant's score. The flips of both screens are recorded with the trial, each with its
``screen`` (1 or 2).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from soie.data.live import VISUALS
from soie.sim.visual import DotCloud

__all__ = ["DOT_STREAM_PAIR", "PairScreens"]

#: Spawn-key stream of a human-human trial's dots.
DOT_STREAM_PAIR = 12
_POLL_S = 0.02


class PairScreens:
    """The two participants' screens of a pair's session.

    Parameters
    ----------
    screens : (int, int)
        Partner 0's and partner 1's screen.
    numbers : (int, int)
        Their 0-based participant numbers (the dots' streams).
    seed : int
        The session's seed.
    speed : float
        Pacing, session time per wall-clock time (dimensionless): X > 0 runs X times faster
        than real time, 0 as fast as possible.
    windowed : bool
        Windows, not full screen.
    photodiode : bool
        Draw the photodiode patch.
    geometry : dict, optional
        :class:`soie.display.geometry.ScreenGeometry` keywords, for both.
    """

    def __init__(
        self,
        screens: Sequence[int],
        numbers: Sequence[int],
        *,
        seed: int,
        speed: float = 1.0,
        windowed: bool = False,
        photodiode: bool = False,
        geometry: dict[str, Any] | None = None,
    ) -> None:
        from soie.session.feed import SessionFeed

        self.numbers = tuple(int(n) for n in numbers)
        self.seed = int(seed)
        self.speed = float(speed)
        self.feeds: list[Any] = []
        try:
            for screen in screens:
                opts = {
                    "screen": int(screen),
                    "windowed": bool(windowed),
                    "photodiode": bool(photodiode),
                    "geometry": dict(geometry or {}),
                }
                self.feeds.append(SessionFeed(speed=speed, display=opts))
        except BaseException:
            self.close()
            raise

    def _all(self, **fields: Any) -> None:
        for f in self.feeds:
            f.publish(**fields)

    def _wait(self, seconds: float, step: Any) -> None:
        """Publish ``step(i, t)`` to screen i until ``seconds`` of session time passed."""
        if self.speed <= 0 or seconds <= 0:
            for i, f in enumerate(self.feeds):
                f.publish(**step(i, max(seconds, 0.0)))
            return
        start = time.perf_counter()
        end = start + seconds / self.speed
        while True:
            now = time.perf_counter()
            t = min((now - start) * self.speed, seconds)
            for i, f in enumerate(self.feeds):
                f.publish(**step(i, t))
                f.poll()
            if now >= end:
                return
            time.sleep(min(_POLL_S, end - now))

    def rest(self, seconds: float) -> None:
        """The rest before a trial.

        Parameters
        ----------
        seconds : float
            Its length, s of session time.
        """
        self._wait(seconds, lambda i, t: {"phase": "rest", "countdown_s": seconds - t})

    def start_trial(self, row: dict[str, Any], duration_s: float) -> None:
        """Each participant's visual condition and dots of the trial, before its first sample.

        Parameters
        ----------
        row : dict
            The planned trial (``index``, ``condition_1``, ``condition_2``).
        duration_s : float
            Its length, s.
        """
        index = int(row["index"])
        for i, f in enumerate(self.feeds):
            noisy = str(row[f"condition_{i + 1}"])[0] == "N"
            key = (self.seed, self.numbers[i], DOT_STREAM_PAIR, index)
            if noisy:
                g = np.random.default_rng(np.random.SeedSequence(key[0], spawn_key=key[1:]))
                dots = DotCloud().draw(g, duration_s=duration_s)
                f.writer.publish_dots(
                    index,
                    dots.angle_deg[0],
                    dots.velocity_deg_s[0],
                    dots.vertical_mm[0],
                    dots.duration_s,
                )
            f.publish(
                trial=index,
                visual=VISUALS.index("noisy" if noisy else "sharp"),
                solo=0,
                trial_duration_s=float(duration_s),
                dot_seed=key[0],
                dot_key0=key[1],
                dot_key1=key[2],
                dot_key2=key[3],
            )

    def replay(self, samples: pd.DataFrame, duration_s: float) -> None:
        """Show a simulated trial's samples in time (each screen its own handle).

        Parameters
        ----------
        samples : pandas.DataFrame
            The trial's 100 Hz samples (``time_s``, ``target_deg``, ``angle_deg_i``,
            ``interaction_torque_Nm_i``).
        duration_s : float
            Its length, s.
        """
        import bisect

        t = samples["time_s"].to_numpy(float)
        tgt = samples["target_deg"].to_numpy(float)
        own = [samples[f"angle_deg_{i}"].to_numpy(float) for i in (1, 2)]
        tau = [samples[f"interaction_torque_Nm_{i}"].to_numpy(float) for i in (1, 2)]

        def step(i: int, now: float) -> dict[str, Any]:
            k = max(0, bisect.bisect_right(t, now) - 1)
            return {
                "phase": "trial",
                "trial_time_s": float(t[k]),
                "target_deg": float(tgt[k]),
                "human_deg": float(own[i][k]),
                "robot_deg": float(own[1 - i][k]),
                "torque_Nm": float(tau[i][k]),
            }

        self._wait(duration_s, step)

    def live(self, t_s: float, sensors: Any) -> None:
        """Publish one cycle of a trial on a device (each screen its own handle).

        Parameters
        ----------
        t_s : float
            Time from the trial's start, s.
        sensors : (Sensors, Sensors)
            Both handles' readings this cycle.
        """
        deg = 180.0 / math.pi
        for i, f in enumerate(self.feeds):
            s, o = sensors[i], sensors[1 - i]
            f.publish(
                phase="trial",
                trial_time_s=float(t_s),
                target_deg=float(s.target_rad) * deg,
                human_deg=float(s.angle_rad) * deg,
                robot_deg=float(o.angle_rad) * deg,
                torque_Nm=float(s.interaction_torque_Nm),
            )

    def score(self, errors_deg: Sequence[float], seconds: float) -> None:
        """Each participant's score after a trial.

        Parameters
        ----------
        errors_deg : (float, float)
            Partner 0's and partner 1's RMS tracking error, deg.
        seconds : float
            How long it is shown, s of session time.
        """
        self._wait(seconds, lambda i, t: {"phase": "score", "score_deg": float(errors_deg[i])})

    def frames(self, index: int) -> pd.DataFrame | None:
        """Both screens' flips since the last call, with their ``screen`` (1, 2).

        Parameters
        ----------
        index : int
            The trial they are stored with.

        Returns
        -------
        pandas.DataFrame or None
            :func:`soie.data.frames.frames_frame` of both screens' flips, stacked.
        """
        parts = []
        for i, f in enumerate(self.feeds):
            fr = f.frames_since(index)
            if fr is not None:
                parts.append(fr.assign(screen=i + 1))
        return pd.concat(parts, ignore_index=True) if parts else None

    def lost(self) -> bool:
        """Whether either screen went away."""
        return any(not f.display_alive() for f in self.feeds)

    def close(self) -> None:
        """Close both screens."""
        for f in self.feeds:
            f.close()
        self.feeds = []
