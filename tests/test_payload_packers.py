"""The payload packers (sitl.links.mavlink.payloads) against pymavlink itself: for every message
with a packer and many snapshots (on the ground, flying, NaN setpoints, battery and mission
values, a yaw past +-pi, values that need rounding), the frame the streams send without a
message object has the bytes pymavlink's own ``pack`` gives the builder's message, and
pymavlink's parser reads every field of it back as the builder set it."""

from __future__ import annotations

import math
import struct
from collections.abc import Iterator
from queue import SimpleQueue
from typing import Any

import numpy as np
import pytest

from flight_helpers import make_sim, take_off
from sitl.autopilot.modes import FlightMode, LandedState
from sitl.autopilot.setpoint import O_Q, O_RATES, O_THRUST_N, SP_DIM, SP_POS, SP_VEL, SP_YAW
from sitl.engine.snapshot import VehicleSnapshot
from sitl.links.mavlink.codec import Encoder
from sitl.links.mavlink.link import MavlinkLink
from sitl.links.mavlink.messages import BUILDERS, LinkContext, LinkProfile
from sitl.links.mavlink.payloads import PACKERS
from sitl.physics.state import EULER, OMEGA, POS, QUAT, VEL, YAW
from pymavlink.dialects.v20 import common as mav

IDS = sorted(PACKERS)
NAME = {mid: mav.mavlink_map[mid].msgname for mid in IDS}
CTX = LinkContext(sysid=1, motor_order=[1, 3, 0, 2], wall_epoch_us=1_700_000_000_123_456,
                  home_alt_m=488.0, home_lat_deg=47.397742, home_lon_deg=8.545594)
BUSY_CTX = LinkContext(sysid=7, motor_order=[3, 2, 1, 0], wall_epoch_us=0, home_alt_m=-12.5,
                       home_lat_deg=-33.8688, home_lon_deg=151.2093, rx_errors=70_001,
                       rx_total=123_457, rx_refused=3, rx_rejected=65_536, rx_dropped=9,
                       sp_clamped=1)


def _flown(snap: VehicleSnapshot, **changes: Any) -> VehicleSnapshot:
    """snap with its estimate's attitude, rates and velocity (and anything else) replaced."""
    est = snap.estimate.copy()
    est[EULER] = changes.pop("euler_rad", est[EULER])
    est[OMEGA] = changes.pop("omega_frd_radps", est[OMEGA])
    est[VEL] = changes.pop("vel_ned_mps", est[VEL])
    est[POS] = changes.pop("pos_ned_m", est[POS])
    est[QUAT] = changes.pop("q_ned_frd", est[QUAT])
    return snap._replace(estimate=est, **changes)


def _nan_setpoints(snap: VehicleSnapshot) -> VehicleSnapshot:
    """Nothing controlled: every setpoint and controller target NaN."""
    return snap._replace(setpoint=np.full(SP_DIM, math.nan),
                         control_out=np.full_like(snap.control_out, math.nan))


def _partial_setpoints(snap: VehicleSnapshot) -> VehicleSnapshot:
    """A velocity setpoint with a yaw (position NaN), a thrust but no attitude target."""
    sp = np.full(SP_DIM, math.nan)
    sp[SP_VEL] = (1.25, -0.5, 0.0)
    sp[SP_YAW] = -2.5
    out = snap.control_out.copy()
    out[O_Q] = math.nan
    out[O_RATES] = (0.1, math.nan, -0.3)
    out[O_THRUST_N] = 7.777
    return snap._replace(setpoint=sp, control_out=out)


