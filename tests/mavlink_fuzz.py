"""Seeded generators of hostile MAVLink input for the hardening tests (not a test module).

- ``random_message``: any message of the common dialect with random field values (NaN, Inf,
  huge, extremes of every integer type, random bytes in strings), properly framed;
- ``mutate``: bit flips, truncation, extension, concatenation, garbage, MAVLink 1 re-framing;
- ``hostile_command`` / ``hostile_setpoint``: every command the vehicle handles and every
  setpoint message, addressed to it, each field random from the values a vehicle must survive.
"""

from __future__ import annotations

import math
import random
import struct

from pymavlink.dialects.v20 import common as mav

FLOAT_EDGES = (math.nan, math.inf, -math.inf, 3.4e38, -3.4e38, 1e20, -1e20, 0.0, -0.0, 1e-45)
# hostile values only: none of them is a sensible request (so a vehicle in hold stays there)
HOSTILE_FLOATS = (math.nan, math.inf, -math.inf, 3.4e38, -3.4e38, 1e20, -1e20, 1e9, -1e9)
INT_RANGES = {"int8_t": (-128, 127), "uint8_t": (0, 255), "int16_t": (-32768, 32767),
              "uint16_t": (0, 65535), "int32_t": (-2**31, 2**31 - 1), "uint32_t": (0, 2**32 - 1),
              "int64_t": (-2**63, 2**63 - 1), "uint64_t": (0, 2**64 - 1), "char": (0, 255),
              "uint8_t_mavlink_version": (0, 255)}
MESSAGE_CLASSES = sorted(mav.mavlink_map.values(), key=lambda c: c.id)

# the commands the link acts on, except those whose parameters do not matter (LAND, RTL,
# FLIGHTTERMINATION: any value is a valid "do it"); they are tested on their own
HOLD_SAFE_COMMANDS = (
    mav.MAV_CMD_COMPONENT_ARM_DISARM, mav.MAV_CMD_DO_SET_MODE, mav.MAV_CMD_NAV_TAKEOFF,
    mav.MAV_CMD_DO_REPOSITION, mav.MAV_CMD_DO_CHANGE_SPEED, mav.MAV_CMD_DO_SET_HOME,
    mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAV_CMD_REQUEST_MESSAGE,
    mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, mav.MAV_CMD_MISSION_START,
    mav.MAV_CMD_DO_SET_MISSION_CURRENT, mav.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN,
    mav.MAV_CMD_PREFLIGHT_STORAGE, mav.MAV_CMD_GET_HOME_POSITION,
    mav.MAV_CMD_GET_MESSAGE_INTERVAL, mav.MAV_CMD_DO_SET_ROI_LOCATION, mav.MAV_CMD_DO_SET_ROI,
    mav.MAV_CMD_DO_SET_ROI_NONE, mav.MAV_CMD_DO_MOTOR_TEST, mav.MAV_CMD_ACTUATOR_TEST,
    0, 65535, 31000,
)


def _float(rng: random.Random) -> float:
    r = rng.random()
    if r < 0.4:
        return rng.choice(FLOAT_EDGES)
    if r < 0.7:
        return rng.uniform(-1e6, 1e6)
    return struct.unpack("<f", rng.randbytes(4))[0]   # any bit pattern, NaN payloads too


def _value(rng: random.Random, ftype: str, length: int):
    if ftype == "char":
        return rng.randbytes(rng.randrange(length + 1)) if length else rng.randrange(256)
    if ftype in ("float", "double"):
        one = _float
    else:
        lo, hi = INT_RANGES[ftype]

        def one(r: random.Random) -> int:
            return r.choice((lo, hi, 0, 1)) if r.random() < 0.3 else r.randint(lo, hi)
    if length:
        return [one(rng) for _ in range(length)]
    return one(rng)


def random_message(rng: random.Random, cls: type | None = None, target: int | None = None
                   ) -> mav.MAVLink_message:
    """A message of class cls (default: any) with random field values; target_system forced
    when given."""
    cls = cls or rng.choice(MESSAGE_CLASSES)
    args = []
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))   # wire order
    for name, ftype in zip(cls.fieldnames, cls.fieldtypes):
        v = _value(rng, ftype, lengths[name])
        if target is not None and name == "target_system":
            v = target
        args.append(v)
    return cls(*args)


class Framer:
    """Packs messages as a client with some system id would (sequence numbers advancing)."""

    def __init__(self, sysid: int = 255, compid: int = 190) -> None:
        self.mav = mav.MAVLink(None, srcSystem=sysid, srcComponent=compid)

    def pack(self, msg: mav.MAVLink_message, mavlink1: bool = False) -> bytes:
        self.mav.srcSystem = self.mav.srcSystem or 255
        buf = msg.pack(self.mav, force_mavlink1=mavlink1)
        self.mav.seq = (self.mav.seq + 1) % 256
        return buf


