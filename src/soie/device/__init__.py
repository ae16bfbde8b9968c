"""Device links: the binary packet, a UDP device and its simulated Hi5, fault injection.

:func:`open_device_url` extends :func:`soie.rt.open_device` with ``udp://HOST:PORT``: the
controller side of the UDP link to a real-time rig (:class:`UdpDevice`), or to the
simulated Hi5 of ``soie udp-sim-server`` (:class:`SimHi5Server`). The packet layout and the
fault-handling rules are in ``docs/device.md``.
"""

from __future__ import annotations

from soie._errors import InputError
from soie.device.faults import FaultProxy, FaultRates, LoopbackRig, fault_report, fault_table
from soie.device.packet import (
    PACKET_SIZE,
    Packet,
    PacketError,
    SequenceTracker,
    decode,
    encode,
)
from soie.device.udp import LinkStats, ServerStats, SimHi5Server, UdpDevice, parse_udp_url
from soie.rt import Device

__all__ = [
    "PACKET_SIZE",
    "FaultProxy",
    "FaultRates",
    "LinkStats",
    "LoopbackRig",
    "Packet",
    "PacketError",
    "SequenceTracker",
    "ServerStats",
    "SimHi5Server",
    "UdpDevice",
    "decode",
    "encode",
    "fault_report",
    "fault_table",
    "open_device_url",
    "parse_udp_url",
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
        ``"sim"`` (:func:`soie.rt.open_device`) or ``"udp://HOST:PORT"`` (a
        :class:`UdpDevice`; close it when done).
    seed : int
        Seed of the sensing noise.
    own_bias_deg, own_std_deg : float
        Sensing noise of the target position, deg (bias, std). The std applies to the UDP
        device (the simulated device has its own default, 0.05 deg).
    connect : bool
        For UDP: reset the device and wait for its first sample
        (:meth:`UdpDevice.start_trial`) before returning.
    timeout_s : float
        For UDP: how long to wait for the device, s.

    Returns
    -------
    soie.rt.Device

    Raises
    ------
    InputError
        For any other name, a malformed URL, or a device that does not answer.
    """
    import numpy as np

    from soie.rt import open_device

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
