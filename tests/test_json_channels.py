"""Fuzz every JSON channel of a hovering vehicle: 20 000 generated and mutated messages each on
the Zenoh command key, the clock control port and the world protocol (Hypothesis, derandomized,
plus seeded mutations: tests/channel_fuzz.py).  Afterwards every channel answers a
well-formed request, the hover held within HOLD_TOL_M (the true position, from the Zenoh state
stream), nothing raised, and each channel's counters account for what it refused.

Then, field by field: every field of every request kind of each JSON channel gets integers of
400 digits, NaN and Infinity, 100 000-deep nesting, a 2 MB string, wrong types: each one is
refused with a reason, the channel answers the next good request, and nothing that was refused
changed the vehicle (armed, mode, parameters, clock, position) or the world (its workers)."""

from __future__ import annotations

import json
import socket
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import channel_fuzz as cf  # noqa: E402
from channel_helpers import (  # noqa: E402
    HOLD_TOL_M, blocking_publisher, hovering_vehicle, hovering_worker, paced, windowed_udp,
    world_sender,
)

# CPU-heavy or timing-sensitive: one xdist worker runs this group in turn
pytestmark = pytest.mark.xdist_group("heavy")

MESSAGES = 20_000
ZENOH_RATE_PER_S = 4000
WORLD_RATE_PER_S = 4000
CONTROL_WINDOW = 48          # control requests in flight (their replies are read, not waited)


@pytest.fixture(scope="module")
def hover():
    with hovering_vehicle() as h:
        yield h
    err = h.stderr()
    assert "Traceback" not in err, err


@pytest.fixture(scope="module")
def worker():
    with hovering_worker() as h:
        yield h
    for proc in (h.proc, h.coordinator):
        err = proc.stderr.read()
        assert "Traceback" not in err, err


def test_20k_fuzzed_zenoh_commands_while_hovering(hover):
    messages = cf.corpus(cf.zenoh_messages, MESSAGES, avoid=cf.ZENOH_AVOID)
    w = hover.w
    pub = blocking_publisher(w.session, f"sitl/{hover.world}/vehicle/1/cmd")
    t0 = hover.t_us()
    rx0 = hover.inputs("zenoh")["rx"]
    wall = paced(messages, ZENOH_RATE_PER_S, pub.put)
    pub.undeclare()
    got = hover.inputs("zenoh", lambda c: c["rx"] >= rx0 + MESSAGES)
    said = hover.report("zenoh", int(0.9 * MESSAGES))       # the channel report says so too
    # a well-formed command and a query are still answered; the flight is as it was
    assert w.command(1, {"cmd": "mode", "mode": "AUTO.LOITER"})["accepted"]
    assert w.get_json(f"sitl/{hover.world}/vehicle/1/params?name=MPC_XY_VEL_MAX") == \
        [{"MPC_XY_VEL_MAX": 12.0}]
    time.sleep(0.5)
    deviation = hover.deviation_since_m(t0)
    status = w.status[-1]
    refused = got["bad"] + got["ref"]
    print(f"\nzenoh commands: {MESSAGES} in {wall:.1f} s; counters {got}; refused {refused}; "
          f"report {said}; hold deviation {deviation:.3f} m")
    assert got["rx"] == rx0 + MESSAGES                 # every message counted
    assert refused > 0.8 * MESSAGES and got["bad"] > 0.1 * MESSAGES and got["ref"] > 1000
    assert got["err"] == 0 and got["drop"] < 0.05 * MESSAGES
    assert deviation < HOLD_TOL_M
    assert status["armed"] and status["mode"] == "AUTO.LOITER"