def mutate(rng: random.Random, frame: bytes, other: bytes) -> bytes:
    """One mutation of a frame (other: another frame, for splicing)."""
    b = bytearray(frame)
    k = rng.randrange(7)
    if k == 0:   # flip 1..8 bits
        for _ in range(rng.randint(1, 8)):
            i = rng.randrange(len(b))
            b[i] ^= 1 << rng.randrange(8)
    elif k == 1:   # truncate
        del b[rng.randrange(1, len(b)):]
    elif k == 2:   # oversized: the length byte says more (or random bytes follow)
        if rng.random() < 0.5:
            b[1] = rng.randrange(256)
        else:
            b += rng.randbytes(rng.randint(1, 300))
    elif k == 3:   # splice two frames
        cut = rng.randrange(1, len(b))
        b = b[:cut] + bytearray(other[rng.randrange(len(other)):])
    elif k == 4:   # garbage before
        b = bytearray(rng.randbytes(rng.randint(1, 40))) + b
    elif k == 5:   # pure garbage, with start markers sprinkled in
        b = bytearray(rng.randbytes(rng.randint(1, 280)))
        for _ in range(rng.randint(0, 4)):
            b[rng.randrange(len(b))] = rng.choice((0xFD, 0xFE))
    else:   # incompat flags / message id bytes
        if len(b) > 9 and b[0] == 0xFD:
            b[2] = rng.randrange(256) if rng.random() < 0.5 else b[2]
            b[7:10] = rng.randbytes(3)
        else:
            b[rng.randrange(len(b))] = rng.randrange(256)
    return bytes(b)


def fuzz_frames(seed: int, n: int, target: int = 1):
    """n hostile frames (bytes each): 40 % valid framing with random payloads, 10 % MAVLink 1,
    50 % mutated; about a third of the well-framed ones addressed to target."""
    rng = random.Random(seed)
    framer = Framer()
    prev = framer.pack(random_message(rng))
    for _ in range(n):
        tgt = target if rng.random() < 0.33 else rng.choice((0, 2, 77, 255))
        msg = random_message(rng, target=tgt)
        r = rng.random()
        try:
            frame = framer.pack(msg, mavlink1=r < 0.1 and msg.id < 256)
        except Exception:   # e.g. a value pymavlink's struct cannot pack: take garbage
            frame = rng.randbytes(rng.randint(1, 100))
        out = frame if r < 0.5 else mutate(rng, frame, prev)
        prev = frame
        yield out


def hostile_command(rng: random.Random, target: int = 1) -> mav.MAVLink_message:
    """A COMMAND_LONG or COMMAND_INT of a command the vehicle handles, hostile values."""
    cmd = rng.choice(HOLD_SAFE_COMMANDS)
    p = [rng.choice(HOSTILE_FLOATS) for _ in range(7)]
    if rng.random() < 0.5:
        return mav.MAVLink_command_long_message(target, 1, cmd, rng.randrange(256), *p)
    x, y = (rng.choice((-2**31, 2**31 - 1, 0, 1_800_000_001, -900_000_001)) for _ in range(2))
    return mav.MAVLink_command_int_message(target, 1, rng.randrange(256), cmd, 0, 0, *p[:4],
                                           x, y, p[6])


def hostile_setpoint(rng: random.Random, target: int = 1) -> mav.MAVLink_message:
    """A SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT or SET_ATTITUDE_TARGET, hostile values."""
    f = [rng.choice(HOSTILE_FLOATS + (0.0, 1.0)) for _ in range(11)]
    mask = rng.randrange(1 << 12)
    k = rng.randrange(3)
    if k == 0:
        frame = rng.choice((mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_LOCAL_OFFSET_NED,
                            mav.MAV_FRAME_BODY_NED, mav.MAV_FRAME_BODY_OFFSET_NED, 99))
        return mav.MAVLink_set_position_target_local_ned_message(0, target, 1, frame, mask, *f)
    if k == 1:
        frame = rng.choice((mav.MAV_FRAME_GLOBAL_INT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                            mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, 0))
        lat, lon = (rng.choice((-2**31, 2**31 - 1, 0, 473977420)) for _ in range(2))
        return mav.MAVLink_set_position_target_global_int_message(
            0, target, 1, frame, mask, lat, lon, *f[2:])
    q = [rng.choice(HOSTILE_FLOATS + (0.0, 1.0)) for _ in range(4)]
    return mav.MAVLink_set_attitude_target_message(0, target, 1, rng.randrange(256), q, *f[:4])
