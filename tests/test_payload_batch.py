"""The batched payloads (sitl.links.mavlink.batch) against the per-snapshot packers: for every
batched message and every snapshot of the packer test (ground, flight, NaN setpoints, yaw past
+-pi, rounding halves, clocks that wrap, random states) plus random ones in bulk, each row's
payload has the bytes pymavlink's own ``pack`` gives the builder's message; rows a builder
could not pack are marked, never filled with other values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav

from sitl.engine.snapshot import VehicleSnapshot
from sitl.links.mavlink.batch import BATCHED, DTYPES, Columns, pack_rows
from sitl.links.mavlink.pymath import py_hypot as _py_hypot, py_mod as _py_mod, \
    py_remainder as _py_remainder
from sitl.links.mavlink.messages import BUILDERS, LinkContext
from test_payload_packers import CASES, CTX, NAME, _flown

IDS = sorted(BATCHED)


def columns_of(cases: list[tuple[VehicleSnapshot, LinkContext]]) -> Columns:
    """Columns whose row k holds the k-th snapshot's values (and its link context's)."""
    snaps = [s for s, _ in cases]
    width = max(len(c.motor_order) for _, c in cases)
    order = np.full((len(cases), width), -1, np.int64)
    for k, (_, c) in enumerate(cases):
        order[k, :len(c.motor_order)] = c.motor_order
    rotors = np.zeros((len(cases), max(len(s.rotor_speed_radps) for s in snaps)))
    for k, s in enumerate(snaps):
        rotors[k, :len(s.rotor_speed_radps)] = s.rotor_speed_radps
    return Columns(
        t_us=np.array([s.t_us for s in snaps], np.int64),
        estimate=np.array([s.estimate for s in snaps]),
        accel_frd_mps2=np.array([s.accel_frd_mps2 for s in snaps]),
        gyro_frd_radps=np.array([s.gyro_frd_radps for s in snaps]),
        mag_frd_gauss=np.array([s.mag_frd_gauss for s in snaps]),
        baro_pressure_pa=np.array([s.baro_pressure_pa for s in snaps]),
        baro_alt_m=np.array([s.baro_alt_m for s in snaps]),
        rotor_speed_radps=rotors,
        max_rotor_speed_radps=np.array([s.max_rotor_speed_radps for s in snaps]),
        motor_order=order,
        setpoint=np.array([s.setpoint for s in snaps]),
        control_out=np.array([s.control_out for s in snaps]),
        max_thrust_n=np.array([s.max_thrust_n for s in snaps]),
        home_alt_m=np.array([s.home_alt_m for s in snaps]),
        origin=np.array([(c.home_lat_deg, c.home_lon_deg, c.home_alt_m) for _, c in cases]),
        gps_lat_deg=np.array([s.gps_lat_deg for s in snaps]),
        gps_lon_deg=np.array([s.gps_lon_deg for s in snaps]),
        gps_alt_m=np.array([s.gps_alt_m for s in snaps]),
        gps_vel_ned_mps=np.array([s.gps_vel_ned_mps for s in snaps]),
        gps_eph_m=np.array([s.gps_eph_m for s in snaps]),
        gps_fix_type=np.array([s.gps_fix_type for s in snaps], np.int64),
        gps_satellites=np.array([s.gps_satellites for s in snaps], np.int64))


def _expected(mid: int, snap: VehicleSnapshot, ctx: LinkContext) -> bytes:
    """The payload pymavlink packs for the builder's message (untrimmed)."""
    msg = BUILDERS[mid](snap, ctx)
    cls = mav.mavlink_map[mid]
    return cls.unpacker.pack(*[v for name in cls.ordered_fieldnames
                               for v in _flat(getattr(msg, name))])


def _flat(value):
    return list(value) if isinstance(value, (list, tuple)) else [value]


def _random_cases(n: int, seed: int) -> list[tuple[VehicleSnapshot, LinkContext]]:
    """n states about the climbing snapshot: attitudes, rates, velocities, positions up to
    tens of km, rotor speeds past the top, homes all over the globe."""
    rng = np.random.default_rng(seed)
    base = CASES[1][1]
    out = []
    for _ in range(n):
        snap = _flown(base, euler_rad=rng.uniform(-20, 20, 3), omega_frd_radps=rng.normal(0, 5, 3),
                      vel_ned_mps=rng.normal(0, 60, 3),
                      pos_ned_m=rng.normal(0, 10 ** rng.uniform(-3, 4.5), 3),
                      q_ned_frd=rng.normal(0, 1, 4),
                      rotor_speed_radps=rng.uniform(-0.1, 1.2, 4) * base.max_rotor_speed_radps,
                      home_alt_m=rng.uniform(-100, 3000), t_us=int(rng.integers(0, 2**45)))
        sp = snap.setpoint.copy()
        sp[rng.random(sp.shape) < 0.3] = math.nan
        snap = snap._replace(setpoint=sp, accel_frd_mps2=rng.normal(0, 9, 3),
                             baro_pressure_pa=rng.uniform(5e4, 1.1e5),
                             gps_lat_deg=rng.uniform(-90, 90), gps_lon_deg=rng.uniform(-180, 180),
                             gps_alt_m=rng.uniform(-500, 9000),
                             gps_vel_ned_mps=rng.normal(0, 60, 3) * (rng.random() < 0.9),
                             gps_eph_m=rng.uniform(0, 100), gps_fix_type=int(rng.integers(0, 7)),
                             gps_satellites=int(rng.integers(0, 30)))
        ctx = LinkContext(sysid=1, motor_order=list(rng.permutation(4)), wall_epoch_us=0,
                          home_alt_m=rng.uniform(-50, 4000), home_lat_deg=rng.uniform(-89, 89),
                          home_lon_deg=rng.uniform(-180, 180))
        out.append((snap, ctx))
    return out


