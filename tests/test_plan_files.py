""".plan files read into the mission protocol's items; a bad file is one error line naming the
file and the item (exit 2, no traceback) and nothing of it is applied; the Python API, the
scenario key, `sitl plot --plan` and the pytest plugin's --sitl-mission."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import HOME
from live_vehicle import ROOT, free_udp_ports
from sitl.api import Sim
from sitl.autopilot import mission as ms
from sitl.autopilot.commands import StartMission
from sitl.autopilot.modes import FlightMode
from sitl.autopilot.plan_file import parse_plan, read_plan
from sitl.config.errors import ConfigError

PLAN = ROOT / "configs" / "missions" / "five_waypoints.plan"


def _plan() -> dict:
    return json.loads(PLAN.read_text())


def _write(tmp_path: Path, plan: dict | str, name: str = "bad.plan") -> Path:
    p = tmp_path / name
    p.write_text(plan if isinstance(plan, str) else json.dumps(plan))
    return p


def test_the_plan_becomes_the_items_an_upload_would_store():
    plan = read_plan(PLAN)
    assert [it.command for it in plan.mission] == [ms.NAV_TAKEOFF] + [ms.NAV_WAYPOINT] * 5 + \
        [ms.NAV_LAND]
    assert [it.seq for it in plan.mission] == list(range(7))
    assert all(it.frame == ms.FRAME_GLOBAL_RELATIVE_ALT and it.mission_type == 0
               for it in plan.mission)
    assert math.isnan(plan.mission[1].param4)          # params null -> NaN (yaw: keep)
    assert plan.mission[1].z == 10.0
    assert [it.command for it in plan.fence] == [5001] * 4 and plan.fence[0].param1 == 4.0
    assert all(it.mission_type == 1 for it in plan.fence)
    assert [it.command for it in plan.rally] == [ms.NAV_RALLY_POINT] * 2
    assert all(it.mission_type == 2 and it.z == 10.0 for it in plan.rally)
    assert all(it.autocontinue == 0 for it in plan.fence + plan.rally)   # as QGC sends them
    assert plan.planned_home == HOME


def test_fence_circles_and_breach_return_follow_the_polygons():
    raw = _plan()
    raw["geoFence"]["circles"] = [{"circle": {"center": [47.3978, 8.5456], "radius": 25.5},
                                   "inclusion": False, "version": 1}]
    raw["geoFence"]["breachReturn"] = [47.3979, 8.5457, 12.0]
    fence = parse_plan(json.dumps(raw)).fence
    assert [it.command for it in fence] == [5001] * 4 + [5004, 5000]
    assert (fence[4].param1, fence[4].x, fence[4].y) == (25.5, 473978000, 85456000)
    assert (fence[5].frame, fence[5].z) == (ms.FRAME_GLOBAL_RELATIVE_ALT, 12.0)
    assert [it.seq for it in fence] == list(range(6))


def _mutate(plan: dict, where: str, value) -> dict:
    """plan with the value at a dotted path (list indices as numbers) replaced."""
    *parents, last = where.split(".")
    obj = plan
    for key in parents:
        obj = obj[int(key)] if isinstance(obj, list) else obj[key]
    obj[int(last) if isinstance(obj, list) else last] = value
    return plan


BAD = {
    "waypoint_without_altitude": ("mission.items.2.params.6", None,
                                  "mission.items[2]", "INVALID_PARAM7"),
    "waypoint_in_local_frame": ("mission.items.1.frame", 1, "mission.items[1]",
                                "UNSUPPORTED_FRAME"),
    "latitude_beyond_90": ("mission.items.3.params.4", 91.0, "mission.items[3]",
                           "INVALID_PARAM5_X"),
    "latitude_beyond_180": ("mission.items.3.params.4", 1e300, "mission.items[3]",
                            "params[4]"),
    "param_a_string": ("mission.items.4.params.0", "5", "mission.items[4]", "params[0]"),
    "command_a_float": ("mission.items.0.command", 22.5, "mission.items[0]", "command"),
    "complex_item": ("mission.items.5", {"type": "ComplexItem", "complexItemType": "survey"},
                     "mission.items[5]", "ComplexItem ('survey') is not supported"),
    "fence_of_two_vertices": ("geoFence.polygons.0.polygon", [[47.39, 8.54], [47.4, 8.55]],
                              "geoFence.polygons[0]", "at least 3 vertices"),
    "fence_vertex_nan": ("geoFence.polygons.0.polygon.1.0", "NaN", "geoFence.polygons[0]",
                         "latitude"),
    "circle_radius_zero": ("geoFence.circles", [{"circle": {"center": [47.39, 8.54],
                                                             "radius": 0}, "inclusion": True,
                                                  "version": 1}],
                           "geoFence.circles[0]", "radius"),
    "rally_point_of_two": ("rallyPoints.points.1", [47.39, 8.54], "rallyPoints.points[1]",
                           "[latitude, longitude, altitude]"),
    "breach_return_of_two": ("geoFence.breachReturn", [47.39, 8.54], "geoFence.breachReturn",
                             "[latitude, longitude, altitude]"),
    "old_mission_version": ("mission.version", 1, "mission.version", "resave the plan"),
    "wrong_file_type": ("fileType", "Mission", None, "fileType must be one of Plan"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_plan_is_one_error_naming_the_file_and_the_item(tmp_path, case):
    where, value, key, words = BAD[case]
    path = _write(tmp_path, _mutate(_plan(), where, value))
    with pytest.raises(ConfigError) as info:
        read_plan(path)
    err = info.value
    assert err.path == str(path) and err.key == key, str(err)
    assert words in err.problem, str(err)
    assert "\n" not in str(err)


def test_undecodable_and_oversized_plans_are_refused_before_any_item(tmp_path):
    for text, words in (("{not json", "not JSON"), ("[" * 50 + "]" * 50, "nested deeper"),
                        (b"\xff\xfe".decode("latin-1"), "not JSON")):
        with pytest.raises(ConfigError, match=words):
            parse_plan(text, "x.plan")
    too_many = _plan()
    too_many["mission"]["items"] = too_many["mission"]["items"][1:2] * (ms.MAX_ITEMS + 1)
    with pytest.raises(ConfigError, match=rf"'mission.items'.*at most {ms.MAX_ITEMS}"):
        parse_plan(json.dumps(too_many), "x.plan")
    with pytest.raises(ConfigError, match="cannot be read"):
        read_plan(tmp_path / "missing.plan")


def _sitl(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sitl", *args], capture_output=True,
                          text=True, timeout=120)


def test_cli_refuses_a_bad_plan_with_one_line_and_exit_2(tmp_path):
    bad = _write(tmp_path, _mutate(_plan(), "mission.items.2.params.6", None))
    scenario = tmp_path / "s.toml"
    scenario.write_text(SCENARIO_OF.format(vehicle=ROOT / "configs/vehicles/seed_x.toml",
                                           plan=bad.name))
    csv = tmp_path / "flight.csv"
    csv.write_text("t,x,y,z\n0,0,0,0\n1,1,0,-1\n")
    api, api_local, gcs, gcs_local = free_udp_ports(4)
    ports = ("--api-port-base", str(api), "--api-local-base", str(api_local), "--gcs-port",
             str(gcs), "--gcs-local-base", str(gcs_local))
    for args in (("run", "--mission", str(bad), "--free-run", "--duration", "1", *ports),
                 ("simulate", str(scenario)), ("check-config", str(scenario)),
                 ("plot", str(csv), "--plan", str(bad))):
        done = _sitl(*args)
        assert done.returncode == 2, (args, done.stderr)
        lines = [ln for ln in done.stderr.strip().splitlines() if not ln.startswith("hint:")]
        assert len(lines) == 1 and "Traceback" not in done.stderr, done.stderr
        assert done.stdout == ""
        assert lines[0] == f"sitl: error: {bad}: key 'mission.items[2]': command 16 in frame " \
            "3 is refused by the vehicle (INVALID_PARAM7)", lines[0]


SCENARIO_OF = """vehicle = "{vehicle}"
mission = "{plan}"
[run]
duration = 30.0
[[setpoints]]
t = 0.0
kind = "arm"
[[setpoints]]
t = 0.2
kind = "mission"
"""


def test_api_flies_a_plan_and_a_bad_one_replaces_nothing(tmp_path):
    sim = Sim(mission=PLAN)
    v = sim.vehicle(0)
    plan = v.port.plan
    assert [len(plan.items[t]) for t in (0, 1, 2)] == [7, 4, 2]
    before = {t: list(items) for t, items in plan.items.items()}
    bad = _write(tmp_path, _mutate(_plan(), "rallyPoints.points.1", [1.0, 2.0]))
    with pytest.raises(ConfigError, match=r"rallyPoints.points\[1\]"):
        v.load_plan(bad)
    assert plan.items == before            # not half applied: mission and fence kept too
    with pytest.raises(ConfigError):
        Sim(mission=bad)
    from sitl.autopilot.commands import Arm

    assert v.command(Arm()).accepted and v.command(StartMission(0)).accepted
    sim.run_until(12.0)
    assert v.mode is FlightMode.MISSION and v.truth.pos_ned_m[2] < -8.0   # took off, flying


@pytest.mark.parametrize("first", ["arm", "mission"])
def test_scenario_key_loads_the_plan_relative_to_the_scenario(tmp_path, first):
    """Started by a setpoint after arming, or at arming (Mission mode chosen on the ground)."""
    (tmp_path / "m.plan").write_text(PLAN.read_text())
    scenario = tmp_path / "s.toml"
    text = SCENARIO_OF.format(vehicle=ROOT / "configs/vehicles/seed_x.toml", plan="m.plan")
    if first == "mission":
        text = text.replace('kind = "arm"', 'kind = "ARM"').replace(
            'kind = "mission"', 'kind = "arm"').replace('kind = "ARM"', 'kind = "mission"')
    scenario.write_text(text)
    sim = Sim.from_scenario(scenario)
    sim.run_until(10.0)
    v = sim.vehicle(0)
    assert len(v.port.plan.items[0]) == 7
    assert v.mode is FlightMode.MISSION and v.truth.pos_ned_m[2] < -5.0


def test_plot_draws_the_plans_waypoints(tmp_path):
    from sitl.output.flightlog import FlightData, with_plan
    import numpy as np

    data = FlightData("x.csv", np.array([[0.0, 0, 0, 0], [1.0, 1, 0, -1]]))
    drawn = with_plan(data, read_plan(PLAN))
    assert drawn.waypoints_ned.shape == (7, 3)
    assert np.allclose(drawn.waypoints_ned[1], [15.0, 0.0, -10.0], atol=0.05)
    csv = tmp_path / "flight.csv"
    csv.write_text("t,x,y,z\n0,0,0,0\n1,1,0,-1\n")
    done = _sitl("plot", str(csv), "--plan", str(PLAN), "--out", str(tmp_path / "p.png"))
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "p.png").stat().st_size > 10_000
