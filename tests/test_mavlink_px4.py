"""PX4 conventions without sockets: modes, motor order, parameter encoding, link strings."""

from __future__ import annotations

import math

import pytest

from flight_helpers import make_sim, model, take_off
from sitl.autopilot.modes import FlightMode
from sitl.links.mavlink import px4
from sitl.links.mavlink.endpoints import EndpointError, parse_endpoint
from sitl.links.mavlink.messages import LinkContext, servo_output_raw
from sitl.links.mavlink.params import decode_value, encode_value
from sitl.autopilot.parameters import ParamType


def test_custom_mode_encoding_matches_px4():
    assert px4.custom_mode(FlightMode.HOLD) == 50593792
    assert px4.custom_mode(FlightMode.TAKEOFF) == 33816576
    assert px4.custom_mode(FlightMode.OFFBOARD) == 393216
    assert px4.custom_mode(FlightMode.RTL) == 84148224
    assert px4.mode_from_px4(4, 3) is FlightMode.HOLD
    assert px4.mode_from_px4(4, 0) is FlightMode.MISSION      # AUTO with sub 0 is MISSION
    assert "Unsupported auto mode" in px4.mode_from_px4(4, 1)
    assert "manual control" in px4.mode_from_px4(1, 0)
    assert px4.base_mode(FlightMode.HOLD, True) & 128 and px4.base_mode(FlightMode.HOLD, True) & 1


@pytest.mark.parametrize("vehicle, order", [("seed_x", [1, 3, 0, 2]), ("seed_plus", [1, 3, 0, 2]),
                                            ("seed_plus_doc002", [3, 1, 0, 2])])
def test_vehicle_file_rotors_map_onto_px4_motor_order(vehicle, order):
    # PX4 quad-X: 1 front-right, 2 rear-left, 3 front-left, 4 rear-right (quad +: R, L, F, B)
    assert px4.px4_motor_order(model(vehicle).rotors) == order


def test_servo_output_raw_uses_px4_order_and_pwm_range():
    sim = make_sim()
    take_off(sim, 3.0, settle_s=3.0)
    engine = sim.simulation       # the link's input: the engine's snapshot of the vehicle
    engine.bodies.rotor_speed_radps[0] = (100.0, 200.0, 300.0, 400.0)   # document numbering
    snap = engine.snapshot(0)
    ctx = LinkContext(1, px4.px4_motor_order(model().rotors), 0, 488.0, 47.4, 8.5)
    msg = servo_output_raw(snap, ctx)
    top = model().max_speed_radps
    expect = [round(1000 + 1000 * w / top) for w in (200.0, 400.0, 100.0, 300.0)]
    assert [msg.servo1_raw, msg.servo2_raw, msg.servo3_raw, msg.servo4_raw] == expect


def test_int_parameters_travel_bytewise():
    wire = encode_value(ParamType.INT32, 1310988)
    assert wire != 1310988.0 and decode_value(6, wire) == 1310988   # 6 = MAV_PARAM_TYPE_INT32
    assert decode_value(9, encode_value(ParamType.REAL32, 2.5)) == 2.5
    assert math.isfinite(encode_value(ParamType.INT32, 3))


def test_link_strings():
    assert parse_endpoint("udpout:10.0.0.5:14550").kind == "udpout"
    assert parse_endpoint("udp:127.0.0.1:14550").kind == "udpin"
    assert parse_endpoint("tcpin:127.0.0.1:5760").port == 5760
    for bad in ("udp://:14540", "serial:/dev/ttyUSB0", "tcpin:127.0.0.1:99999", "udpout:host:x"):
        with pytest.raises(EndpointError):
            parse_endpoint(bad)
