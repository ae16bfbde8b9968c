"""The participant side of a human-robot session: a simulated participant or a rig."""

from __future__ import annotations

from typing import Any

from soie.session.plan import SessionPlan
from soie.session.record import DeviceParticipant, simulated_participant

__all__ = ["TrialSource"]


class TrialSource:
    """Context manager: the participant side of a plan (opens and closes a device link).

    Parameters
    ----------
    plan : SessionPlan
        The session's plan.
    device : str
        ``"sim"`` or ``"udp://HOST:PORT"``.
    realtime : bool
        Ask for the real-time scheduling policy for the 1 kHz loop (a device only).
    limits : dict, optional
        Safety limits of the device's loop (:class:`soie.control.safety.SafetyLimits` fields).
    period_s : float
        The device loop's control period, s.
    """

    def __init__(
        self,
        plan: SessionPlan,
        device: str,
        realtime: bool,
        limits: dict[str, float] | None = None,
        period_s: float = 0.001,
    ) -> None:
        self.limits = limits
        self.period_s = period_s
        self.plan = plan
        self.device = device
        self.realtime = realtime
        self._link: Any = None

    def __enter__(self) -> Any:
        plan = self.plan
        if plan.device_kind == "sim":
            from soie.sim.population import draw_humans

            human = draw_humans(plan.participant + 1, seed=plan.seed)[plan.participant]
            return simulated_participant(human, plan.settings)
        from soie.device.udp import UdpDevice, parse_udp_url

        host, port = parse_udp_url(self.device)
        self._link = UdpDevice(host, port)
        return DeviceParticipant(
            self._link,
            seed=plan.seed,
            participant=plan.participant,
            robot_std_deg=plan.settings.robot_std_deg,
            realtime=self.realtime,
            limits=self.limits,
            period_s=self.period_s,
        )

    def __exit__(self, *exc: object) -> None:
        if self._link is not None:
            self._link.close()
