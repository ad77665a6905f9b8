"""Ground truth for tests: the newest rows of a `sitl run --truth-log` file, read as it grows.

The truth log holds the simulator's exact state (17 significant digits, whole rows only), so
what a test reads is what the physics computed, not an estimate sent over MAVLink.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class TruthState:
    """One vehicle's true state: world NED position (m, from the world origin), NED velocity,
    attitude quaternion (FRD to NED, scalar first), FRD body rates and rotor speeds
    (the vehicle file's rotor numbering)."""

    t_us: int
    sysid: int
    pos_ned_m: tuple[float, float, float]
    vel_ned_mps: tuple[float, float, float]
    q_ned_frd: tuple[float, float, float, float]
    omega_frd_radps: tuple[float, float, float]
    rotor_speeds_radps: tuple[float, ...]

    @property
    def t_s(self) -> float:
        return self.t_us * 1e-6

    @property
    def altitude_m(self) -> float:
        """Height above the world origin (−down)."""
        return -self.pos_ned_m[2]

    @property
    def speed_mps(self) -> float:
        return math.sqrt(sum(v * v for v in self.vel_ned_mps))

    @property
    def euler_rad(self) -> tuple[float, float, float]:
        """Z-Y-X Euler angles (roll, pitch, yaw), yaw in (−π, π]."""
        w, x, y, z = self.q_ned_frd
        roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
        pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
        yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        return roll, pitch, yaw

    @property
    def tilt_rad(self) -> float:
        """Angle between the body's down axis and the world's."""
        w, x, y, _ = self.q_ned_frd
        return math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y))))


def _row(fields: list[str]) -> TruthState:
    v = [float(f) for f in fields]
    return TruthState(int(v[0]), int(v[1]), (v[2], v[3], v[4]), (v[5], v[6], v[7]),
                      (v[8], v[9], v[10], v[11]), (v[12], v[13], v[14]), tuple(v[15:]))


class TruthReader:
    """Follows a truth log: `poll()` reads the rows added since its last call."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._offset = 0
        self._header_seen = False
        self._latest: dict[int, TruthState] = {}

    def poll(self) -> None:
        try:
            with self.path.open("rb") as fh:
                fh.seek(self._offset)
                data = fh.read()
        except FileNotFoundError:
            return
        end = data.rfind(b"\n") + 1   # whole lines only
        if end == 0:
            return
        self._offset += end
        for line in data[:end].decode("ascii").splitlines():
            if not self._header_seen:
                self._header_seen = True
                continue
            if line:
                state = _row(line.split(","))
                self._latest[state.sysid] = state

    def latest(self, sysid: int) -> TruthState | None:
        """The newest row of vehicle sysid read so far."""
        return self._latest.get(sysid)
