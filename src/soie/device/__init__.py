"""Devices: the wall-clock loop, the binary packet, the UDP link, its simulated Hi5, faults.

Modules, in the order data moves: :mod:`soie.device.loop` runs the controller at 1 kHz
against a :class:`~soie.device.loop.Device` (``soie rt``); :mod:`soie.device.udp` is the
controller side of a UDP link to a real-time rig (:class:`~soie.device.udp.UdpDevice`),
speaking the packet of :mod:`soie.device.packet` through :mod:`soie.device.transport`;
:mod:`soie.device.sim_server` serves a simulated Hi5 over that link
(:class:`~soie.device.sim_server.SimHi5Server`, ``soie udp-sim-server``);
:mod:`soie.device.faults` is a proxy that injects faults into it. :func:`open_device_url`
extends :func:`soie.device.loop.open_device` with ``udp://HOST:PORT``. The packet layout
and the fault-handling rules are in ``docs/device.md``; recorded sessions on a device are
:mod:`soie.session`. The names in ``__all__`` are importable from ``soie.device`` itself.
"""

from __future__ import annotations

from soie._errors import InputError
from soie.device.faults import FaultProxy, FaultRates
from soie.device.loop import DEVICES, Device, RTResult, open_device, run_loop, run_rt
from soie.device.packet import (
    PACKET_SIZE,
    Packet,
    PacketError,
    SequenceTracker,
    decode,
    encode,
)
from soie.device.sim_server import ServerStats, SimHi5Server
from soie.device.udp import LinkStats, UdpDevice, parse_udp_url

__all__ = [
    "DEVICES",
    "PACKET_SIZE",
    "Device",
    "FaultProxy",
    "FaultRates",
    "LinkStats",
    "Packet",
    "PacketError",
    "RTResult",
    "SequenceTracker",
    "ServerStats",
    "SimHi5Server",
    "UdpDevice",
    "decode",
    "encode",
    "open_device",
    "open_device_url",
    "parse_udp_url",
    "run_loop",
    "run_rt",
]


def open_device_url(
    url: str,
    *,
    seed: int = 0,
    own_bias_deg: float = 0.0,
    own_std_deg: float = 0.05,
    connect: bool = True,
    timeout_s: float = 1.0,
) -> Device:
    """The device named by ``url``: ``sim`` or ``udp://HOST:PORT``.

    Parameters
    ----------
    url : str
        ``"sim"`` (:func:`soie.device.loop.open_device`) or ``"udp://HOST:PORT"`` (a
        :class:`~soie.device.udp.UdpDevice`; close it when done).
    seed : int
        Seed of the sensing noise.
    own_bias_deg, own_std_deg : float
        Sensing noise of the target position, deg (bias, std). The std applies to the UDP
        device (the simulated device has its own default, 0.05 deg).
    connect : bool
        For UDP: reset the device and wait for its first sample
        (:meth:`soie.device.udp.UdpDevice.start_trial`) before returning.
    timeout_s : float
        For UDP: how long to wait for the device, s.

    Returns
    -------
    soie.device.loop.Device

    Raises
    ------
    InputError
        For any other name, a malformed URL, or a device that does not answer.
    """
    import numpy as np

    text = str(url)
    if text == "sim":
        return open_device("sim", seed=seed, own_bias_deg=own_bias_deg)
    if text.startswith("udp://"):
        host, port = parse_udp_url(text)
        dev = UdpDevice(
            host,
            port,
            own_bias_deg=own_bias_deg,
            own_std_deg=own_std_deg,
            rng=np.random.default_rng(seed),
            timeout_s=timeout_s,
        )
        if connect:
            try:
                dev.start_trial()
            except BaseException:
                dev.close()
                raise
        return dev
    raise InputError(f"unknown device {text!r}: use sim or udp://HOST:PORT")
