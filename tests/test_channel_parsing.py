"""The parsers of every JSON channel, property-tested in process: whatever the bytes, a parser
returns typed values within their ranges or refuses with a one-line reason; nothing else
ever escapes (no OverflowError, RecursionError, KeyError, TypeError ...).  Files too: a
mutated scenario or vehicle file loads or gives one ConfigError naming the file."""

from __future__ import annotations

import json
import math
import random
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parent))
import channel_fuzz as cf  # noqa: E402
from sitl.autopilot import commands as c  # noqa: E402
from sitl.config import ConfigError  # noqa: E402
from sitl.config.loader import MAX_FILE_BYTES, load_scenario, load_vehicle  # noqa: E402
from sitl.config.untrusted import (  # noqa: E402
    Fields, JsonLimits, Refused, Undecodable, decode,
)
from sitl.engine.clock import ClockKind  # noqa: E402
from sitl.engine.clock_control import (  # noqa: E402
    MAX_STEPS_PER_REQUEST, MAX_T_US, REQUEST_LIMITS, ClockControl, parse_request,
)
from sitl.links.zenoh import commands as zc  # noqa: E402
from sitl.world import protocol as pr  # noqa: E402
from sitl.world.ids import VehicleIds  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
FAST = settings(max_examples=150, derandomize=True, database=None, deadline=None,
                suppress_health_check=list(HealthCheck))
HOSTILE = [10**400, -10**400, math.nan, math.inf, -math.inf, True, False, "1", [1.0], {},
           [[[]]], 2**64, -1, 1e308]


def _one_line(exc: Exception) -> None:
    text = str(exc)
    assert text and "\n" not in text and len(text) < 400, text


@FAST
@given(st.one_of(st.binary(max_size=300), cf.raw, cf.values.map(cf._dump)))
def test_decode_returns_json_or_refuses(data):
    try:
        value = decode(data, JsonLimits(max_bytes=4096, max_depth=3))
    except Undecodable as exc:
        _one_line(exc)
    else:
        json.dumps(value)   # a plain JSON value


def test_decode_refuses_size_encoding_and_depth_before_parsing():
    limits = JsonLimits(max_bytes=4096, max_depth=3)
    for data, why in ((b"x" * 2_000_000, "at most 4096 bytes"), (b"\xff{}", "not UTF-8"),
                      (b"[" * 100_000 + b"]" * 100_000, "at most 4096"),
                      (b"[" * 1000 + b"]" * 1000, "nested deeper"),
                      (b'{"a": "[[[[[[[["}', None), (b"[1, 2", "not JSON")):
        if why is None:
            assert decode(data, limits) == {"a": "[[[[[[[["}   # brackets in strings: data
            continue
        with pytest.raises(Undecodable, match=why):
            decode(data, limits)


@FAST
@given(cf.values, st.floats(-1e6, 1e6), st.floats(0, 1e6))
def test_fields_give_typed_values_within_range_or_refuse(value, lo, width):
    f = Fields({"x": value}, "a request")
    try:
        x = f.number("x", lo, lo + width)
        assert type(x) is float and math.isfinite(x) and lo <= x <= lo + width
    except Refused as exc:
        _one_line(exc)
    try:
        n = f.integer("x", -1000, 1000)
        assert type(n) is int and -1000 <= n <= 1000
    except Refused as exc:
        _one_line(exc)
    try:
        v = f.numbers("x", 3, -1.0, 1.0)
        assert len(v) == 3 and all(type(e) is float and -1 <= e <= 1 for e in v)
    except Refused as exc:
        _one_line(exc)


def test_no_bool_for_a_number_and_no_conversion_of_a_huge_integer():
    f = Fields({"b": True, "n": 10**400, "s": "x" * 100}, "r")
    with pytest.raises(Refused, match="finite number"):
        f.number("b", 0, 10)
    with pytest.raises(Refused, match="integer"):
        f.integer("b", 0, 10)
    with pytest.raises(Refused, match="more than 30 digits"):   # echoed short
        f.number("n", 0, 10)
    with pytest.raises(Refused, match="at most 8 characters"):
        f.text("s", max_chars=8)


@FAST
@given(cf.clock_messages)
def test_clock_requests_parse_to_typed_values_or_refuse(data):
    try:
        req = parse_request(decode(data, REQUEST_LIMITS))
    except Refused as exc:
        _one_line(exc)
        return
    assert 0 <= req.n <= MAX_STEPS_PER_REQUEST
    assert req.t_us is None or 0 <= req.t_us <= MAX_T_US
    assert req.speed_factor is None or 0.01 <= req.speed_factor <= 1e6


