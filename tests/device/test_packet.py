"""The binary packet: layout, round trip, corruption detection and sequence bookkeeping."""

from __future__ import annotations

import math
import struct
import zlib

import numpy as np
import pytest

from soie._errors import InputError
from soie.device.packet import (
    FLAG_RESET,
    KIND_COMMAND,
    KIND_STATE,
    MAGIC,
    PACKET_FORMAT,
    PACKET_SIZE,
    Packet,
    PacketError,
    SequenceTracker,
    decode,
    encode,
)


def _state(seq: int = 7) -> Packet:
    return Packet(
        KIND_STATE,
        seq,
        ack=6,
        time_ns=123_456_789,
        flags=FLAG_RESET,
        angle_rad=0.1,
        velocity_rad_s=-0.2,
        interaction_torque_Nm=0.3,
        motor_torque_Nm=-1.5,
        target_rad=0.11,
        target_velocity_rad_s=0.5,
        target_acceleration_rad_s2=-3.0,
        partner_angle_rad=0.12,
        partner_velocity_rad_s=0.4,
    )


def test_layout_is_fixed_little_endian_100_bytes() -> None:
    assert PACKET_FORMAT == "<4sBBHIIQ9d"
    assert PACKET_SIZE == struct.calcsize(PACKET_FORMAT) + 4 == 100
    data = encode(_state())
    assert len(data) == PACKET_SIZE
    assert data[:4] == MAGIC
    assert data[4] == 1  # version
    assert data[5] == KIND_STATE
    # seq at offset 8, little-endian uint32; the first double (angle) at offset 24.
    assert struct.unpack_from("<I", data, 8)[0] == 7
    assert struct.unpack_from("<d", data, 24)[0] == 0.1
    assert struct.unpack_from("<I", data, 96)[0] == zlib.crc32(data[:96])


def test_round_trip_is_exact() -> None:
    p = _state()
    assert decode(encode(p)) == p
    c = Packet(KIND_COMMAND, 2**32 - 1, time_ns=2**64 - 1, motor_torque_Nm=15.38)
    assert decode(encode(c)) == c


def test_nan_survives_the_round_trip() -> None:
    # A NaN in a valid packet is data for the receiver to judge (the watchdog trips on it).
    p = decode(encode(Packet(KIND_STATE, 1, angle_rad=math.nan)))
    assert math.isnan(p.angle_rad) and not p.finite


def test_crc_rejects_every_single_byte_corruption() -> None:
    data = encode(_state())
    rng = np.random.default_rng(0)
    # CRC32 detects every burst error of up to 32 bits, so every one-byte change must fail.
    for pos in range(PACKET_SIZE):
        b = bytearray(data)
        b[pos] ^= int(rng.integers(1, 256))
        with pytest.raises(PacketError):
            decode(bytes(b))


def _recrc(body: bytes) -> bytes:
    return body + struct.pack("<I", zlib.crc32(body))


@pytest.mark.parametrize(
    ("field", "offset", "value", "match"),
    [
        ("magic", 0, b"XOIE", "magic"),
        ("version", 4, b"\x02", "version"),
        ("kind", 5, b"\x09", "kind"),
    ],
)
def test_wrong_header_with_a_valid_crc_is_rejected(
    field: str, offset: int, value: bytes, match: str
) -> None:
    body = bytearray(encode(_state())[:96])
    body[offset : offset + len(value)] = value
    with pytest.raises(PacketError, match=match):
        decode(_recrc(bytes(body)))


@pytest.mark.parametrize("n", [0, 1, 99, 101, 200])
def test_wrong_length_is_rejected(n: int) -> None:
    data = (encode(_state()) * 3)[:n]
    with pytest.raises(PacketError, match="length"):
        decode(data)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"kind": 3}, "kind"),
        ({"seq": -1}, "seq"),
        ({"seq": 2**32}, "seq"),
        ({"ack": 2**32}, "ack"),
        ({"time_ns": -5}, "time_ns"),
        ({"flags": 2**16}, "flags"),
    ],
)
def test_encode_rejects_out_of_range_fields(kw: dict[str, int], match: str) -> None:
    base = {"kind": KIND_STATE, "seq": 1}
    base.update(kw)
    with pytest.raises(InputError, match=match):
        encode(Packet(**base))


def test_tracker_sorts_new_duplicate_late_and_counts_lost() -> None:
    t = SequenceTracker()
    verdicts = [t.observe(s) for s in (1, 2, 2, 5, 3, 6, 3)]
    assert verdicts == ["new", "new", "duplicate", "new", "late", "new", "duplicate"]
    # 5 after 2 skips 3 and 4 (lost 2); 3 arrives late (lost 1: only 4 never came).
    assert (t.lost, t.late, t.duplicates, t.newest) == (1, 1, 2, 6)


def test_tracker_window_and_restart() -> None:
    t = SequenceTracker(window=8)
    for s in range(1, 101):
        assert t.observe(s) == "new"
    assert t.observe(95) == "duplicate"  # inside the window
    # Far below the newest: the sender restarted; the tracker follows it.
    assert t.observe(1) == "new" and t.resyncs == 1 and t.newest == 1
    t.reset()
    assert (t.newest, t.lost, t.late, t.duplicates, t.resyncs) == (None, 0, 0, 0, 0)
    with pytest.raises(InputError, match="window"):
        SequenceTracker(window=0)
