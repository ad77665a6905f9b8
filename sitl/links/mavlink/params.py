"""PX4's parameter protocol: INT32 / REAL32, ints encoded bytewise in the float field."""

from __future__ import annotations

import struct

from pymavlink.dialects.v20 import common as mav

from sitl.autopilot.parameters import ParamType, Parameters

MAV_TYPE = {ParamType.INT32: mav.MAV_PARAM_TYPE_INT32, ParamType.REAL32: mav.MAV_PARAM_TYPE_REAL32}


def encode_value(ptype: ParamType, value: float) -> float:
    """The float that goes on the wire (the int32's bytes for INT32)."""
    if ptype is ParamType.INT32:
        return struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return float(value)


def decode_value(mav_type: int, wire: float) -> float:
    """The value a PARAM_SET carries."""
    if mav_type in (mav.MAV_PARAM_TYPE_INT32, mav.MAV_PARAM_TYPE_UINT32,
                    mav.MAV_PARAM_TYPE_INT16, mav.MAV_PARAM_TYPE_UINT16,
                    mav.MAV_PARAM_TYPE_INT8, mav.MAV_PARAM_TYPE_UINT8):
        return float(struct.unpack("<i", struct.pack("<f", wire))[0])
    return float(wire)


class ParamTable:
    """Index order and PARAM_VALUE messages of one vehicle's parameters."""

    def __init__(self, params: Parameters) -> None:
        self.params = params
        self.names = list(params)
        self.index = {n: k for k, n in enumerate(self.names)}

    def value_message(self, name: str) -> mav.MAVLink_param_value_message:
        d = self.params.definition(name)
        return mav.MAVLink_param_value_message(
            name.encode("ascii"), encode_value(d.type, self.params[name]), MAV_TYPE[d.type],
            len(self.names), self.index[name])