def test_every_clock_field_refuses_every_wrong_value_and_the_clock_is_unchanged():
    clock = ClockControl(ClockKind.REAL_TIME, 2.0)
    before = clock.status()
    for op, fields in cf.CLOCK_OPS.items():
        for key in (*fields, "op"):
            for bad in HOSTILE:
                reply = clock.handle({"op": op, key: bad})
                assert not reply["ok"] and reply["error"], (op, key, bad)
    after = clock.status()
    for key in ("mode", "paused", "speed_factor", "t_us", "physics_steps"):
        assert after[key] == before[key]


@FAST
@given(cf.zenoh_messages)
def test_zenoh_commands_parse_to_typed_commands_or_refuse(data):
    parsed, refused = zc.read(data)   # never raises
    if refused is not None:
        assert parsed.command is None and parsed.refusal and "\n" not in parsed.refusal
        return
    assert isinstance(parsed.command, (c.Arm, c.Disarm, c.Takeoff, c.Land, c.ReturnToLaunch,
                                       c.SetMode, np.ndarray))
    if isinstance(parsed.command, np.ndarray):
        assert not np.isinf(parsed.command).any()
    if isinstance(parsed.command, c.Takeoff) and parsed.command.altitude_m is not None:
        assert 0 < parsed.command.altitude_m <= 10_000


VALID_IDS = [v for v in HOSTILE if type(v) in (int, str) and abs(int(v)) < 2**53]


def test_every_zenoh_command_field_refuses_every_wrong_value():
    for name, fields in cf.COMMAND_FIELDS.items():
        for key in (*fields, "cmd", "id"):
            for bad in [*HOSTILE, "x" * 2_000_000]:
                if (key, type(bad)) == ("force", bool) or key == "id" and bad in VALID_IDS:
                    continue   # (a bool is what force takes; "1" and -1 are ids)
                parsed, refused = zc.read(json.dumps({"cmd": name, key: bad}).encode())
                assert refused in ("bad", "ref") and parsed.command is None, (name, key, bad)


@FAST
@given(cf.world_payloads, st.sampled_from([4000, 20000]))
def test_world_clock_messages_parse_or_refuse(data, period_us):
    for parse in (pr.parse_step, pr.parse_done):
        try:
            step = parse(data, period_us)
        except Refused as exc:
            _one_line(exc)
            continue
        assert 0 <= step.seq <= pr.MAX_T_US and 0 <= step.t_us <= pr.MAX_T_US
        assert step.t_us % period_us == 0
    try:
        pr.parse_joined(data)
    except Refused as exc:
        _one_line(exc)
    try:   # a world event, which a worker may show its vehicles as a STATUSTEXT
        event = pr.parse_event(data)
    except Refused as exc:
        _one_line(exc)
    else:
        assert event.severity in pr.SEVERITIES and len(event.text) <= 200
        assert 0 <= event.t_us <= pr.MAX_T_US


def test_a_world_event_parses_or_is_refused_with_the_reason():
    ok = pr.parse_event(b'{"t_us": 5, "severity": "WARNING", "text": "worker p1 left"}')
    assert ok == pr.WorldEvent(5, "WARNING", "worker p1 left")
    for bad, why in ((b'{"t_us": 5, "severity": "LOUD", "text": "x"}', "severity"),
                     (b'{"t_us": 5, "severity": "INFO", "text": 7}', "text"),
                     (b'{"t_us": 5, "severity": "INFO", "text": "x", "more": 1}', "no key"),
                     (b'{"t_us": -1, "severity": "INFO", "text": "x"}', "t_us")):
        with pytest.raises(Refused, match=why):
            pr.parse_event(bad)


def test_a_world_step_spans_its_sync_period():
    step_us = 5 * 4000   # a step of 5 control periods
    assert pr.parse_step(b'{"seq": 2, "t_us": 60000}', step_us) == pr.Step(2, 60000)
    with pytest.raises(Refused, match="step 2 is for t_us 60000"):
        pr.parse_step(b'{"seq": 2, "t_us": 12000}', step_us)   # a control period's step
    reply = {"worker": "w0", "instance": 4, "t_us": 40000, "control_dt_us": 4000,
             "step_us": step_us, "mode": "lockstep"}
    joined = pr.parse_joined(json.dumps(reply).encode())
    assert (joined.control_dt_us, joined.step_us, joined.t_us) == (4000, 20000, 40000)
    with pytest.raises(Refused, match="not a whole number of 4000 us periods"):
        pr.parse_joined(json.dumps({**reply, "step_us": 6000}).encode())
    with pytest.raises(Refused):
        pr.parse_joined(json.dumps({**reply, "step_us": pr.MAX_STEP_US + 4000}).encode())


