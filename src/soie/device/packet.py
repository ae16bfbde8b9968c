"""The binary packet of the UDP device link, and the sequence bookkeeping of a receiver.

One fixed layout serves both directions (little-endian, ``struct`` format
``<4sBBHIIQ9dI``, 100 bytes; the table is in ``docs/device.md``)::

    offset size type     field
    0      4    bytes    magic b"SOIE"
    4      1    uint8    version (1)
    5      1    uint8    kind: 1 STATE (device -> controller), 2 COMMAND (controller -> device)
    6      2    uint16   flags (FLAG_RESET, FLAG_MOTOR_OFF, FLAG_SATURATED)
    8      4    uint32   seq: the sender's sequence number, +1 per packet, from 1
    12     4    uint32   ack: STATE - seq of the command applied; COMMAND - newest state seen
    16     8    uint64   time_ns: STATE - device time since its last reset;
                         COMMAND - the controller's monotonic clock
    24     72   9 x f64  angle_rad, velocity_rad_s, interaction_torque_Nm, motor_torque_Nm,
                         target_rad, target_velocity_rad_s, target_acceleration_rad_s2,
                         partner_angle_rad, partner_velocity_rad_s
    96     4    uint32   crc32 (zlib) of bytes 0..95

``motor_torque_Nm`` is the torque the device applies from this sample on (STATE) or the
torque commanded (COMMAND, the other fields 0). A receiver drops a datagram whose length,
CRC, magic, version or kind is wrong (:class:`PacketError`) and passes sequence numbers
through a :class:`SequenceTracker`, which tells new packets from duplicates and late
(out-of-order) ones and counts the gaps as lost.
"""

from __future__ import annotations

import math
import struct
import zlib
from collections import deque
from dataclasses import dataclass
from typing import Literal

from soie._errors import InputError

__all__ = [
    "FLAG_MOTOR_OFF",
    "FLAG_RESET",
    "FLAG_SATURATED",
    "KIND_COMMAND",
    "KIND_STATE",
    "MAGIC",
    "PACKET_FORMAT",
    "PACKET_SIZE",
    "SEQ_MAX",
    "TIME_NS_MAX",
    "VERSION",
    "Packet",
    "PacketError",
    "SequenceTracker",
    "decode",
    "encode",
]

#: First four bytes of every packet.
MAGIC = b"SOIE"
#: Layout version in byte 4.
VERSION = 1
#: Device -> controller: one sample of the handle.
KIND_STATE = 1
#: Controller -> device: one torque command.
KIND_COMMAND = 2
#: COMMAND: start a new trial (the device puts its handle back to the trial start); STATE:
#: the first samples after that reset.
FLAG_RESET = 0x0001
#: STATE: the device applies 0 Nm, having had no fresh command (its own timeout).
FLAG_MOTOR_OFF = 0x0002
#: STATE: the command was clipped at the motor limit.
FLAG_SATURATED = 0x0004

#: ``struct`` format of the packet without its CRC.
PACKET_FORMAT = "<4sBBHIIQ9d"
_BODY = struct.Struct(PACKET_FORMAT)
_CRC = struct.Struct("<I")
#: Bytes per packet (96 + the 4-byte CRC).
PACKET_SIZE = _BODY.size + _CRC.size
#: Largest ``seq`` and ``ack`` (uint32): senders count ``(seq + 1) & SEQ_MAX``.
SEQ_MAX = 0xFFFFFFFF
#: Largest ``time_ns`` (uint64): a sender's clock is sent as ``clock & TIME_NS_MAX``.
TIME_NS_MAX = 0xFFFFFFFFFFFFFFFF


class PacketError(ValueError):
    """A datagram that is not a valid packet (length, CRC, magic, version or kind)."""


@dataclass(frozen=True, slots=True)
class Packet:
    """One packet of the link (SI units).

    Attributes
    ----------
    kind : int
        :data:`~soie.device.packet.KIND_STATE` or :data:`~soie.device.packet.KIND_COMMAND`.
    seq : int
        Sender's sequence number, 0 .. 2**32 - 1.
    ack : int
        STATE: the seq of the command in force; COMMAND: the newest state seq received.
    time_ns : int
        STATE: device time since its last reset, ns; COMMAND: the sender's clock, ns.
    flags : int
        Bit set of ``FLAG_*``.
    angle_rad, velocity_rad_s : float
        Handle angle (rad) and velocity (rad/s).
    interaction_torque_Nm : float
        Measured interaction torque, Nm.
    motor_torque_Nm : float
        Torque applied from this sample on (STATE) or commanded (COMMAND), Nm.
    target_rad, target_velocity_rad_s, target_acceleration_rad_s2 : float
        The target shown in the trial: rad, rad/s, rad/s^2.
    partner_angle_rad, partner_velocity_rad_s : float
        The partner's handle (the human's, or a simulated partner), rad and rad/s.
    """

    kind: int
    seq: int
    ack: int = 0
    time_ns: int = 0
    flags: int = 0
    angle_rad: float = 0.0
    velocity_rad_s: float = 0.0
    interaction_torque_Nm: float = 0.0
    motor_torque_Nm: float = 0.0
    target_rad: float = 0.0
    target_velocity_rad_s: float = 0.0
    target_acceleration_rad_s2: float = 0.0
    partner_angle_rad: float = 0.0
    partner_velocity_rad_s: float = 0.0

    @property
    def values(self) -> tuple[float, ...]:
        """The nine float fields in packet order."""
        return (
            self.angle_rad,
            self.velocity_rad_s,
            self.interaction_torque_Nm,
            self.motor_torque_Nm,
            self.target_rad,
            self.target_velocity_rad_s,
            self.target_acceleration_rad_s2,
            self.partner_angle_rad,
            self.partner_velocity_rad_s,
        )

    @property
    def finite(self) -> bool:
        """True when every float field is finite."""
        return all(math.isfinite(v) for v in self.values)


