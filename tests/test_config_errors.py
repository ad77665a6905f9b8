"""Bad configs: one line naming the file, the key and what is allowed; exit code 2; no traceback.

Every case runs the real command line, `python -m sitl simulate BAD.toml`, in a subprocess.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from reference_model import REPO, VEHICLES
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


def test_the_shipped_configs_are_valid():
    load_scenario(REPO / "configs" / "scenarios" / "seed_hover.toml")
    for f in VEHICLES.glob("*.toml"):
        load_vehicle(f)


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