@FAST
@given(st.one_of(st.none(), cf.selector_text), st.one_of(st.none(), cf.selector_text))
def test_join_parameters_parse_or_refuse(count, worker):
    try:
        req = pr.parse_join(count, worker)
    except Refused as exc:
        _one_line(exc)
        return
    assert 1 <= req.count <= pr.MAX_JOIN_COUNT
    assert req.worker is None or pr.WORKER_ID.fullmatch(req.worker)


def test_id_reservations_stay_bounded_under_a_flood_of_joins():
    ids = VehicleIds()
    rng = random.Random(3)
    ids.reserve("real", 4)
    ids.confirm("real")
    for k in range(20_000):   # (32 joins of the largest count would hold every id)
        ids.reserve(f"w{k}", rng.choice([1, 255, pr.MAX_JOIN_COUNT]))
    assert ids.pending <= 32
    assert ids.of("real") == (1, 4)                        # a confirmed worker keeps its ids
    late = ids.reserve("late", pr.MAX_JOIN_COUNT)          # and a join still gets ids
    assert 4 <= late <= 65535 - pr.MAX_JOIN_COUNT
    with pytest.raises(Refused, match="already"):
        ids.reserve("real", 1)


# -------------------------------------------------------------------------------- files
SCENARIO = (ROOT / "configs" / "scenarios" / "takeoff_hold_land.toml").read_bytes()
VEHICLE = (ROOT / "configs" / "vehicles" / "seed_x.toml").read_bytes()


def test_mutated_scenario_and_vehicle_files_load_or_give_one_config_error(tmp_path):
    rng = random.Random(5)
    (tmp_path / "v.toml").write_bytes(VEHICLE)
    scenario = SCENARIO.replace(b'"../vehicles/seed_x.toml"', b'"v.toml"')
    outcomes = {"ok": 0, "error": 0}
    for k in range(300):
        which = k % 2
        data = cf.mutate_bytes(rng, scenario if which == 0 else VEHICLE)
        path = tmp_path / (f"s{k}.toml" if which == 0 else f"v{k}.toml")
        path.write_bytes(data)
        try:
            (load_scenario if which == 0 else load_vehicle)(path)
            outcomes["ok"] += 1
        except ConfigError as exc:
            outcomes["error"] += 1
            _one_line(exc)
            assert str(exc).startswith(str(path))
    assert outcomes["error"] > 100 and outcomes["ok"] > 10, outcomes


def test_files_too_big_not_utf8_deep_or_huge_are_one_line_each(tmp_path):
    cases = {"big": b"#" * (MAX_FILE_BYTES + 1),
             "utf": b'name = "\xff"\n',
             "deep": b"x = " + b"[" * 5000 + b"]" * 5000 + b"\n",
             "huge": VEHICLE.replace(b"mass = ", b"mass = 1" + b"0" * 400 + b" # "),
             "nan": VEHICLE.replace(b"mass = ", b"mass = nan # ")}
    for name, data in cases.items():
        path = tmp_path / f"{name}.toml"
        path.write_bytes(data)
        with pytest.raises(ConfigError) as err:
            load_vehicle(path)
        _one_line(err.value)
        assert str(err.value).startswith(str(path)), err.value
    assert "'mass'" in str(pytest.raises(ConfigError, load_vehicle, tmp_path / "huge.toml").value)


def test_a_bad_params_entry_refuses_the_whole_file_before_anything_is_built(tmp_path):
    from sitl.api import Sim

    vehicle = ROOT / "configs" / "vehicles" / "seed_x.toml"
    path = tmp_path / "s.toml"
    good = (f'vehicle = "{vehicle}"\n[run]\nduration = 0.1\n[[setpoints]]\nt = 0.0\n'
            'kind = "arm"\n[params]\nMPC_XY_VEL_MAX = 4.0\n')
    for bad, key in (("MPC_Z_VEL_MAX_UP = -5.0\n", "params.MPC_Z_VEL_MAX_UP"),
                     ("NO_SUCH_PARAM = 1\n", "params.NO_SUCH_PARAM"),
                     ("MPC_Z_VEL_MAX_UP = 1" + "0" * 400 + "\n", "params.MPC_Z_VEL_MAX_UP")):
        path.write_text(good + bad)
        with pytest.raises(ConfigError) as err:
            Sim.from_scenario(path)
        assert err.value.key == key and str(err.value).startswith(str(path)), err.value
        _one_line(err.value)
        proc = subprocess.run([sys.executable, "-m", "sitl", "simulate", str(path)],
                              capture_output=True, text=True, timeout=60)
        assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
        assert f"{path}: key '{key}'" in proc.stderr and "Traceback" not in proc.stderr
    path.write_text(good)
    assert Sim.from_scenario(path).vehicle(0).port.params["MPC_XY_VEL_MAX"] == 4.0
