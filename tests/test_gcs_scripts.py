"""Every example in gcs_scripts/ runs, as a user runs it, against a live vehicle."""

from __future__ import annotations

import subprocess
import sys

import pytest

from live_vehicle import ROOT, live_vehicle

SCRIPTS = {
    "mavsdk_takeoff_land.py": ("mavsdk", "Landed and disarmed"),
    "mavsdk_telemetry.py": ("mavsdk", "V "),
    "mavsdk_goto.py": ("mavsdk", "Back home and disarmed"),
    "pymavlink_arm_takeoff_land.py": ("pymavlink", "Landed and disarmed"),
    "pymavlink_param_dump.py": ("pymavlink", "MIS_TAKEOFF_ALT"),
    "mavsdk_offboard_position_ned.py": ("mavsdk", "Stopping offboard"),
    "mavsdk_offboard_velocity_body.py": ("mavsdk", "Right at 2 m/s"),
    "mavsdk_offboard_attitude.py": ("mavsdk", "Yaw rate"),
    "mavsdk_mission.py": ("mavsdk", "Landed at home"),
    "pymavlink_mission_upload.py": ("pymavlink", "Cleared"),
    "mavsdk_orbit.py": ("mavsdk", "Orbit done"),
    "mavsdk_manual_control.py": ("mavsdk", "Manual flight done"),
    "mavsdk_follow_me.py": ("mavsdk", "Follow me done"),
}


# scripts that need more than one MAVLink vehicle, run by their own tests
COVERED_ELSEWHERE = {"zenoh_monitor.py": "test_zenoh_vehicle.py"}


def test_every_script_is_covered():
    shipped = {p.name for p in (ROOT / "gcs_scripts").glob("*.py") if not p.name.startswith("_")}
    assert shipped == set(SCRIPTS) | set(COVERED_ELSEWHERE)
    for script, test_file in COVERED_ELSEWHERE.items():
        assert script in (ROOT / "tests" / test_file).read_text()


@pytest.mark.parametrize("script", sorted(SCRIPTS))
def test_script_runs_against_a_live_vehicle(script):
    client, expected = SCRIPTS[script]
    with live_vehicle(speed_factor=5.0) as v:
        address = v.mavsdk_address if client == "mavsdk" else v.pymavlink_address
        res = subprocess.run([sys.executable, str(ROOT / "gcs_scripts" / script), address],
                             capture_output=True, text=True, timeout=180, cwd=ROOT)
        assert res.returncode == 0, res.stdout + res.stderr
        assert expected in res.stdout
