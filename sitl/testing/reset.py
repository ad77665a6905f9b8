"""Put a running vehicle back in its start state over its own control link (pymavlink)."""

from __future__ import annotations

import os
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

M = mavutil.mavlink
FORCE = 21196.0
RESET_TIMEOUT_S = 10.0


class VehicleReset:
    """Forced disarm, parameters to defaults, reboot; each step waits for its ACCEPTED ACK."""

    def __init__(self, control_port: int, sysid: int = 1) -> None:
        self.sysid = sysid
        self._calls = 0
        # a link of its own (the vehicle's --link udpin:127.0.0.1:PORT), so it never shares a
        # port with the test's clients
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{control_port}",
                                               source_system=254, source_component=191)

    def _command(self, command: int, *params: float) -> None:
        self._calls += 1
        # a fresh value in the reserved param 7 makes each reset a new command (the vehicle
        # answers a byte-identical copy within 3 s as a retry, without acting on it again)
        p = list(params) + [0.0] * (6 - len(params)) + [float(self._calls)]
        while self.conn.recv_match(blocking=False) is not None:
            pass   # no stale ACK from an earlier reset may answer for this one
        deadline = time.monotonic() + RESET_TIMEOUT_S
        while time.monotonic() < deadline:
            self.conn.mav.command_long_send(self.sysid, 1, command, 0, *p)
            ack = self.conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.5,
                                       condition=f"COMMAND_ACK.command=={command}")
            if ack is not None and ack.result == M.MAV_RESULT_ACCEPTED:
                return
        raise RuntimeError(f"sitl vehicle did not accept command {command} during reset")

    def __call__(self) -> None:
        self._command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, FORCE)
        self._command(M.MAV_CMD_PREFLIGHT_STORAGE, 2)
        self._command(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1)

    def close(self) -> None:
        self.conn.close()
