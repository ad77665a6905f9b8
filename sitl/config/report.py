"""`sitl check-config`: validate a vehicle or scenario file and show its resolved values."""

from __future__ import annotations

import math
from pathlib import Path

from sitl.config.loader import read_toml, load_scenario, load_vehicle
from sitl.config.schema import VehicleConfig
from sitl.config.model import build_vehicle_model


def _vehicle_lines(cfg: VehicleConfig) -> list[str]:
    m = build_vehicle_model(cfg)
    r = cfg.rotors
    lines = [
        f"vehicle {cfg.name}",
        f"  mass                 {cfg.mass:g} kg",
        f"  gravity              {cfg.gravity:g} m/s^2",
        f"  inertia              Ixx {cfg.inertia[0]:g}, Iyy {cfg.inertia[1]:g}, "
        f"Izz {cfg.inertia[2]:g} kg m^2",
        f"  rotor layout         {r.layout}" + (f", arm {r.arm_length:g} m" if r.arm_length else ""),
        f"  thrust coefficient   {r.thrust_coefficient:g} N/(rad/s)^2",
        f"  torque coefficient   {r.torque_coefficient:g} N m/(rad/s)^2",
        f"  gyro inertia J_RP    {r.gyro_inertia:g} kg m^2",
        f"  rotor speeds         idle {m.idle_speed_radps:.1f}, hover {m.hover_speed_radps:.3f}, "
        f"max {m.max_speed_radps:.1f} rad/s",
        f"  maximum thrust       {m.max_thrust_n:.2f} N (thrust/weight {r.thrust_to_weight:g})",
        f"  battery              {cfg.battery.cells} cells, {cfg.battery.capacity_mah:g} mAh, "
        f"{cfg.battery.resistance_ohm:g} ohm",
    ]
    for k, rot in enumerate(m.rotors, start=1):
        bearing = math.degrees(math.atan2(rot.y_frd_m, rot.x_frd_m))
        spin = "ccw" if rot.spin > 0 else "cw"
        lines.append(f"  rotor {k}              x {rot.x_frd_m:+.4f} m, y {rot.y_frd_m:+.4f} m "
                     f"(bearing {bearing:+.0f} deg), {spin}")
    return lines


def describe(path: str | Path) -> list[str]:
    """Resolved values of a valid vehicle or scenario file (ConfigError if it is not valid)."""
    p = Path(path)
    data = read_toml(p)
    if not any(key in data for key in ("vehicle", "vehicles", "run")):
        return [f"{p}: valid vehicle file", *_vehicle_lines(load_vehicle(p))]
    sc = load_scenario(p)
    c = sc.config
    ini, run = c.initial, c.run
    kind = "open loop ([input])" if c.input is not None else \
        f"closed loop ({len(c.setpoints)} setpoints)"
    lines = [
        f"{p}: valid scenario, {kind}",
        f"  vehicle file         {sc.vehicle_path}",
        f"  seed                 {c.seed}",
        f"  initial position     {ini.position} m NED",
        f"  initial velocity     {ini.velocity} m/s NED",
        f"  initial euler        {ini.euler} rad (roll, pitch, yaw)",
        f"  initial body rates   {ini.body_rates} rad/s FRD" + (", armed" if ini.armed else ""),
        f"  run                  {run.duration:g} s, dt {run.dt:g} s "
        f"({int(round(run.duration / run.dt))} steps), {run.integrator}, ground "
        f"{'on' if run.ground else 'off'}, control {run.control_rate:g} Hz",
        f"  home                 {c.home.latitude:.7f}, {c.home.longitude:.7f}, "
        f"{c.home.altitude:g} m AMSL",
        f"  sensor noise         {'on' if c.sensors.noise else 'off'}",
    ]
    if c.mission is not None:
        lines.append(f"  mission plan         {p.parent / c.mission}")
    if c.input is not None:
        lines.append(f"  rotor speeds         {c.input.rotor_speeds} rad/s")
    for name, value in c.params.items():
        lines.append(f"  param {name:<14} {value:g}")
    for d in c.disturbances:
        lines.append(f"  disturbance          {d.start:g}-{d.end:g} s: force {d.force} N, "
                     f"moment {d.moment} N m ({d.frame})")
    for k, (entry, (_, vpath)) in enumerate(zip(c.vehicles, sc.fleet)):
        inst = entry.instance if entry.instance is not None else k
        start = f"{entry.position} m NED" if entry.position is not None else "grid spot"
        lines.append(f"  vehicle {k:<12} instance {inst} (sysid {inst + 1}), {vpath.name}, "
                     f"start {start}, yaw {entry.yaw:g} rad")
    return lines + _vehicle_lines(sc.vehicle)
