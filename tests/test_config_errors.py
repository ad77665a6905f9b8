"""Bad configs: one line naming the file, the key and what is allowed; exit code 2; no traceback.

Every case runs the real command line, `python -m sitl simulate BAD.toml`, in a subprocess.
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from reference_model import (
    CM, CT, D, GRAVITY, HOVER_SPEED, INERTIA, JRP, MASS, REPO, VEHICLES,
)
from sitl.config import ConfigError, load_scenario, load_vehicle

SCENARIO = """\
vehicle = "vehicle.toml"
[initial]
position = [0.0, 0.0, -1.0]
velocity = [0.0, 0.0, 0.0]
euler = [0.0, 0.0, 0.0]
body_rates = [0.0, 0.0, 0.5]
[input]
rotor_speeds = [557.142, 557.142, 557.142, 557.142]
[run]
duration = 1.0
dt = 0.001
integrator = "document"
ground = false
"""
VEHICLE = (VEHICLES / "seed_x.toml").read_text()


def _edit(text: str, old: str, new: str) -> str:
    assert text.count(old) == 1, old
    return text.replace(old, new)


# name -> (scenario text, vehicle text, file at fault, key, words that say what is allowed)
CASES = {
    "missing_key": (_edit(SCENARIO, "duration = 1.0\n", ""), VEHICLE, "scenario",
                    "run.duration", ["missing", "number > 0"]),
    "unknown_key": (_edit(SCENARIO, "dt = 0.001\n", "dt = 0.001\nspeed = 3.0\n"), VEHICLE,
                    "scenario", "run.speed",
                    ["unknown key; allowed keys: ", "control_rate", "dt", "duration",
                     "ground", "integrator"]),
    "unknown_vehicle_key": (SCENARIO, _edit(VEHICLE, "idle_speed =", "idle = 1.0\nidle_speed ="),
                            "vehicle", "rotors.idle", ["unknown key", "idle_speed"]),
    "wrong_type": (_edit(SCENARIO, "dt = 0.001", 'dt = "fast"'), VEHICLE, "scenario", "run.dt",
                   ["number", "'fast'"]),
    "wrong_type_vector_item": (_edit(SCENARIO, "[0.0, 0.0, 0.5]", '[0.0, "x", 0.5]'), VEHICLE,
                               "scenario", "initial.body_rates[1]", ["number"]),
    "zero_mass": (SCENARIO, _edit(VEHICLE, "mass = 1.4 ", "mass = 0.0 "), "vehicle", "mass",
                  ["greater than 0"]),
    "negative_mass": (SCENARIO, _edit(VEHICLE, "mass = 1.4 ", "mass = -1.4 "), "vehicle", "mass",
                      ["greater than 0"]),
    "zero_inertia": (SCENARIO, _edit(VEHICLE, "0.0219, 0.0366]", "0.0, 0.0366]"), "vehicle",
                     "inertia[1]", ["greater than 0"]),
    "negative_inertia": (SCENARIO, _edit(VEHICLE, "0.0219, 0.0366]", "0.0219, -0.0366]"),
                         "vehicle", "inertia[2]", ["greater than 0"]),
    "dt_not_dividing": (_edit(SCENARIO, "dt = 0.001", "dt = 0.003"), VEHICLE, "scenario",
                        "run.dt", ["must divide", "duration"]),
    "short_vector": (_edit(SCENARIO, "position = [0.0, 0.0, -1.0]", "position = [0.0, -1.0]"),
                     VEHICLE, "scenario", "initial.position", ["exactly 3", "got 2"]),
    "long_vector": (_edit(SCENARIO, "velocity = [0.0, 0.0, 0.0]", "velocity = [0.0, 0.0, 0.0, 1.0]"),
                    VEHICLE, "scenario", "initial.velocity", ["exactly 3", "got 4"]),
    "rotor_speeds_count": (_edit(SCENARIO, "[557.142, 557.142, 557.142, 557.142]",
                                 "[557.142, 557.142, 557.142]"), VEHICLE, "scenario",
                           "input.rotor_speeds", ["exactly 4", "got 3"]),
    "unknown_integrator": (_edit(SCENARIO, '"document"', '"euler"'), VEHICLE, "scenario",
                           "run.integrator", ["'document'", "'rk4'", "'euler'"]),
    "unknown_layout": (SCENARIO, _edit(VEHICLE, 'layout = "x"', 'layout = "h"'), "vehicle",
                       "rotors.layout", ["'x'", "'plus'", "'plus_doc002'", "'custom'"]),
    "bad_toml": (_edit(SCENARIO, "dt = 0.001", "dt = = 0.001"), VEHICLE, "scenario", None,
                 ["not valid TOML", "line 11"]),
    "missing_vehicle_file": (_edit(SCENARIO, '"vehicle.toml"', '"nowhere.toml"'), VEHICLE,
                             "scenario", "vehicle", ["not found", "nowhere.toml"]),
}


def _write(tmp_path: Path, scenario: str, vehicle: str) -> Path:
    (tmp_path / "vehicle.toml").write_text(vehicle)
    path = tmp_path / "bad.toml"
    path.write_text(scenario)
    return path


def _sitl(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sitl", *args], cwd=cwd, capture_output=True,
                          text=True)


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_bad_config_gives_one_clear_line_and_exit_code_2(tmp_path, case):
    scenario, vehicle, at_fault, key, allowed = CASES[case]
    path = _write(tmp_path, scenario, vehicle)
    proc = _sitl("simulate", str(path), "--out", str(tmp_path / "out.csv"), cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    msg = lines[0]
    assert msg.startswith("sitl: error: ")
    fault = path if at_fault == "scenario" else tmp_path / "vehicle.toml"
    assert str(fault.resolve()) in msg or str(fault) in msg, msg
    if key is not None:
        assert f"key '{key}'" in msg, msg
    for words in allowed:
        assert words in msg, (words, msg)
    assert not (tmp_path / "out.csv").exists()      # nothing was run


SCENARIOS = REPO / "configs" / "scenarios"
PRESETS = REPO / "sitl" / "presets"
# the documents' vehicle (reference_model): layout and gyroscopic inertia per file
SHIPPED_VEHICLES = {"seed_x": ("x", JRP), "seed_plus": ("plus", JRP),
                    "seed_plus_doc002": ("plus_doc002", 0.0)}


def _kinds(setpoints) -> list[tuple[float, str, int | None]]:
    return [(sp.t, sp.kind, sp.vehicle) for sp in setpoints]


def test_the_shipped_configs_are_valid():
    """Every shipped vehicle (configs/ and the package's presets) and scenario loads, and says
    what its comments promise: the documents' constants, the documents' hover case, the
    swarm, the flight plan, the wind and faults."""
    assert {f.stem for f in VEHICLES.glob("*.toml")} == set(SHIPPED_VEHICLES)
    assert {f.stem for f in PRESETS.glob("*.toml")} == set(SHIPPED_VEHICLES)
    for stem, (layout, jrp) in SHIPPED_VEHICLES.items():
        v = load_vehicle(VEHICLES / f"{stem}.toml")
        assert load_vehicle(PRESETS / f"{stem}.toml") == v       # the package ships the same
        assert (v.name, v.mass, v.gravity, v.inertia) == (stem, MASS, GRAVITY, list(INERTIA))
        r = v.rotors
        assert (r.layout, r.arm_length, r.thrust_coefficient, r.gyro_inertia) == (layout, D, CT,
                                                                                  jrp)
        assert abs(r.torque_coefficient - CM) < 1e-12           # cM = 2 x 1.779e-7
        assert (r.idle_speed, r.thrust_to_weight, r.custom) == (100.0, 2.0, None)

    assert {f.stem for f in SCENARIOS.glob("*.toml")} == {
        "seed_hover", "swarm4", "takeoff_hold_land", "wind_faults", "plan_mission"}
    hover = load_scenario(SCENARIOS / "seed_hover.toml")
    c = hover.config
    assert hover.vehicle_path == VEHICLES / "seed_x.toml" and hover.vehicle.name == "seed_x"
    assert (c.initial.position, c.initial.velocity, c.initial.euler, c.initial.body_rates) == (
        [0.0, 0.0, -1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.5])
    assert c.input is not None and len(c.input.rotor_speeds) == 4
    assert all(abs(w - HOVER_SPEED) < 1e-3 for w in c.input.rotor_speeds)   # the hover speed
    assert (c.run.duration, c.run.dt, c.run.integrator, c.run.ground) == (10.0, 0.001,
                                                                           "document", False)
    assert c.setpoints == [] and c.vehicles == [] and c.faults == [] and c.wind is None

    swarm = load_scenario(SCENARIOS / "swarm4.toml")
    c = swarm.config
    assert [(e.position, e.yaw, e.instance) for e in c.vehicles] == [
        (None, 0.0, None), ([0.0, 4.0, 0.0], 0.0, None), ([4.0, 0.0, 0.0], 1.5708, None),
        ([4.0, 4.0, 0.0], 0.0, None)]
    assert [(v.name, p) for v, p in swarm.fleet] == [
        ("seed_x", VEHICLES / "seed_x.toml")] * 3 + [("seed_plus", VEHICLES / "seed_plus.toml")]
    assert c.seed == 1 and _kinds(c.setpoints) == [(1.0, "arm", None), (1.5, "takeoff", None),
                                                   (8.0, "goto", 3)]
    assert c.setpoints[1].altitude == 5.0 and c.setpoints[2].position == [0.0, 0.0, -8.0]

    plan = load_scenario(SCENARIOS / "takeoff_hold_land.toml")
    c = plan.config
    assert plan.vehicle.name == "seed_x" and c.initial.position == [0.0, 0.0, 0.0]
    assert (c.run.duration, c.run.dt, c.run.integrator, c.run.ground, c.run.control_rate) == (
        45.0, 0.001, "rk4", True, 250.0)
    assert _kinds(c.setpoints) == [(0.0, "arm", None), (0.5, "takeoff", None),
                                   (10.0, "goto", None), (18.0, "goto", None),
                                   (24.0, "land", None)]
    assert c.setpoints[1].altitude == 10.0
    assert c.setpoints[2].position == c.setpoints[3].position == [10.0, 0.0, -10.0]
    assert c.setpoints[2].yaw is None and abs(c.setpoints[3].yaw - math.pi / 2) < 1e-6

    windy = load_scenario(SCENARIOS / "wind_faults.toml")
    c = windy.config
    assert c.initial.position == [0.0, 0.0, -10.0] and c.initial.armed and c.run.ground
    assert c.wind is not None
    assert (c.wind.mean, c.wind.turbulence, c.wind.turbulence_length) == ([4.0, 1.0, 0.0], 0.8,
                                                                           50.0)
    assert [(g.start, g.duration, g.velocity) for g in c.wind.gusts] == [(5.0, 3.0,
                                                                          [0.0, 5.0, 0.0])]
    assert [(d.start, d.force, d.frame) for d in c.disturbances] == [(8.0, [0.0, 0.0, 2.94],
                                                                      "world")]
    assert abs(c.disturbances[0].force[2] - 0.3 * GRAVITY) < 1e-9   # a 0.3 kg payload
    assert [(f.t, f.kind, f.target, f.instance) for f in c.faults] == [
        (15.0, "off", "gps", 0), (25.0, "off", "motor", 1)]
    assert _kinds(c.setpoints) == [(0.0, "hold", None)]

    flown = load_scenario(SCENARIOS / "plan_mission.toml")
    c = flown.config
    assert c.mission == "../missions/five_waypoints.plan" and c.initial.position == [0.0] * 3
    assert _kinds(c.setpoints) == [(0.0, "arm", None), (0.5, "mission", None)]


def test_missing_scenario_file(tmp_path):
    proc = _sitl("simulate", "no_such_file.toml", cwd=tmp_path)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert re.fullmatch(r"sitl: error: no_such_file\.toml: file not found\n", proc.stderr)


@pytest.mark.parametrize("case", ["missing_key", "zero_mass", "dt_not_dividing"])
def test_loader_raises_config_error_with_file_and_key(tmp_path, case):
    scenario, vehicle, at_fault, key, _allowed = CASES[case]
    path = _write(tmp_path, scenario, vehicle)
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    assert info.value.key == key
    assert Path(info.value.path).name == ("bad.toml" if at_fault == "scenario" else "vehicle.toml")


def test_a_valid_copy_runs(tmp_path):
    """The template itself is fine: the failures above come from the one edit each makes."""
    path = _write(tmp_path, SCENARIO, VEHICLE)
    shutil.copy(path, tmp_path / "good.toml")
    proc = _sitl("simulate", "good.toml", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
