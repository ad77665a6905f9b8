"""Battery of N vehicles: charge used from the rotors' power, voltage sagging under load."""

from __future__ import annotations

import numpy as np
from numba import njit

CELL_FULL_V = 4.2
CELL_EMPTY_V = 3.5
PROPULSION_EFFICIENCY = 0.7
AVIONICS_W = 5.0


class Battery:
    """Open-circuit voltage linear in the state of charge, minus I R under load."""

    def __init__(self, cells: np.ndarray, capacity_mah: np.ndarray,
                 resistance_ohm: np.ndarray) -> None:
        self.cells = cells.astype(float)
        self.capacity_mah = capacity_mah.astype(float)
        self.resistance_ohm = resistance_ohm.astype(float)
        n = len(cells)
        self.consumed_mah = np.zeros(n)
        self.current_a = np.zeros(n)
        self.voltage_v = self.cells * CELL_FULL_V
        # injected failure: the pack behaves (voltage, remaining) as if charged this much at
        # most (0: empty); NaN: healthy
        self.soc_fault = np.full(n, np.nan)

    @property
    def remaining(self) -> np.ndarray:
        """State of charge, 0..1 (an injected failure caps it); a new array."""
        out = np.empty_like(self.consumed_mah)
        _remaining(self.consumed_mah, self.capacity_mah, self.soc_fault, out)
        return out

    def remaining_of(self, i: int) -> float:
        """Vehicle i's state of charge, 0..1 (with an injected failure's cap), for one vehicle
        without touching the others' arrays."""
        soc = min(1.0, max(0.0, 1.0 - float(self.consumed_mah[i]) / float(self.capacity_mah[i])))
        fault = float(self.soc_fault[i])
        return fault if fault < soc else soc   # NaN (healthy) compares False

    def update(self, dt_s: float, rotor_speed_radps: np.ndarray, cm: np.ndarray,
               armed: np.ndarray) -> None:
        """Draw the rotors' shaft power (sum cM Omega^3) plus avionics for dt_s."""
        _discharge(dt_s, rotor_speed_radps, cm, armed, self.cells, self.capacity_mah,
                   self.resistance_ohm, self.consumed_mah, self.current_a, self.voltage_v,
                   self.soc_fault)


@njit(cache=True)
def _remaining(consumed, capacity, soc_fault, out):
    # compiled: np.clip/np.fmin on a handful of vehicles cost ~5 us per telemetry tick
    for i in range(consumed.shape[0]):
        soc = min(1.0, max(0.0, 1.0 - consumed[i] / capacity[i]))
        out[i] = soc_fault[i] if soc_fault[i] < soc else soc   # NaN (healthy) compares False


@njit(cache=True)
def _discharge(dt_s, speed, cm, armed, cells, capacity, resistance, consumed, current, voltage,
               soc_fault):
    for i in range(speed.shape[0]):
        shaft = 0.0
        for k in range(speed.shape[1]):
            shaft += speed[i, k] ** 3
        power = cm[i] * shaft / PROPULSION_EFFICIENCY + (AVIONICS_W if armed[i] else 0.0)
        soc = min(1.0, max(0.0, 1.0 - consumed[i] / capacity[i]))
        if soc_fault[i] < soc:  # False for NaN (healthy)
            soc = soc_fault[i]
        ocv = cells[i] * (CELL_EMPTY_V + (CELL_FULL_V - CELL_EMPTY_V) * soc)
        current[i] = power / max(ocv, 1e-3)
        voltage[i] = ocv - current[i] * resistance[i]
        consumed[i] += current[i] * dt_s / 3.6
