"""Injected failures: MAVLink's FAILURE_UNIT / FAILURE_TYPE, and the per-vehicle sensor fault
state that the SensorSuite applies to each fresh sample.

What each failure does to a sensor (``value`` overrides the size of a WRONG offset):

| type    | gyro / accel / mag / baro                      | gps                               |
| ------- | ---------------------------------------------- | --------------------------------- |
| OFF     | reads 0 (no data)                              | fix 0, 0 satellites, lat/lon 0    |
| STUCK   | frozen at the value it had when the fault came | frozen likewise                   |
| GARBAGE | uniform noise over the sensor's range          | random positions ±GPS_GARBAGE_M   |
| WRONG   | a constant offset (WRONG_OFFSET, or ``value``) | PX4's: +1 deg lat/lon, +100 m alt |

A fault takes effect at the sensor's next sample (GPS: within 125 ms).
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class FailureUnit(IntEnum):
    """MAVLink FAILURE_UNIT (MAV_CMD_INJECT_FAILURE param1)."""

    SENSOR_GYRO = 0
    SENSOR_ACCEL = 1
    SENSOR_MAG = 2
    SENSOR_BARO = 3
    SENSOR_GPS = 4
    SENSOR_OPTICAL_FLOW = 5
    SENSOR_VIO = 6
    SENSOR_DISTANCE_SENSOR = 7
    SENSOR_AIRSPEED = 8
    SYSTEM_BATTERY = 100
    SYSTEM_MOTOR = 101
    SYSTEM_SERVO = 102
    SYSTEM_AVOIDANCE = 103
    SYSTEM_RC_SIGNAL = 104
    SYSTEM_MAVLINK_SIGNAL = 105


class FailureType(IntEnum):
    """MAVLink FAILURE_TYPE (MAV_CMD_INJECT_FAILURE param2)."""

    OK = 0
    OFF = 1
    STUCK = 2
    GARBAGE = 3
    WRONG = 4
    SLOW = 5
    DELAYED = 6
    INTERMITTENT = 7


SENSOR_UNITS = (FailureUnit.SENSOR_GYRO, FailureUnit.SENSOR_ACCEL, FailureUnit.SENSOR_MAG,
                FailureUnit.SENSOR_BARO, FailureUnit.SENSOR_GPS)
_SENSOR_TYPES = frozenset({FailureType.OK, FailureType.OFF, FailureType.STUCK,
                           FailureType.GARBAGE, FailureType.WRONG})
# what this simulator implements; anything else is refused as UNSUPPORTED (as PX4 does)
SUPPORTED: dict[FailureUnit, frozenset[FailureType]] = {
    **{u: _SENSOR_TYPES for u in SENSOR_UNITS},
    FailureUnit.SYSTEM_MOTOR: frozenset({FailureType.OK, FailureType.OFF, FailureType.WRONG,
                                         FailureType.SLOW}),
    FailureUnit.SYSTEM_BATTERY: frozenset({FailureType.OK, FailureType.OFF, FailureType.WRONG}),
}

# the size of a WRONG reading (per axis) and the half-range of GARBAGE, per sensor
WRONG_OFFSET = {"gyro": 0.2, "accel": 2.0, "mag": 0.3, "baro": 100.0}   # rad/s, m/s^2, G, m
GARBAGE_RANGE = {"gyro": 8.0, "accel": 40.0, "mag": 1.0, "baro": 500.0}
GPS_GARBAGE_M = 500.0
GPS_WRONG_DEG = 1.0            # PX4's failureInjection.cpp: lat/lon + 1 deg, alt + 100 m
GPS_WRONG_ALT_M = 100.0
GPS_WRONG_VEL_NED_MPS = (5.0, -8.0, 2.0)
SENSOR_NAMES = {FailureUnit.SENSOR_GYRO: "gyro", FailureUnit.SENSOR_ACCEL: "accel",
                FailureUnit.SENSOR_MAG: "mag", FailureUnit.SENSOR_BARO: "baro",
                FailureUnit.SENSOR_GPS: "gps"}


class SensorFaults:
    """Failure type (FailureType) per sensor and vehicle; STUCK values; a seeded generator."""

    def __init__(self, n: int, seed: int) -> None:
        self.mode = {name: np.zeros(n, dtype=np.int64) for name in SENSOR_NAMES.values()}
        self.offset = {name: np.zeros(n) for name in SENSOR_NAMES.values()}
        self.held: dict[str, np.ndarray] = {}
        self.active = False            # any sensor of any vehicle not OK (cheap check per tick)
        self._rng = np.random.default_rng(np.random.SeedSequence([seed, 0xFA17]))

    def set(self, name: str, i: int, ftype: FailureType, value: float | None,
            current: dict[str, np.ndarray]) -> None:
        """Vehicle i's sensor `name` fails as ftype from its next sample on (OK clears it);
        `current` holds the sensor's arrays now (frozen if STUCK)."""
        self.mode[name][i] = int(ftype)
        if ftype is FailureType.WRONG:
            self.offset[name][i] = WRONG_OFFSET.get(name, 0.0) if value is None else value
        if ftype is FailureType.STUCK:
            for key, arr in current.items():
                held = self.held.setdefault(key, np.zeros_like(arr))
                held[i] = arr[i]
        self.active = any(m.any() for m in self.mode.values())

    def faulty(self, name: str) -> np.ndarray:
        """Vehicles whose sensor `name` is not OK (bool mask)."""
        return self.mode[name] != FailureType.OK

    def apply(self, name: str, values: np.ndarray, key: str | None = None) -> None:
        """Apply sensor `name`'s failures to its fresh sample `values` (rows per vehicle), in
        place; `key` names the held array for STUCK (default: the sensor name)."""
        mode = self.mode[name]
        for i in np.flatnonzero(mode):
            t = mode[i]
            if t == FailureType.OFF:
                values[i] = 0.0
            elif t == FailureType.STUCK:
                values[i] = self.held[key or name][i]
            elif t == FailureType.GARBAGE:
                r = GARBAGE_RANGE[name]
                values[i] = self._rng.uniform(-r, r, np.shape(values[i]))
            elif t == FailureType.WRONG:
                values[i] = values[i] + self.offset[name][i]

    def gps_garbage(self) -> np.ndarray:
        """A random position error (m, NED) for a GARBAGE GPS."""
        return self._rng.uniform(-GPS_GARBAGE_M, GPS_GARBAGE_M, 3)