def _rounding(snap: VehicleSnapshot) -> VehicleSnapshot:
    """Values on and near the halves of the integer fields' units (round, not truncate)."""
    rotors = np.array([0.5, 0.2505, 0.7495, 1.0005]) * snap.max_rotor_speed_radps
    return _flown(snap, euler_rad=(0.1, -0.2, math.radians(359.996)),
                  vel_ned_mps=(-0.019, 0.0149, -0.999), pos_ned_m=(12.3456, -7.891, -3.0005),
                  gps_lat_deg=47.39774255, gps_lon_deg=-8.54559467, gps_alt_m=501.2345,
                  gps_eph_m=0.999, gps_vel_ned_mps=np.array([0.07, 0.0705, 0.1]),
                  battery_voltage_v=16.0125, battery_current_a=-0.015, battery_remaining=0.005,
                  battery_consumed_mah=99.99, rotor_speed_radps=rotors,
                  home_lat_deg=47.39774245, home_lon_deg=8.54559455, home_alt_m=488.0005)


def _snapshots() -> Iterator[tuple[str, VehicleSnapshot, LinkContext]]:
    """(label, snapshot, context): real ones from a flight, and variations of them."""
    sim = make_sim()
    sim.run_for(0.2)
    ground = sim.simulation.snapshot(0)
    take_off(sim, 4.0, settle_s=1.5)
    climbing = sim.simulation.snapshot(0)
    yield "on the ground", ground, CTX
    yield "climbing", climbing, CTX
    yield "flying", _flown(climbing, euler_rad=(0.3, -0.25, 1.2), omega_frd_radps=(0.5, -1, 2),
                           vel_ned_mps=(4.2, -3.1, 0.7), gps_vel_ned_mps=np.array([-4.0, 3., 1.]),
                           q_ned_frd=(0.7, 0.1, -0.2, 0.6762), landed_state=LandedState.IN_AIR), \
        BUSY_CTX
    yield "nan setpoints", _nan_setpoints(climbing), CTX
    yield "partial setpoints", _partial_setpoints(climbing), BUSY_CTX
    yield "yaw past +pi", _flown(climbing, euler_rad=(0.0, 0.0, math.pi + 0.4)), CTX
    yield "yaw past -pi", _flown(climbing, euler_rad=(0.0, 0.0, -math.pi - 2.9)), CTX
    yield "battery", climbing._replace(battery_voltage_v=11.137, battery_current_a=23.456,
                                       battery_consumed_mah=1234.56, battery_remaining=0.125,
                                       battery_cells=3, failsafe=True), CTX
    yield "twelve cells", climbing._replace(battery_cells=12, battery_voltage_v=50.4,
                                            battery_remaining=0.0), CTX
    yield "mission", climbing._replace(mode=FlightMode.MISSION, mission_seq=4, mission_total=9,
                                       mission_state=3), CTX
    yield "mission past its end", climbing._replace(mission_seq=12, mission_total=3,
                                                    mission_state=5, crashed=True), CTX
    yield "rounding", _rounding(climbing), CTX
    yield "clocks wrap", climbing._replace(t_us=2**32 * 1000 + 4_294_967_295_999), CTX
    rng = np.random.default_rng(7)
    for k in range(6):
        yield f"random {k}", _flown(
            climbing, euler_rad=rng.uniform(-4, 4, 3), omega_frd_radps=rng.normal(0, 3, 3),
            vel_ned_mps=rng.normal(0, 8, 3), pos_ned_m=rng.normal(0, 300, 3),
            gps_lat_deg=rng.uniform(-80, 80), gps_lon_deg=rng.uniform(-179, 179),
            battery_remaining=rng.uniform(0, 1), battery_voltage_v=rng.uniform(13, 17),
            rotor_speed_radps=rng.uniform(0, 1.1, 4) * climbing.max_rotor_speed_radps), CTX


CASES = list(_snapshots())


def _reference(msg: mav.MAVLink_message, sysid: int, compid: int, seq: int) -> bytes:
    """pymavlink's own frame of msg: a plain MAVLink object takes its original pack path."""
    m = mav.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    assert not getattr(m, "sitl_fast", False)
    m.seq = seq
    return bytes(msg.pack(m))


def _float32(v: float) -> float:
    return struct.unpack("<f", struct.pack("<f", v))[0]


