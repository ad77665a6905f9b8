"""`sitl run --home` and `--instance`, as a ground station sees them (pymavlink, live)."""

from __future__ import annotations

import math
import re

from pymavlink import mavutil

from conftest import deg_e7
from live_vehicle import live_vehicle
from sitl.testing.ports import free_udp_port_blocks

M = mavutil.mavlink
HOME = (40.5, -74.25, 12.5)      # far from PX4's default (47.397742, 8.545594, 488)


def test_home_option_is_the_geodetic_origin_of_every_position(mavlink):
    with live_vehicle("--home", ",".join(map(str, HOME)), speed_factor=5.0) as v:
        c = mavlink(v.pymavlink_address)
        lat, lon = (round(x * 1e7) for x in HOME[:2])
        g = c.expect("GLOBAL_POSITION_INT", since=0)
        assert (g.lat, g.lon, g.alt, g.relative_alt) == (lat, lon, 12500, 0)
        gps = c.expect("GPS_RAW_INT", since=0)
        assert abs(gps.lat - lat) <= 1 and abs(gps.lon - lon) <= 1 and abs(gps.alt - 12500) <= 1
        home = c.expect("HOME_POSITION", since=0)
        assert (home.latitude, home.longitude, home.altitude) == (lat, lon, 12500)
        # a position given in degrees lands where it should in the local frame, about this home
        assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
        mark = c.mark()
        assert c.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan,
                         math.nan).result == M.MAV_RESULT_ACCEPTED
        c.expect_text("Takeoff complete", 10.0, mark)
        n_lat, n_lon = deg_e7(10.0, -6.0, HOME)
        mark = c.mark()
        assert c.command_int(M.MAV_CMD_DO_REPOSITION, M.MAV_FRAME_GLOBAL_INT,
                             (-1, 1, 0, math.nan), n_lat, n_lon,
                             math.nan).result == M.MAV_RESULT_ACCEPTED
        there = c.expect("LOCAL_POSITION_NED", lambda m: math.hypot(m.x - 10.0, m.y + 6.0) < 0.2
                         and math.hypot(m.vx, m.vy) < 0.05, 20.0, mark)
        g = c.messages("GLOBAL_POSITION_INT", until=c.index_of(there))[-1]
        assert abs(g.lat - n_lat) < 20 and abs(g.lon - n_lon) < 20      # 20 degE7 ~ 2 m
        assert abs(g.alt - (12500 + 2500)) < 150                        # MIS_TAKEOFF_ALT up


def test_instance_option_sets_the_system_id_and_the_ports(mavlink):
    # instance 3 uses base + 3 on every link: blocks of free ports, not the fixture's four
    api, api_local, gcs_local, gcs = free_udp_port_blocks(4, 4)
    ports = ("--api-port-base", str(api), "--api-local-base", str(api_local),
             "--gcs-port", str(gcs), "--gcs-local-base", str(gcs_local))
    with live_vehicle("--instance", "3", *ports, speed_factor=5.0) as v:
        v.api_port, v.api_local, v.gcs_port, v.gcs_local = api, api_local, gcs, gcs_local
        m = re.search(r"vehicle (\d+) ready \(sysid (\d+), component 1, instance (\d+), .*API udp "
                      r"127\.0\.0\.1:(\d+) -> 127\.0\.0\.1:(\d+) .*GCS udp 127\.0\.0\.1:(\d+) -> "
                      r"127\.0\.0\.1:(\d+)", v.ready_line)
        assert m, v.ready_line
        assert tuple(map(int, m.groups())) == (4, 4, 3, v.api_local + 3, v.api_port + 3,
                                               v.gcs_local + 3, v.gcs_port)
        gcs = mavlink(v.pymavlink_address)                 # the GCS port: shared, as PX4's
        api = mavlink(v.mavsdk_address_of(3).replace("udpin://", "udpin:"))   # 14540 + 3
        for c in (gcs, api):
            assert {x.get_srcSystem() for x in c.messages("HEARTBEAT")} == {4}
            assert c.target == (4, 1)
            assert c.get_param("MAV_SYS_ID") == 4
        ack = api.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert ack.result == M.MAV_RESULT_ACCEPTED and ack.get_srcSystem() == 4
        # a message for system 1 (the default instance) is not for this vehicle: no answer,
        # no effect
        mark = api.mark()
        api.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", 7.0, M.MAV_PARAM_TYPE_REAL32)
        api.mav.command_long_send(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0,
                                  M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
        assert api.get_param("MIS_TAKEOFF_ALT") == 2.5        # (asked of system 4: answered)
        api.expect("HEARTBEAT", since=api.mark(), timeout=3.0)
        assert api.messages(("COMMAND_ACK", "AUTOPILOT_VERSION"), since=mark) == []
        assert [m.param_value for m in api.messages("PARAM_VALUE", since=mark)] == [2.5]
