"""The parameter protocol: PARAM_REQUEST_LIST, PARAM_REQUEST_READ, PARAM_SET (answered with
PARAM_VALUE, PX4's bytewise INT32 encoding) and MAV_CMD_PREFLIGHT_STORAGE (reset to defaults)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mav

from sitl.autopilot import commands as cmds
from sitl.autopilot.modes import CommandResult, Refusal
from sitl.autopilot.parameters import ParamType
from sitl.links.mavlink.params import MAV_TYPE, ParamTable, decode_value
from sitl.links.mavlink.services.base import CommandArgs, as_int, run

if TYPE_CHECKING:
    from sitl.links.mavlink.link import MavlinkLink


def _name(msg: mav.MAVLink_message) -> str:
    name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
    return name.rstrip("\x00")


class ParamService:
    """Parameters over one link."""

    name = "params"
    messages = (mav.MAVLINK_MSG_ID_PARAM_REQUEST_LIST, mav.MAVLINK_MSG_ID_PARAM_REQUEST_READ,
                mav.MAVLINK_MSG_ID_PARAM_SET)

    def __init__(self, link: "MavlinkLink") -> None:
        self.link = link
        self.port = link.port
        self.table: ParamTable | None = None
        self.commands = {mav.MAV_CMD_PREFLIGHT_STORAGE: self._storage}

    def _table(self) -> ParamTable:
        """The index of the vehicle's parameters (rebuilt when they are replaced)."""
        params = self.port.params
        if self.table is None or self.table.params is not params:
            self.table = ParamTable(params)
        return self.table

    def handle(self, msg: mav.MAVLink_message) -> None:
        """PARAM_REQUEST_LIST: every value; PARAM_REQUEST_READ: one; PARAM_SET: set, echo."""
        table = self._table()
        mid = msg.get_msgId()
        if mid == mav.MAVLINK_MSG_ID_PARAM_REQUEST_LIST:
            for name in table.names:
                self.link.send(table.value_message(name))
        elif mid == mav.MAVLINK_MSG_ID_PARAM_REQUEST_READ:
            self._read(table, msg)
        else:
            self._set(table, msg)

    def _read(self, table: ParamTable, msg: mav.MAVLink_message) -> None:
        name = _name(msg)
        if msg.param_index >= 0:
            if msg.param_index < len(table.names):
                self.link.send(table.value_message(table.names[msg.param_index]))
            return
        if name in table.index:
            self.link.send(table.value_message(name))
        # PX4 does not answer unknown names

    def _set(self, table: ParamTable, msg: mav.MAVLink_message) -> None:
        name = _name(msg)
        if name not in table.index:
            self.link.refused()
            self.port.refuse(CommandResult.refuse(
                Refusal.DENIED, f"Param set denied: unknown parameter {name}"))
            return
        d = self.port.params.definition(name)
        if msg.param_type != MAV_TYPE[d.type]:
            self.link.refused()
            self.port.refuse(CommandResult.refuse(
                Refusal.DENIED, f"Param {name}: type {msg.param_type} given, it is "
                f"{'INT32' if d.type is ParamType.INT32 else 'REAL32'}"))
        elif not self.port.set_param(name, decode_value(msg.param_type,
                                                        msg.param_value)).accepted:
            self.link.refused()
        self.link.send(table.value_message(name))  # echo the stored value (old one if refused)

    def _storage(self, args: CommandArgs) -> int:
        """MAV_CMD_PREFLIGHT_STORAGE: param1 2 resets parameters to their defaults (PX4);
        0/1 (read/write storage) are accepted and do nothing."""
        what = as_int(args.p[0])
        if what != 2:
            return mav.MAV_RESULT_ACCEPTED if what in (0, 1) else mav.MAV_RESULT_UNSUPPORTED
        return run(self.port, cmds.ResetParams())
