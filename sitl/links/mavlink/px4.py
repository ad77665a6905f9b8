"""PX4 conventions on the wire: custom modes, capabilities, versions, motor order."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mav

from sitl.autopilot.modes import FlightMode
from sitl.physics.layout import Rotor

# main mode, sub mode (px4_custom_mode.h)
MODE_TO_PX4: dict[FlightMode, tuple[int, int]] = {
    FlightMode.POSCTL: (3, 0),
    FlightMode.TAKEOFF: (4, 2),
    FlightMode.HOLD: (4, 3),
    FlightMode.MISSION: (4, 4),
    FlightMode.RTL: (4, 5),
    FlightMode.LAND: (4, 6),
    FlightMode.OFFBOARD: (6, 0),
    FlightMode.ALTCTL: (2, 0),
    FlightMode.ACRO: (5, 0),
    FlightMode.STABILIZED: (7, 0),
    FlightMode.ORBIT: (3, 1),            # POSCTL main mode, sub mode ORBIT
    FlightMode.FOLLOW_TARGET: (4, 8),
}
AUTO_SUB = {2: FlightMode.TAKEOFF, 3: FlightMode.HOLD, 4: FlightMode.MISSION, 0: FlightMode.MISSION,
            5: FlightMode.RTL, 6: FlightMode.LAND, 8: FlightMode.FOLLOW_TARGET}
MANUAL_MAIN_NAMES = {1: "MANUAL", 8: "RATTITUDE"}
MANUAL_MODES = {2: FlightMode.ALTCTL, 5: FlightMode.ACRO, 7: FlightMode.STABILIZED}
# base_mode bits besides CUSTOM_MODE_ENABLED for the modes flown with sticks (PX4's
# get_px4_custom_mode); the others are POSCTL's or the auto modes'
_MANUAL_BITS = {
    FlightMode.ALTCTL: mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED,
    FlightMode.STABILIZED: mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    | mav.MAV_MODE_FLAG_STABILIZE_ENABLED,
    FlightMode.ACRO: mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED,
    FlightMode.ORBIT: mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED
    | mav.MAV_MODE_FLAG_GUIDED_ENABLED,
}

CAPABILITIES = (
    mav.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mav.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    | mav.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mav.MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION | mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE | mav.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
    | mav.MAV_PROTOCOL_CAPABILITY_FTP
)  # PX4's set
FLIGHT_SW_VERSION = (1 << 24) | (15 << 16) | (0 << 8) | 255   # "1.15.0 release", PX4 encoding


def custom_mode(mode: FlightMode) -> int:
    """HEARTBEAT.custom_mode: main << 16 | sub << 24."""
    main, sub = MODE_TO_PX4[mode]
    return (main << 16) | (sub << 24)


def base_mode(mode: FlightMode, armed: bool) -> int:
    """HEARTBEAT.base_mode as PX4 fills it."""
    bits = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED
    manual = _MANUAL_BITS.get(mode)
    if manual is not None:
        bits = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | manual
    elif mode is not FlightMode.POSCTL:
        bits |= mav.MAV_MODE_FLAG_AUTO_ENABLED | mav.MAV_MODE_FLAG_GUIDED_ENABLED
    if armed:
        bits |= mav.MAV_MODE_FLAG_SAFETY_ARMED
    return bits


def mode_from_px4(main: int, sub: int) -> FlightMode | str:
    """The FlightMode of a DO_SET_MODE's main/sub modes, or a reason it cannot be set."""
    if main == 4:
        return AUTO_SUB.get(sub, f"Unsupported auto mode {sub}")
    if main == 3:
        return FlightMode.ORBIT if sub == 1 else FlightMode.POSCTL
    if main == 6:
        return FlightMode.OFFBOARD
    if main in MANUAL_MODES:
        return MANUAL_MODES[main]
    if main in MANUAL_MAIN_NAMES:
        return f"Mode {MANUAL_MAIN_NAMES[main]} needs manual control input (none in SITL)"
    return f"Unknown mode {main}"


# PX4's quad-X motor slots: 1 front-right, 2 rear-left, 3 front-left, 4 rear-right;
# quad-+: 1 right, 2 left, 3 front, 4 rear.  Bearings in degrees clockwise from the nose.
_PX4_X = (45.0, -135.0, -45.0, 135.0)
_PX4_PLUS = (90.0, -90.0, 0.0, 180.0)


def px4_motor_order(rotors: tuple[Rotor, ...]) -> list[int]:
    """Indices into the vehicle's rotors, in PX4's motor order (identity if not a quad X/+).

    For the `x` and `plus` presets this is [2, 4, 1, 3] (1-based); for `plus_doc002`
    [4, 2, 1, 3] (docs/model.md).
    """
    bearings = [math.degrees(math.atan2(r.y_frd_m, r.x_frd_m)) for r in rotors]
    if len(rotors) != 4:
        return list(range(len(rotors)))
    plus = any(abs(b) < 1.0 for b in bearings)
    order = []
    for slot in (_PX4_PLUS if plus else _PX4_X):
        diffs = [abs(math.remainder(b - slot, 360.0)) for b in bearings]
        k = min(range(4), key=diffs.__getitem__)
        if diffs[k] > 10.0:
            return list(range(4))
        order.append(k)
    return order if sorted(order) == [0, 1, 2, 3] else list(range(4))
