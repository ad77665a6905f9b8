"""A ULog (ours or PX4's) -> the data a picture is drawn from: the local position track,
attitude, body rates, actuator outputs, battery and the nav_state bands, read with pyulog."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sitl.output.flightlog import FlightData

# PX4 vehicle_status.nav_state -> the names of the mode bands
NAV_STATE_NAMES = {1: "Altitude", 2: "Position", 3: "Mission", 4: "Hold", 5: "Return",
                   10: "Acro", 14: "Offboard", 15: "Stabilized", 17: "Takeoff", 18: "Land",
                   19: "Follow", 21: "Orbit"}
TOPICS = ["vehicle_local_position", "vehicle_attitude", "vehicle_angular_velocity",
          "actuator_outputs", "battery_status", "vehicle_status"]


def _euler(q: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (rad) of (N, 4) quaternions w, x, y, z (FRD to NED)."""
    w, x, y, z = q.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.column_stack((roll, pitch, yaw))


def _modes(t_s: np.ndarray, nav: np.ndarray) -> list[tuple[float, str]]:
    modes: list[tuple[float, str]] = []
    for t, n in zip(t_s, nav):
        name = NAV_STATE_NAMES.get(int(n), "?")
        if not modes or modes[-1][1] != name:
            modes.append((float(t), name))
    return modes


def from_ulog(path: str | Path) -> FlightData:
    """A ULog's flight; ValueError when it has no vehicle_local_position."""
    from sitl.extras import require

    pyulog = require("pyulog", "plot", "reading a ULog")
    try:
        log = pyulog.ULog(str(path), TOPICS)
    except Exception as exc:   # pyulog's own errors (a bad header, a cut file, ...)
        raise ValueError(f"{path}: not a readable ULog ({type(exc).__name__}: {exc})") from None
    data = {d.name: d.data for d in log.data_list if d.multi_id == 0}
    if "vehicle_local_position" not in data:
        raise ValueError(f"{path}: no vehicle_local_position in this log")

    def t(d: dict) -> np.ndarray:
        return d["timestamp"] * 1e-6

    def cols(d: dict, names: list[str]) -> np.ndarray:
        return np.column_stack([t(d)] + [d[n] for n in names])

    pos = data["vehicle_local_position"]
    track = cols(pos, ["x", "y", "z"])
    velocity = cols(pos, ["vx", "vy", "vz"])
    att = data.get("vehicle_attitude")
    attitude = None if att is None else np.column_stack(
        (t(att), _euler(np.column_stack([att[f"q[{k}]"] for k in range(4)]))))
    rate = data.get("vehicle_angular_velocity")
    rates = None if rate is None else cols(rate, ["xyz[0]", "xyz[1]", "xyz[2]"])
    out = data.get("actuator_outputs")
    rotors = None
    if out is not None:
        n = int(out["noutputs"].max()) if len(out["noutputs"]) else 0
        rotors = cols(out, [f"output[{k}]" for k in range(min(n, 16))]) if n else None
    bat = data.get("battery_status")
    battery = None if bat is None else np.column_stack((t(bat), bat["remaining"] * 100.0))
    status = data.get("vehicle_status")
    modes = [] if status is None else _modes(t(status), status["nav_state"])
    return FlightData(str(path), track, attitude, velocity, rates, rotors, "PWM us", battery,
                      modes)