def test_20k_fuzzed_control_requests_while_hovering(hover):
    messages = cf.corpus(cf.clock_messages, MESSAGES, avoid=cf.CLOCK_AVOID)
    c = hover.control()
    before = c.status()
    t0 = hover.t_us()
    sent, replies, wall = windowed_udp(hover.control_port, messages, CONTROL_WINDOW)
    after = c.status()              # the next good request is answered
    got = hover.inputs("control")
    said = hover.report("control", before["requests"] + MESSAGES // 2)
    time.sleep(0.5)
    deviation = hover.deviation_since_m(t0)
    c.close()
    refused = after["bad_requests"] + after["refused"] - before["bad_requests"] - \
        before["refused"]
    print(f"\ncontrol port: {sent} in {wall:.1f} s, {replies} replies; counters {got}; "
          f"refused {refused}; report {said}; hold deviation {deviation:.3f} m")
    assert replies > 0.95 * sent              # every request answered (UDP may lose a few)
    assert after["requests"] - before["requests"] >= replies   # each one answered, counted
    assert refused > 0.7 * MESSAGES
    assert got["err"] == 0
    for key in ("mode", "paused", "speed_factor"):   # nothing refused touched the clock
        assert after[key] == before[key], (key, before[key], after[key])
    assert after["t_us"] > before["t_us"]
    assert deviation < HOLD_TOL_M


def test_20k_fuzzed_world_messages_while_hovering(worker):
    messages = cf.corpus(cf.world_messages, MESSAGES)
    w = worker.w
    info = w.get_json(f"sitl/{worker.world}/info")[0]
    (wid,) = info["workers"]
    t0 = worker.t_us()
    send, close, counts = world_sender(worker, wid)
    wall = paced(messages, WORLD_RATE_PER_S, send)
    close()
    coordinator = worker.inputs("world")
    steps = worker.inputs("world-steps")
    said = [worker.report(ch, 1000)["rx"] for ch in ("world", "world-steps")]   # reported too
    # the world still answers and goes on: info, a good join, the worker's clock
    after = w.get_json(f"sitl/{worker.world}/info")[0]
    joined = w.get_json(f"sitl/{worker.world}/join?count=2;worker=late")[0]
    t_before = worker.t_us()
    w.wait(lambda: worker.t_us() > t_before + 1_000_000, 20, "world time going on")
    deviation = worker.deviation_since_m(t0)
    refused = sum(r.get(k, 0) for r in (coordinator, steps) for k in ("bad", "ref"))
    print(f"\nworld protocol: {len(messages)} in {wall:.1f} s; sent and answered {counts}; "
          f"coordinator {coordinator}; worker {steps}; refused {refused}; reports at rx "
          f"{said}; hold deviation {deviation:.3f} m")
    assert list(after["workers"]) == [wid] and after["workers"][wid]["vehicles"] == [1, 1]
    assert joined["instance"] >= 1 and joined["worker"] == "late"
    assert counts["no_answer"] == 0 and counts["info_ok"] == counts["info"]
    assert counts["join_error"] > 0.5 * counts["join"]          # refused, with the reason
    assert coordinator["rx"] >= counts["join"] + counts["info"] + counts["done"]
    assert refused > 0.5 * MESSAGES
    assert coordinator["err"] == 0 and steps["err"] == 0
    assert deviation < HOLD_TOL_M
    assert w.status[-1]["armed"] and w.status[-1]["mode"] == "AUTO.LOITER"


# ------------------------------------------------------------ hostile values, field by field
COMMAND_BASES = {"setpoint": {"cmd": "setpoint", "vel": [0.0, 0.0, 0.0]}}   # else: just cmd


def _hostile_commands() -> list[tuple[bytes, str | None]]:
    """(payload, its id) for every field of every command x every wrong value; the id is
    None where no reply can carry it (the id is the bad field, or the payload is refused
    whole: beyond 4 KiB, or nested deeper than a command's lists)."""
    out = []
    for name, fields in cf.COMMAND_FIELDS.items():
        for key in (*fields, "cmd", "id"):
            for k, value in enumerate(cf.WRONG[cf.COMMAND_FIELD_TYPES[key]]):
                req_id = None if key == "id" else f"h-{name}-{key}-{k}"
                base = {**COMMAND_BASES.get(name, {"cmd": name})}
                if req_id is not None:
                    base["id"] = req_id
                payload = cf.with_field(base, key, value)
                readable = len(payload) <= 4096 and value.count("[") + value.count("{") <= 1
                out.append((payload, req_id if readable else None))
    return out


def _hostile_clock_requests() -> list[bytes]:
    out = []
    for op, fields in cf.CLOCK_OPS.items():
        for key in (*fields, "op", "id"):
            for k, value in enumerate(cf.WRONG[cf.CLOCK_FIELD_TYPES[key]]):
                out.append(cf.with_field({"op": op, "id": k}, key, value))
    return out


def _udp_replies(port: int, requests: list[bytes]) -> list[dict]:
    """One reply per request, in turn; a request too big for a datagram is sent cut to the
    largest datagram UDP carries (65 507 bytes), after checking it cannot be sent whole."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(10.0)
    replies = []
    for data in requests:
        if len(data) > 65507:
            with pytest.raises(OSError):
                sock.sendto(data, ("127.0.0.1", port))
            data = data[:65506] + b"}"
        sock.sendto(data, ("127.0.0.1", port))
        replies.append(json.loads(sock.recv(65535)))
    sock.close()
    return replies


def test_hostile_values_in_every_field_are_refused_and_change_nothing(hover):
    w, world = hover.w, hover.world
    params_before = w.get_json(f"sitl/{world}/vehicle/1/params")[0]
    c = hover.control()
    clock_before, status_before, t0 = c.status(), w.status[-1], hover.t_us()
    # Zenoh commands: every one acked as refused, by its id where it could be read
    commands = _hostile_commands()
    n0 = len(w.acks)
    pub = blocking_publisher(w.session, f"sitl/{world}/vehicle/1/cmd")   # none dropped
    for payload, _ in commands:
        pub.put(payload)
    pub.undeclare()
    w.wait(lambda: len(w.acks) - n0 >= len(commands), 60, "an ack for every hostile command")
    acks = w.acks[n0:]
    by_id = {a["id"]: a for a in acks}
    assert len(acks) == len(commands) and not any(a["accepted"] for a in acks)
    readable = [req_id for _, req_id in commands if req_id is not None]
    assert len(readable) > 0.6 * len(commands)
    for req_id in readable:
        assert by_id[req_id]["reason"], req_id
    # Zenoh queries: a hostile parameter name gets an error reply
    for name in (cf.HUGE, "NaN", "[[[[", "MPC_XY_VEL_MAX*", "mpc_xy_vel_max", "MPC_XY_VEL_MAX_AND_MORE", "x" * 100_000):
        assert "error" in w.get_json(f"sitl/{world}/vehicle/1/params?name={name}")[0]
    # the control port: every request answered "ok": false with an error
    requests = _hostile_clock_requests()
    replies = _udp_replies(hover.control_port, requests)
    assert all(r["ok"] is False and r["error"] for r in replies)
    # the next good requests are answered; nothing that was refused changed anything
    clock_after = c.status()
    assert clock_after["refused"] + clock_after["bad_requests"] - clock_before["refused"] - \
        clock_before["bad_requests"] == len(requests)
    assert w.command(1, {"cmd": "mode", "mode": "AUTO.LOITER"})["accepted"]
    assert w.get_json(f"sitl/{world}/vehicle/1/params")[0] == params_before
    for key in ("mode", "paused", "speed_factor"):
        assert clock_after[key] == clock_before[key]
    status = w.status[-1]
    for key in ("armed", "mode", "landed"):
        assert status[key] == status_before[key]
    time.sleep(0.5)
    assert hover.deviation_since_m(t0) < HOLD_TOL_M
    print(f"\nhostile values: {len(commands)} Zenoh commands and {len(requests)} control "
          "requests refused, one by one")
    c.close()


def test_hostile_world_messages_are_refused_and_the_world_goes_on(worker):
    w, world = worker.w, worker.world
    info = w.get_json(f"sitl/{world}/info")[0]
    (wid,) = info["workers"]
    t0 = worker.t_us()
    steps0 = worker.inputs("world-steps")
    coord0 = worker.inputs("world")
    payloads = [cf.with_field({"seq": 4, "t_us": 20_000}, key, value)
                for key in ("seq", "t_us") for value in cf.WRONG["count"]]
    payloads += [b"\xff\xfe", cf.DEEP.encode(), cf.BIG.encode(), b"NaN", cf.HUGE.encode()]
    step = blocking_publisher(w.session, f"sitl/{world}/clock/step")
    done = blocking_publisher(w.session, f"sitl/{world}/clock/done/{wid}")
    for data in payloads:
        step.put(data)
        done.put(data)
    step.undeclare()
    done.undeclare()
    joins = [(count, "ok") for count in (cf.HUGE, "NaN", "-1", "0", "4097", "true", "1.5",
                                         "[1]", "x" * 100_000)]
    joins += [("1", worker_id) for worker_id in ("x" * 33, "a b", "Ω", "x" * 100_000)]
    for count, worker_id in joins:
        reply = w.get_json(f"sitl/{world}/join?count={count};worker={worker_id}")
        assert reply and "error" in reply[0], (count[:20], worker_id[:20], reply)
    steps = worker.inputs("world-steps", lambda c: c["bad"] + c["ref"] >=
                          steps0["bad"] + steps0["ref"] + len(payloads))
    coord = worker.inputs("world", lambda c: c["bad"] + c["ref"] >=
                          coord0["bad"] + coord0["ref"] + len(payloads) + len(joins))
    refused = {name: sum(now[k] - then[k] for k in ("bad", "ref"))
               for name, now, then in (("steps", steps, steps0), ("world", coord, coord0))}
    assert refused["steps"] == len(payloads)
    assert refused["world"] == len(payloads) + len(joins)
    after = w.get_json(f"sitl/{world}/info")[0]
    assert after["workers"] == {wid: {**info["workers"][wid], "t_us": after["workers"][wid]
                                      ["t_us"]}}
    t1 = worker.t_us()
    w.wait(lambda: worker.t_us() > t1 + 1_000_000, 20, "world time going on")
    assert worker.deviation_since_m(t0) < HOLD_TOL_M
    print(f"\nhostile world messages: {2 * len(payloads)} clock messages and {len(joins)} "
          f"joins refused ({refused})")