def encode(packet: Packet) -> bytes:
    """The 100 bytes of ``packet``.

    Parameters
    ----------
    packet : Packet

    Returns
    -------
    bytes
        ``PACKET_SIZE`` bytes, CRC last.

    Raises
    ------
    InputError
        For a kind other than STATE or COMMAND, or an integer field out of its range.
    """
    if packet.kind not in (KIND_STATE, KIND_COMMAND):
        raise InputError(f"packet kind must be {KIND_STATE} or {KIND_COMMAND}, got {packet.kind}")
    for name, top in (
        ("seq", SEQ_MAX),
        ("ack", SEQ_MAX),
        ("time_ns", TIME_NS_MAX),
        ("flags", 0xFFFF),
    ):
        v = getattr(packet, name)
        if not 0 <= v <= top:
            raise InputError(f"packet {name} must be in [0, {top}], got {v}")
    body = _BODY.pack(
        MAGIC,
        VERSION,
        packet.kind,
        packet.flags,
        packet.seq,
        packet.ack,
        packet.time_ns,
        *packet.values,
    )
    return body + _CRC.pack(zlib.crc32(body))


def decode(data: bytes) -> Packet:
    """The packet in a datagram.

    Parameters
    ----------
    data : bytes
        One datagram.

    Returns
    -------
    Packet

    Raises
    ------
    PacketError
        When the length, CRC, magic, version or kind is wrong; the message says which.
    """
    if len(data) != PACKET_SIZE:
        raise PacketError(f"length {len(data)} bytes, expected {PACKET_SIZE}")
    body = data[: _BODY.size]
    (crc,) = _CRC.unpack_from(data, _BODY.size)
    if zlib.crc32(body) != crc:
        raise PacketError("CRC32 mismatch")
    magic, version, kind, flags, seq, ack, time_ns, *vals = _BODY.unpack(body)
    if magic != MAGIC:
        raise PacketError(f"magic {magic!r}, expected {MAGIC!r}")
    if version != VERSION:
        raise PacketError(f"version {version}, expected {VERSION}")
    if kind not in (KIND_STATE, KIND_COMMAND):
        raise PacketError(f"unknown kind {kind}")
    return Packet(kind, seq, ack, time_ns, flags, *vals)


class SequenceTracker:
    """Classify received sequence numbers: new, duplicate or late; count the lost ones.

    A packet is **new** when its seq is above every seq seen; the seqs skipped on the way
    are counted as **lost**. A seq already seen is a **duplicate**. A seq below the newest,
    not seen before, is **late** (it arrived out of order); it is not lost after all, so it
    is taken off ``lost``. Only new packets are used: a late sample is older than one
    already used. A seq more than ``window`` below the newest is taken as the sender
    having restarted: the tracker starts over from it (``resyncs``).

    Parameters
    ----------
    window : int
        How many recent seqs are remembered for the duplicate check (>= 1).
    """

    __slots__ = ("_order", "_seen", "duplicates", "late", "lost", "newest", "resyncs", "window")

    def __init__(self, window: int = 4096) -> None:
        if isinstance(window, bool) or not isinstance(window, int) or window < 1:
            raise InputError(f"window must be an integer >= 1, got {window!r}")
        self.window = window
        self._seen: set[int] = set()
        self._order: deque[int] = deque()
        self.newest: int | None = None
        self.lost = 0
        self.late = 0
        self.duplicates = 0
        self.resyncs = 0

    def reset(self) -> None:
        """Forget every seq and zero the counters."""
        self._seen.clear()
        self._order.clear()
        self.newest = None
        self.lost = self.late = self.duplicates = self.resyncs = 0

    def _remember(self, seq: int) -> None:
        self._seen.add(seq)
        self._order.append(seq)
        if len(self._order) > self.window:
            self._seen.discard(self._order.popleft())

    def observe(self, seq: int) -> Literal["new", "duplicate", "late"]:
        """Classify one received seq and update the counters.

        Parameters
        ----------
        seq : int
            The packet's sequence number.

        Returns
        -------
        {"new", "duplicate", "late"}
        """
        newest = self.newest
        if newest is None:
            self.newest = seq
            self._remember(seq)
            return "new"
        if seq in self._seen:
            self.duplicates += 1
            return "duplicate"
        if seq > newest:
            self.lost += seq - newest - 1
            self.newest = seq
            self._remember(seq)
            return "new"
        if newest - seq > self.window:
            self.resyncs += 1
            self._seen.clear()
            self._order.clear()
            self.newest = seq
            self._remember(seq)
            return "new"
        self.late += 1
        self.lost -= 1
        self._remember(seq)
        return "late"