def _same(decoded: Any, built: Any, ftype: str) -> bool:
    if isinstance(built, (list, tuple)):
        return len(decoded) == len(built) and all(_same(d, b, ftype)
                                                  for d, b in zip(decoded, built))
    expect = _float32(built) if ftype == "float" else built
    return decoded == expect or (expect != expect and decoded != decoded)


def test_every_builder_has_a_packer_and_the_cases_cover_what_they_must():
    assert set(PACKERS) == set(BUILDERS)
    assert math.isnan(CASES[3][1].setpoint[SP_POS][0])
    assert abs(CASES[5][1].estimate[YAW]) > math.pi and abs(CASES[6][1].estimate[YAW]) > math.pi


@pytest.mark.parametrize("mid", IDS, ids=NAME.get)
def test_packed_frames_are_pymavlinks_frames_of_the_builders_message(mid):
    crc_extra, pack = PACKERS[mid]
    assert crc_extra == mav.mavlink_map[mid].crc_extra
    for k, (label, snap, ctx) in enumerate(CASES):
        sysid, compid, seq = ctx.sysid, (1, 0, 191)[k % 3], (0, 255, 17, 128)[k % 4]
        encoder = Encoder(sysid, compid)
        encoder.seq = seq
        frame = encoder.frame(mid, crc_extra, pack(snap, ctx))
        msg = BUILDERS[mid](snap, ctx)
        assert frame == _reference(msg, sysid, compid, seq), label
        # the same frame re-sequenced for a vehicle's other link
        other, other_seq = Encoder(sysid, compid), (seq + 99) % 256
        other.seq = other_seq
        assert other.resequence(frame, crc_extra) == _reference(msg, sysid, compid, other_seq)
        # pymavlink's parser reads back every field as the builder set it
        parser = mav.MAVLink(None)
        (decoded,) = parser.parse_buffer(frame)
        assert decoded.get_msgId() == mid and decoded.get_seq() == seq
        cls = mav.mavlink_map[mid]
        for name, ftype in zip(cls.fieldnames, cls.fieldtypes):
            assert _same(getattr(decoded, name), getattr(msg, name), ftype), (label, name)


class _Recorder:
    """An endpoint that keeps every datagram."""

    def __init__(self) -> None:
        self.sent: list[bytes] = []

    def sockets(self) -> list[Any]:
        return []

    def send(self, data: bytes) -> None:
        self.sent.append(data)


def _link(seq: int, profile: LinkProfile) -> tuple[MavlinkLink, _Recorder]:
    endpoint = _Recorder()
    endpoint.sent_before = seq    # type: ignore[attr-defined]
    link = MavlinkLink(endpoint, "test", 0, CTX.sysid, profile, CTX, SimpleQueue(),
                       None)  # type: ignore[arg-type]
    return link, endpoint


@pytest.mark.parametrize("label, snap, ctx", CASES[:4], ids=[c[0] for c in CASES[:4]])
def test_two_links_of_a_vehicle_stream_pymavlinks_frames(label, snap, ctx):
    """The streams' own path: a vehicle's two links share a tick's packets; each frame has the
    bytes pymavlink packs for the builder's message at that link's sequence number."""
    links = [_link(5, LinkProfile.ONBOARD), _link(250, LinkProfile.NORMAL)]
    built: dict = {}
    for link, _ in links:
        link.on_tick(snap.t_us, lambda: snap, built)
        link.flush()
    assert set(built) >= set(PACKERS) - {mav.MAVLINK_MSG_ID_HEARTBEAT,
                                         mav.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS,
                                         mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION}
    for link, endpoint in links:
        parser = mav.MAVLink(None)
        frames = [m for d in endpoint.sent for m in parser.parse_buffer(d) or []]
        streamed = [m for m in frames if m.get_msgId() != mav.MAVLINK_MSG_ID_HEARTBEAT]
        assert {m.get_msgId() for m in streamed} == set(link._streams.intervals_us)
        for m in streamed:
            expect = _reference(BUILDERS[m.get_msgId()](snap, CTX), CTX.sysid, 1, m.get_seq())
            assert bytes(m.get_msgbuf()) == expect, (label, m.get_type())
