"""Land detector: is the vehicle on the ground? (PX4-like: low altitude, no motion, low thrust.)"""

from __future__ import annotations

GROUND_ALT_M = 0.15          # below this height above the ground plane ...
GROUND_SPEED_MPS = 0.25      # ... and slower than this ...
GROUND_TIME_S = 0.3          # ... for this long, with thrust below the weight: landed
AIRBORNE_ALT_M = 0.3         # above this: airborne


class LandDetector:
    """Tracks landed / airborne from the estimate and the thrust demand."""

    def __init__(self, landed: bool) -> None:
        self.landed = landed
        self._ground_time_s = 0.0

    def update(self, dt_s: float, height_m: float, speed_mps: float, armed: bool,
               thrust_below_weight: bool) -> None:
        """height_m: above the ground plane; speed_mps: magnitude of the velocity."""
        if self.landed:
            if armed and height_m > AIRBORNE_ALT_M:
                self.landed = False
                self._ground_time_s = 0.0
            return
        on_ground = height_m < GROUND_ALT_M and speed_mps < GROUND_SPEED_MPS
        if on_ground and (thrust_below_weight or not armed):
            self._ground_time_s += dt_s
            if self._ground_time_s >= GROUND_TIME_S:
                self.landed = True
        else:
            self._ground_time_s = 0.0

    def steady_in_air(self) -> bool:
        """Airborne with no ground time counting: an update above the ground band changes
        nothing."""
        return not self.landed and self._ground_time_s == 0.0