CASE_ROWS = [(s, c) for _, s, c in CASES]


@pytest.mark.parametrize("mid", IDS, ids=NAME.get)
def test_every_row_is_pymavlinks_payload_of_the_builders_message(mid):
    for cases in (CASE_ROWS, _random_cases(400, mid)):
        rows, ok = pack_rows(mid, columns_of(cases))
        assert rows.shape == (len(cases), DTYPES[mid].itemsize)
        assert ok.all(), [k for k in range(len(cases)) if not ok[k]]
        for k, (snap, ctx) in enumerate(cases):
            assert rows[k].tobytes() == _expected(mid, snap, ctx), (NAME[mid], k)


def test_rows_a_builder_cannot_pack_are_marked():
    """An unknown yaw, a speed beyond GLOBAL_POSITION_INT's cm/s field, an infinite
    position: those rows are marked (the snapshot's builder takes them, and fails as it
    did); their neighbours are not.  A NaN north is not marked: the builder reports home's
    latitude for it, and so does the row."""
    base = CASES[1][1]
    bad_yaw = _flown(base, euler_rad=(0.0, 0.0, math.nan))
    fast = _flown(base, vel_ned_mps=(400.0, 0.0, 0.0))
    far = _flown(base, pos_ned_m=(math.inf, 0.0, 0.0))
    lost = _flown(base, pos_ned_m=(math.nan, 0.0, -2.0))
    cases = [(base, CTX), (bad_yaw, CTX), (fast, CTX), (far, CTX), (lost, CTX), (base, CTX)]
    gpi = mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
    rows, ok = pack_rows(gpi, columns_of(cases))
    assert ok.tolist() == [True, False, False, False, True, True]
    assert rows[4].tobytes() == _expected(gpi, lost, CTX)
    _, ok = pack_rows(mav.MAVLINK_MSG_ID_ATTITUDE, columns_of(cases))
    assert ok.tolist() == [True, False, True, True, True, True]
    for snap in (fast, far):   # what the builder does with such a row
        with pytest.raises((ValueError, OverflowError, Exception)):
            _expected(gpi, snap, CTX)
    # ALTITUDE needs a finite position; VFR_HUD a known yaw too (its heading)
    for mid, marked in ((mav.MAVLINK_MSG_ID_ALTITUDE, (far,)),
                        (mav.MAVLINK_MSG_ID_VFR_HUD, (bad_yaw, far))):
        rows, ok = pack_rows(mid, columns_of(cases))
        assert ok.tolist() == [all(snap is not m for m in marked) for snap, _ in cases], \
            NAME[mid]
        assert rows[4].tobytes() == _expected(mid, lost, CTX)
        for snap in marked:
            with pytest.raises((ValueError, OverflowError)):
                _expected(mid, snap, CTX)


def test_pythons_own_definitions_match_bit_for_bit():
    rng = np.random.default_rng(3)
    scales = 10.0 ** rng.uniform(-300, 300, 20000)
    xs, ys = rng.normal(0, 1, 20000) * scales, rng.normal(0, 1, 20000) * scales[::-1]
    for x, y in zip(xs.tolist(), ys.tolist()):
        assert _py_hypot(x, y) == math.hypot(x, y), (x, y)
    tiny = rng.normal(0, 1e-3, (20000, 2)).tolist()   # telemetry's range (m / earth radius)
    for x, y in tiny + [(math.inf, math.nan), (math.nan, 1.0), (0.0, -0.0), (5e-324, 0.0)]:
        assert _py_hypot(x, y) == math.hypot(x, y) or (x != x or y != y), (x, y)
    assert math.isnan(_py_hypot(math.nan, 1.0)) and _py_hypot(math.nan, -math.inf) == math.inf
    for x in rng.normal(0, 40, 20000).tolist() + [math.pi, -math.pi, 3 * math.pi, 0.0, -0.0]:
        assert _py_remainder(x, 2 * math.pi) == math.remainder(x, 2 * math.pi), x
        assert math.copysign(1, _py_remainder(x, 2 * math.pi)) == \
            math.copysign(1, math.remainder(x, 2 * math.pi))
        assert _py_mod(x, 360.0) == x % 360.0 and \
            math.copysign(1, _py_mod(x, 360.0)) == math.copysign(1, x % 360.0), x
