"""The UDP datagram format between the daemon and a flight-stack shim (pure).

See docs/flight-stack.md.

Every datagram is little-endian: a 20-byte header (magic ``b"UAFS"``, version u8, type u8,
reserved u16 = 0, sequence u32, sender time i64 in µs) and a fixed body per type, all
``float64``. Format version 1 ends there (unauthenticated); version 2 appends a 16-byte
authenticator, HMAC-SHA256 with the shared key over everything before it, truncated
(:func:`uavarm.host.flightstack.guard.mac`). A datagram with another length, magic, version,
type or authenticator is dropped and counted.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from uavarm.host.cycle import AttitudeSetpoint, CorrectionFlags, UavStateEstimate
from uavarm.host.flightstack.guard import MAC_BYTES, mac, verify
from uavarm.host.flightstack.types import CorrectionOutput

MAGIC = b"UAFS"
VERSION = 1  # unauthenticated
VERSION_AUTH = 2  # with an HMAC-SHA256 authenticator (MAC_BYTES) at the end

TYPE_ATTITUDE_SETPOINT = 1  # flight stack -> daemon
TYPE_UAV_STATE = 2  # flight stack -> daemon
TYPE_CORRECTION = 3  # daemon -> flight stack

HEADER = struct.Struct("<4sBBHIq")
SETPOINT_BODY = struct.Struct("<4d")  # roll, pitch, yaw [rad], thrust [N]
# pos_w_m xyz, vel_w_mps xyz, roll, pitch, yaw, ref_pos_w_m xyz, ref_yaw_rad, ref_vel_w_mps xyz
STATE_BODY = struct.Struct("<16d")
# flags, setpoint seq, corrected roll/pitch/yaw/thrust, correction roll/pitch/yaw,
# offset_w_m xyz, mass_kg
CORRECTION_BODY = struct.Struct("<II4d3d3dd")

SIZES = {
    TYPE_ATTITUDE_SETPOINT: HEADER.size + SETPOINT_BODY.size,
    TYPE_UAV_STATE: HEADER.size + STATE_BODY.size,
    TYPE_CORRECTION: HEADER.size + CORRECTION_BODY.size,
}


@dataclass(frozen=True)
class Rejected:
    """A datagram that was dropped, and why (a counter name)."""

    reason: str


Decoded = AttitudeSetpoint | UavStateEstimate | CorrectionOutput | Rejected


def _header(msg_type: int, seq: int, t_us: int, key: bytes | None) -> bytes:
    version = VERSION if key is None else VERSION_AUTH
    return HEADER.pack(MAGIC, version, msg_type, 0, seq & 0xFFFFFFFF, t_us)


def _sign(data: bytes, key: bytes | None) -> bytes:
    return data if key is None else data + mac(key, data)


def encode_setpoint(sp: AttitudeSetpoint, key: bytes | None = None) -> bytes:
    """Encode an attitude setpoint datagram (format 2, authenticated, with ``key``)."""
    return _sign(
        _header(TYPE_ATTITUDE_SETPOINT, sp.seq, sp.t_us, key)
        + SETPOINT_BODY.pack(sp.roll_rad, sp.pitch_rad, sp.yaw_rad, sp.thrust_n),
        key,
    )


def encode_state(s: UavStateEstimate, key: bytes | None = None) -> bytes:
    """Encode a UAV state datagram (format 2, authenticated, with ``key``)."""
    return _sign(_header(TYPE_UAV_STATE, s.seq, s.t_us, key) + STATE_BODY.pack(
        *s.pos_w_m,
        *s.vel_w_mps,
        s.roll_rad,
        s.pitch_rad,
        s.yaw_rad,
        *s.ref_pos_w_m,
        s.ref_yaw_rad,
        *s.ref_vel_w_mps,
    ), key)  # fmt: skip


def encode_correction(out: CorrectionOutput, seq: int, key: bytes | None = None) -> bytes:
    """Encode a correction datagram; the corrected fields are NaN without a setpoint."""
    c = out.corrected
    flags = out.flags | CorrectionFlags.CORRECTED_VALID if c is not None else out.flags
    corrected = (
        (c.roll_rad, c.pitch_rad, c.yaw_rad, c.thrust_n) if c is not None else (math.nan,) * 4
    )
    return _sign(_header(TYPE_CORRECTION, seq, out.t_us, key) + CORRECTION_BODY.pack(
        int(flags),
        (c.seq if c is not None else 0) & 0xFFFFFFFF,
        *corrected,
        out.roll_rad,
        out.pitch_rad,
        out.yaw_rad,
        *out.offset_w_m,
        out.mass_kg,
    ), key)  # fmt: skip


def decode(data: bytes, key: bytes | None = None) -> Decoded:
    """Decode any datagram of this format; never raises.

    Without ``key`` only format 1 is taken (a format-2 datagram: ``no_key``); with one, only
    format 2 with a valid authenticator (format 1: ``unauthenticated``; a bad one: ``mac``).
    """
    if len(data) < HEADER.size:
        return Rejected("short")
    magic, version, msg_type, _reserved, seq, t_us = HEADER.unpack_from(data)
    if magic != MAGIC:
        return Rejected("magic")
    if version not in (VERSION, VERSION_AUTH):
        return Rejected("version")
    if key is None and version == VERSION_AUTH:
        return Rejected("no_key")
    if key is not None and version == VERSION:
        return Rejected("unauthenticated")
    size = SIZES.get(msg_type)
    if size is None:
        return Rejected("type")
    if key is not None:
        if len(data) != size + MAC_BYTES:
            return Rejected("length")
        if not verify(key, data[:size], data[size:]):
            return Rejected("mac")
        data = data[:size]
    if len(data) != size:
        return Rejected("length")
    if msg_type == TYPE_ATTITUDE_SETPOINT:
        r, p, y, thrust = SETPOINT_BODY.unpack_from(data, HEADER.size)
        return AttitudeSetpoint(t_us, r, p, y, thrust, seq)
    if msg_type == TYPE_UAV_STATE:
        v = STATE_BODY.unpack_from(data, HEADER.size)
        return UavStateEstimate(
            t_us, v[0:3], v[3:6], v[6], v[7], v[8], v[9:12], v[12], v[13:16], seq
        )
    flags, sp_seq, cr, cp, cy, ct, r, p, y, ox, oy, oz, mass = CORRECTION_BODY.unpack_from(
        data, HEADER.size
    )
    fl = CorrectionFlags(flags & 0x1F)
    corrected = (
        AttitudeSetpoint(t_us, cr, cp, cy, ct, sp_seq)
        if fl & CorrectionFlags.CORRECTED_VALID
        else None
    )
    return CorrectionOutput(t_us, r, p, y, (ox, oy, oz), mass, fl, corrected)
