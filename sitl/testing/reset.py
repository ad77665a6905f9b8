"""Put a running vehicle back in its start state over the harness's own command link."""

from __future__ import annotations

from sitl.testing.command_link import FORCE, CommandLink


class VehicleReset:
    """Forced disarm, parameters to defaults, reboot; each step waits for its ACCEPTED ACK."""

    def __init__(self, link: CommandLink) -> None:
        self.link = link

    def __call__(self) -> None:
        M = self.link.M
        self.link.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, FORCE)
        self.link.command(M.MAV_CMD_PREFLIGHT_STORAGE, 2)
        self.link.command(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1)
