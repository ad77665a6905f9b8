"""The binary state payload on `sitl/<world>/vehicle/<id>/state` (layout version 1).

Little-endian, 16-byte header then float64 values (exact copies of the simulator's doubles):

    offset size type     field
    0      1    uint8    layout version (1)
    1      1    uint8    R, number of rotors
    2      2    uint16   vehicle id (MAVLink system id)
    4      4    uint32   sequence number (per vehicle, +1 per message)
    8      8    uint64   sim time t_us
    16     24   3 f64    position NED m (world frame)
    40     24   3 f64    velocity NED m/s
    64     32   4 f64    attitude quaternion w, x, y, z (body FRD -> NED)
    96     24   3 f64    body rates p, q, r rad/s (FRD)
    120    8*R  R f64    rotor speeds rad/s (vehicle file numbering)

Total 120 + 8 R bytes (152 for a quadcopter).  Decoders must reject other versions.
"""

from __future__ import annotations

import struct
from typing import NamedTuple

VERSION = 1
HEADER = struct.Struct("<BBHIQ")
BODY = struct.Struct("<13d")
FIXED_SIZE = HEADER.size + BODY.size     # 120


class State(NamedTuple):
    """One decoded state message."""

    vehicle_id: int
    seq: int
    t_us: int
    pos_ned_m: tuple[float, float, float]
    vel_ned_mps: tuple[float, float, float]
    q_wxyz: tuple[float, float, float, float]
    omega_frd_radps: tuple[float, float, float]
    rotor_speeds_radps: tuple[float, ...]

    @property
    def t_s(self) -> float:
        return self.t_us * 1e-6


class DecodeError(ValueError):
    """The bytes are not a state message of a layout version this decoder knows."""


def encode(vehicle_id: int, seq: int, t_us: int, state13: "list[float] | tuple[float, ...]",
           rotor_speeds_radps: "list[float] | tuple[float, ...]") -> bytes:
    """state13: pos(3), vel(3), quat wxyz(4), body rates(3), as in the physics state rows."""
    n = len(rotor_speeds_radps)
    return (HEADER.pack(VERSION, n, vehicle_id, seq & 0xFFFFFFFF, t_us) + BODY.pack(*state13)
            + struct.pack(f"<{n}d", *rotor_speeds_radps))


def decode(data: bytes | bytearray | memoryview) -> State:
    """Parse one state payload (raises DecodeError on a bad size or unknown version)."""
    if len(data) < FIXED_SIZE:
        raise DecodeError(f"state payload of {len(data)} bytes, need >= {FIXED_SIZE}")
    version, n, vid, seq, t_us = HEADER.unpack_from(data, 0)
    if version != VERSION:
        raise DecodeError(f"state layout version {version}, this decoder reads {VERSION}")
    if len(data) != FIXED_SIZE + 8 * n:
        raise DecodeError(f"state payload of {len(data)} bytes, {n} rotors need "
                          f"{FIXED_SIZE + 8 * n}")
    v = BODY.unpack_from(data, HEADER.size)
    rotors = struct.unpack_from(f"<{n}d", data, FIXED_SIZE)
    return State(vid, seq, t_us, v[0:3], v[3:6], v[6:10], v[10:13], rotors)
