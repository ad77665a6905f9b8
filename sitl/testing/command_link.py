"""A MAVLink 2 link of the test harness's own (the vehicle's `--link udpin:127.0.0.1:PORT`):
commands with their COMMAND_ACK and parameter sets, on a plain UDP socket.

It uses pymavlink's MAVLink 2 dialect module directly, so it sets nothing in the process
environment (pymavlink's `mavutil` wants MAVLINK20=1 for that) and never shares a port with
the clients under test.
"""

from __future__ import annotations

import socket
import time
from typing import Any

FORCE = 21196.0              # COMPONENT_ARM_DISARM's magic number that forces a disarm
# the streams of a vehicle's extra links (PX4's "normal" set; a test checks the list against
# sitl.links.mavlink.messages, which this module does not import: that package sets
# MAVLINK20 in the environment of whoever imports it)
STREAMS = ("ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT",
           "GPS_RAW_INT", "SYS_STATUS", "EXTENDED_SYS_STATE", "BATTERY_STATUS",
           "HOME_POSITION", "ALTITUDE", "VFR_HUD", "SERVO_OUTPUT_RAW", "ATTITUDE_TARGET",
           "POSITION_TARGET_LOCAL_NED", "SYSTEM_TIME", "SCALED_PRESSURE", "MISSION_CURRENT")
COMMAND_TIMEOUT_S = 10.0
RESEND_S = 0.5


class CommandError(RuntimeError):
    """The vehicle refused a command, or did not answer it."""


class CommandLink:
    """Commands and parameter sets to vehicle `sysid` listening on 127.0.0.1:port."""

    def __init__(self, port: int, sysid: int = 1, source_system: int = 254,
                 source_component: int = 191) -> None:
        from pymavlink.dialects.v20 import common as mav

        self.M = mav
        self.sysid = sysid
        self._mav = mav.MAVLink(None, srcSystem=source_system, srcComponent=source_component)
        self._mav.robust_parsing = True
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(("127.0.0.1", 0))
        self._sock.connect(("127.0.0.1", port))
        self._calls = 0
        self._quiet = False

    def _send(self, msg: Any) -> None:
        self._sock.send(msg.pack(self._mav))
        self._mav.seq = (self._mav.seq + 1) % 256

    def _discard_pending(self) -> None:
        """Drop what arrived since the last exchange (streams, old ACKs), unparsed."""
        self._sock.setblocking(False)
        try:
            while True:
                self._sock.recv(65536)
        except (BlockingIOError, ConnectionRefusedError):
            pass
        finally:
            self._sock.setblocking(True)

    def _wait(self, wanted: str, match, timeout_s: float) -> Any | None:
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            self._sock.settimeout(left)
            try:
                data = self._sock.recv(65536)
            except (socket.timeout, ConnectionRefusedError):
                continue
            try:
                msgs = self._mav.parse_buffer(data) or []
            except Exception:   # a frame pymavlink cannot read: not ours
                continue
            for m in msgs:
                if m.get_type() == wanted and match(m):
                    return m
        return None

    def command(self, command: int, *params: float, accept: bool = True) -> int:
        """Send COMMAND_LONG until its COMMAND_ACK comes; returns MAV_RESULT (raises
        CommandError if not ACCEPTED and accept, or if no answer came at all)."""
        self._calls += 1
        # a fresh value in the reserved param 7 makes every call a new command (the vehicle
        # answers a byte-identical copy as a retry, without acting on it again)
        p = [float(x) for x in params] + [0.0] * (6 - len(params)) + [float(self._calls)]
        self._discard_pending()
        msg = self.M.MAVLink_command_long_message(self.sysid, 1, command, 0, *p[:7])
        deadline = time.monotonic() + COMMAND_TIMEOUT_S
        ack = None
        while ack is None and time.monotonic() < deadline:
            self._send(msg)
            ack = self._wait("COMMAND_ACK", lambda m: m.command == command, RESEND_S)
        if ack is None:
            raise CommandError(f"no COMMAND_ACK for command {command} within "
                               f"{COMMAND_TIMEOUT_S:g} s")
        if accept and ack.result != self.M.MAV_RESULT_ACCEPTED:
            raise CommandError(f"command {command} refused: "
                               f"{self.M.enums['MAV_RESULT'][ack.result].name}")
        self._silence_streams()
        return int(ack.result)

    def set_param(self, name: str, value: float, real: bool = False) -> float:
        """PARAM_SET (INT32 unless real) and wait for the echo; returns the value now set."""
        import struct

        kind = self.M.MAV_PARAM_TYPE_REAL32 if real else self.M.MAV_PARAM_TYPE_INT32
        wire = float(value) if real else struct.unpack("<f", struct.pack("<i", int(value)))[0]
        msg = self.M.MAVLink_param_set_message(self.sysid, 1, name.encode(), wire, kind)
        self._discard_pending()
        deadline = time.monotonic() + COMMAND_TIMEOUT_S
        while time.monotonic() < deadline:
            self._send(msg)
            echo = self._wait("PARAM_VALUE", lambda m: m.param_id == name, RESEND_S)
            if echo is not None:
                if real:
                    return float(echo.param_value)
                return struct.unpack("<i", struct.pack("<f", echo.param_value))[0]
        raise CommandError(f"no PARAM_VALUE for {name} within {COMMAND_TIMEOUT_S:g} s")

    def _silence_streams(self) -> None:
        """Once the vehicle knows this link: stop its telemetry streams here (the harness
        reads only answers; the streams would cost the vehicle for nothing)."""
        if self._quiet:
            return
        self._quiet = True
        for name in STREAMS:
            msg_id = getattr(self.M, f"MAVLINK_MSG_ID_{name}")
            self._send(self.M.MAVLink_command_long_message(
                self.sysid, 1, self.M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, -1,
                0, 0, 0, 0, 0))

    def close(self) -> None:
        self._sock.close()
