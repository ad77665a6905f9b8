"""Parameters: PX4 names, typed, range-checked, settable at run time."""

from __future__ import annotations

import math

import pytest

from sitl.autopilot.parameters import ParamError, Parameters, ParamType, definitions

PX4_NAMES = ("MC_ROLLRATE_P", "MC_ROLL_P", "MPC_XY_VEL_P_ACC", "MPC_XY_CRUISE",
             "MPC_Z_VEL_MAX_UP", "MPC_TILTMAX_AIR", "MIS_TAKEOFF_ALT", "RTL_RETURN_ALT",
             "COM_DISARM_LAND", "COM_DISARM_PRFLT")


def test_px4_names_and_defaults_exist():
    p = Parameters()
    for name in PX4_NAMES:
        assert name in p
    assert p["MIS_TAKEOFF_ALT"] == 2.5
    assert definitions()["MAV_SYS_ID"].type is ParamType.INT32


def test_every_default_is_within_its_range():
    for d in definitions().values():
        assert d.min <= d.default <= d.max, d.name
        assert d.description and d.type in (ParamType.INT32, ParamType.REAL32)


def test_set_checks_range_type_and_finiteness_and_keeps_old_value():
    p = Parameters()
    assert p.set("MPC_XY_CRUISE", 8.0) == 8.0
    for name, bad in (("MPC_XY_CRUISE", 500.0), ("MPC_XY_CRUISE", math.nan),
                      ("MAV_SYS_ID", 1.5), ("NO_SUCH_PARAM", 1.0)):
        with pytest.raises(ParamError):
            p.set(name, bad)
    assert p["MPC_XY_CRUISE"] == 8.0


def test_listeners_hear_accepted_changes_only():
    p = Parameters()
    heard = []
    p.subscribe(lambda n, v: heard.append((n, v)))
    p.set("MPC_Z_P", 1.5)
    with pytest.raises(ParamError):
        p.set("MPC_Z_P", 99.0)
    assert heard == [("MPC_Z_P", 1.5)]


def test_overrides_from_a_scenario():
    assert Parameters({"MIS_TAKEOFF_ALT": 7.0})["MIS_TAKEOFF_ALT"] == 7.0
    with pytest.raises(ParamError):
        Parameters({"MIS_TAKEOFF_ALT": -3.0})


def test_refusals_say_which_parameter_and_why():
    p = Parameters()
    for name, bad, words in (
            ("MPC_XY_CRUISE", math.inf, "MPC_XY_CRUISE: value must be finite (got inf)"),
            ("MAV_SYS_ID", 1.5, "MAV_SYS_ID: must be an integer (got 1.5)"),
            ("MPC_XY_CRUISE", 500.0, "MPC_XY_CRUISE: 500.0 is outside [0, 20] m/s"),
            ("NO_SUCH_PARAM", 1.0, "unknown parameter 'NO_SUCH_PARAM'")):
        with pytest.raises(ParamError) as err:
            p.set(name, bad)
        assert str(err.value) == words
    with pytest.raises(ParamError, match="unknown parameter 'NOPE'"):
        p.get("NOPE")
    assert p.get("MIS_TAKEOFF_ALT") == 2.5


def test_version_counts_accepted_sets_and_reset_restores_defaults_but_the_kept():
    p = Parameters()
    assert p.version == 0 and list(p) == list(definitions()) and len(p) == len(definitions())
    p.set("MPC_XY_CRUISE", 8.0)
    p.set("MAV_SYS_ID", 3)
    with pytest.raises(ParamError):
        p.set("MAV_SYS_ID", 0.5)
    assert p.version == 2 and p["MAV_SYS_ID"] == 3 and isinstance(p["MAV_SYS_ID"], int)
    heard = []
    p.subscribe(lambda n, v: heard.append((n, v)))
    p.reset(keep=("MAV_SYS_ID",))
    assert heard == [("MPC_XY_CRUISE", definitions()["MPC_XY_CRUISE"].default)]   # only it
    assert p["MAV_SYS_ID"] == 3 and p.version == 3
    p.reset()
    assert p["MAV_SYS_ID"] == definitions()["MAV_SYS_ID"].default and p.version == 4
