"""A mission test as a user writes it: the sitl_vehicle fixture and a MAVLink client, nothing else.

    pip install sitl-quadcopter
    pytest --sitl-lockstep test_my_mission.py      # the clock moves only when the test says
    pytest test_my_mission.py                      # the same test in real time (x5)
"""

import math
import os
import time

os.environ.setdefault("MAVLINK20", "1")   # pymavlink speaks MAVLink 2 only if told before import
from pymavlink import mavutil  # noqa: E402

M = mavutil.mavlink
NAN = float("nan")
M_PER_DEG = 6371000.0 * math.pi / 180.0
ALT_M = 10.0
WAYPOINTS_NE_M = [(15.0, 0.0), (15.0, 15.0)]    # north, east of home


def connect(vehicle):
    conn = mavutil.mavlink_connection(vehicle.pymavlink_address, source_system=255,
                                      source_component=190)
    assert conn.wait_heartbeat(timeout=10), "no heartbeat"
    return conn


def command(conn, cmd, *params):
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.command_long_send(1, 1, cmd, 0, *p)
    ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=5,
                          condition=f"COMMAND_ACK.command=={cmd}")
    assert ack is not None and ack.result == M.MAV_RESULT_ACCEPTED, ack


def upload_mission(conn, lat0, lon0):
    """Takeoff to ALT_M, then the waypoints (the mission protocol, item by item)."""
    items = [(M.MAV_CMD_NAV_TAKEOFF, 0, 0, ALT_M)]
    for north, east in WAYPOINTS_NE_M:
        lat = lat0 + north / M_PER_DEG
        lon = lon0 + east / (M_PER_DEG * math.cos(math.radians(lat0)))
        items.append((M.MAV_CMD_NAV_WAYPOINT, int(round(lat * 1e7)), int(round(lon * 1e7)),
                      ALT_M))
    conn.mav.mission_count_send(1, 1, len(items), 0)
    while True:
        msg = conn.recv_match(type=["MISSION_REQUEST_INT", "MISSION_ACK"], blocking=True,
                              timeout=5)
        assert msg is not None, "mission upload stalled"
        if msg.get_type() == "MISSION_ACK":
            assert msg.type == M.MAV_MISSION_ACCEPTED, msg
            return
        cmd, x, y, z = items[msg.seq]
        conn.mav.mission_item_int_send(1, 1, msg.seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, cmd,
                                       0, 1, 0, 1.0, 0, NAN, x, y, z, 0)


def test_mission_flies_its_waypoints_then_a_motor_failure_crashes_it(sitl_vehicle):
    conn = connect(sitl_vehicle)
    sitl_vehicle.run_for(1.0)             # let it boot: GPS fix, home, telemetry
    home = conn.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=5)
    upload_mission(conn, home.lat * 1e-7, home.lon * 1e-7)
    command(conn, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    command(conn, M.MAV_CMD_MISSION_START, 0, 0)

    done = sitl_vehicle.wait_for_statustext("Mission finished", timeout_s=90)
    truth = sitl_vehicle.truth()          # the simulator's exact state, not telemetry
    north, east, down = truth.pos_ned_m
    assert abs(north - 15.0) < 1.5 and abs(east - 15.0) < 1.5, truth.pos_ned_m
    assert abs(truth.altitude_m - ALT_M) < 0.5
    texts = sitl_vehicle.statustexts()
    assert "Armed" in texts and "Mode: AUTO.MISSION" in texts, texts
    if sitl_vehicle.lockstep:             # nothing moves unless the test says so
        t = sitl_vehicle.sim_time_s
        time.sleep(0.3)
        assert sitl_vehicle.sim_time_s == t

    sitl_vehicle.fail_motor(1)            # PX4's motor 1 (front right) stops
    crash = sitl_vehicle.wait_for_statustext("Crash detected", timeout_s=30)
    assert crash.t_s > done.t_s
    sitl_vehicle.run_for(1.0)
    assert sitl_vehicle.truth().altitude_m < 0.1          # on the ground
    assert any(text.startswith("Failure injected: motor") for text in sitl_vehicle.statustexts())
    conn.close()
