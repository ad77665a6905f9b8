"""The physical model of a validated vehicle file (physics knows nothing of files)."""

from __future__ import annotations

import math

from sitl.config.schema import VehicleConfig
from sitl.physics.layout import (
    CCW, CW, Rotor, allocation_matrix, gyro_coefficients, mixing_matrix, preset_rotors,
)
from sitl.physics.model import VehicleModel


def build_vehicle_model(cfg: VehicleConfig) -> VehicleModel:
    """The physical model of a validated vehicle config."""
    rc = cfg.rotors
    if rc.preset is not None:
        assert rc.arm_length is not None
        rotors = preset_rotors(rc.preset, rc.arm_length)
    else:
        assert rc.custom is not None
        rotors = tuple(Rotor(r.x, r.y, CCW if r.spin == "ccw" else CW) for r in rc.custom)
    alloc = allocation_matrix(rotors, rc.thrust_coefficient, rc.torque_coefficient)
    n = len(rotors)
    max_speed = math.sqrt(rc.thrust_to_weight * cfg.mass * cfg.gravity / (n * rc.thrust_coefficient))
    return VehicleModel(
        name=cfg.name, mass_kg=cfg.mass, gravity_mps2=cfg.gravity,
        inertia_kgm2=(cfg.inertia[0], cfg.inertia[1], cfg.inertia[2]),
        rotors=rotors, ct=rc.thrust_coefficient, cm=rc.torque_coefficient,
        jrp_kgm2=rc.gyro_inertia, idle_speed_radps=min(rc.idle_speed, max_speed),
        max_speed_radps=max_speed, alloc=alloc, gyro=gyro_coefficients(rotors),
        mix=mixing_matrix(alloc), battery_cells=cfg.battery.cells,
        battery_capacity_mah=cfg.battery.capacity_mah,
        battery_resistance_ohm=cfg.battery.resistance_ohm,
        drag_coefficient=cfg.drag_coefficient,
    )
