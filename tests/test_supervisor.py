"""Server threads cannot die: one killed on purpose (the test hook) or ended by a bug is
restarted within 1 s, says so on stderr and as a STATUSTEXT (MAVLink and the Zenoh notice
key), and nothing else is lost: the socket, the counters, a step reply still pending, the
flight."""

from __future__ import annotations

import json
import os
import socket
import sys
import threading
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
import pytest  # noqa: E402
from pymavlink import mavutil  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from channel_helpers import HOLD_TOL_M, hovering_vehicle  # noqa: E402
from sitl.links.supervisor import (  # noqa: E402
    RESTART_WITHIN_S, TEST_HOOKS_ENV, Supervisor,
)

pytestmark = pytest.mark.xdist_group("heavy")


def _restarted_within(sup: Supervisor, name: str, restarts: int, limit_s: float) -> float:
    start = time.monotonic()
    while time.monotonic() - start < limit_s:
        if sup.restarts(name) >= restarts and sup.alive(name):
            return time.monotonic() - start
        time.sleep(0.005)
    raise AssertionError(f"{name} not restarted within {limit_s} s")


def test_a_killed_or_crashed_thread_is_restarted_within_a_second_and_says_so():
    said: list[str] = []
    sup = Supervisor(said.append)
    stop = threading.Event()
    state = {"served": 0, "crash": False}

    def serve() -> None:            # what a server loop looks like: its state outside it
        while not stop.wait(0.01):
            state["served"] += 1
            if state["crash"]:
                state["crash"] = False
                raise OverflowError("int too large to convert to float")

    sup.spawn("demo", serve, stop)
    time.sleep(0.05)
    assert sup.kill("demo")
    killed_after = _restarted_within(sup, "demo", 1, RESTART_WITHIN_S)
    state["crash"] = True            # a bug, this time
    crashed_after = _restarted_within(sup, "demo", 2, RESTART_WITHIN_S)
    served = state["served"]
    time.sleep(0.1)
    assert state["served"] > served   # serving again
    stop.set()
    time.sleep(0.3)
    assert not sup.alive("demo") and sup.restarts("demo") == 2   # asked to stop: stays down
    sup.close()
    assert said == ["Thread demo restarted (KilledOnPurpose)",
                    "Thread demo restarted (OverflowError: int too large to convert to float)"]
    print(f"\nrestart after a kill {killed_after * 1e3:.0f} ms, after a crash "
          f"{crashed_after * 1e3:.0f} ms")


@pytest.fixture(scope="module")
def hover():
    os.environ[TEST_HOOKS_ENV] = "1"   # the process offers {"op": "_kill"} on its control port
    try:
        with hovering_vehicle() as h:
            os.environ.pop(TEST_HOOKS_ENV)
            yield h
    finally:
        os.environ.pop(TEST_HOOKS_ENV, None)
    err = h.stderr()   # the restarts told, and no traceback for a kill
    assert "Traceback" not in err, err
    assert "sitl: Thread control restarted (KilledOnPurpose: control killed on purpose); " \
        "restart 1" in err and "sitl: Thread network restarted (KilledOnPurpose)" in err, err


class Control:
    """A raw client of the control port that keeps every reply by id (none is dropped)."""

    def __init__(self, port: int) -> None:
        self.port = port
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.replies: dict[int, tuple[float, dict]] = {}

    def send(self, body: dict | bytes) -> None:
        data = body if isinstance(body, bytes) else json.dumps(body).encode()
        self.sock.sendto(data, ("127.0.0.1", self.port))

    def wait(self, req_id: int, timeout_s: float = 5.0) -> dict | None:
        end = time.monotonic() + timeout_s
        while req_id not in self.replies and time.monotonic() < end:
            self.sock.settimeout(max(0.001, end - time.monotonic()))
            try:
                reply = json.loads(self.sock.recv(65535))
            except socket.timeout:
                break
            self.replies[reply.get("id")] = (time.monotonic(), reply)
        got = self.replies.get(req_id)
        return None if got is None else got[1]

    def request(self, body: dict, timeout_s: float = 5.0) -> dict:
        self.send(body)
        reply = self.wait(body["id"], timeout_s)
        assert reply is not None, f"no reply to {body}"
        return reply


class Mav:
    """A pymavlink client keeping every STATUSTEXT while it waits for anything else."""

    def __init__(self, address: str) -> None:
        self.conn = mavutil.mavlink_connection(address, source_system=255)
        assert self.conn.wait_heartbeat(timeout=10) is not None
        self.texts: list[str] = []
        self.heard_s: dict[str, float] = {}   # text -> when it first arrived

    def pump(self, seconds: float, kind: str | None = None, text: str | None = None):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            m = self.conn.recv_match(blocking=True, timeout=0.02)
            if m is None:
                continue
            if m.get_type() == "STATUSTEXT":
                self.texts.append(m.text)
                self.heard_s.setdefault(m.text, time.monotonic())
                if m.text == text:
                    return m
            if kind is not None and m.get_type() == kind:
                return m
        return None


def _within(ask, limit_s: float) -> float:
    """Seconds until ask() (a request with a short timeout) is answered."""
    start = time.monotonic()
    while time.monotonic() - start < limit_s:
        if ask():
            return time.monotonic() - start
    raise AssertionError(f"not answered within {limit_s} s")


def _notices(w) -> list[str]:
    return [n.get("text", "") for n in w.notices.get(1, [])]


def test_killing_the_control_thread_loses_nothing(hover):
    w, c, mav = hover.w, Control(hover.control_port), Mav(hover.mavlink)
    t0 = hover.t_us()
    c.send(b"\xff garbage")                                   # one bad request, counted
    before = c.request({"op": "status", "id": 1})
    assert before["bad_requests"] >= 1
    # a step reply pending while the thread dies: lockstep, then a long step, then the kill
    assert c.request({"op": "mode", "mode": "lockstep", "id": 2})["ok"]
    c.send({"op": "step", "n": 4000, "id": 3})
    killed = c.request({"op": "_kill", "thread": "control", "id": 4})
    assert killed["ok"] and killed["killed"] == "control" and 3 not in c.replies
    killed_at = c.replies[4][0]
    def answered() -> bool:
        c.send({"op": "status", "id": 5})
        return c.wait(5, 0.02) is not None
    restart_s = _within(answered, RESTART_WITHIN_S)
    pending = c.wait(3, 20.0)                             # the pending step, answered after all
    assert pending is not None and pending["ok"] and c.replies[3][0] > killed_at
    assert pending["physics_steps"] >= before["physics_steps"] + 4000
    after = c.request({"op": "mode", "mode": "real-time", "speed_factor": 4.0, "id": 6})
    assert after["ok"] and after["bad_requests"] == before["bad_requests"]   # counters kept
    said = "Thread control restarted (KilledOnPurpose: control killed on purpose)"
    assert mav.pump(5.0, text=said[:50]) is not None, mav.texts   # a STATUSTEXT says so
    told_s = mav.heard_s[said[:50]] - killed_at
    assert told_s < RESTART_WITHIN_S
    w.wait(lambda: said in _notices(w), 5, "the notice over Zenoh")
    assert hover.deviation_since_m(t0) < HOLD_TOL_M
    print(f"\ncontrol thread killed: answered again after {restart_s * 1e3:.0f} ms, told "
          f"within {told_s * 1e3:.0f} ms")


def test_killing_the_network_thread_keeps_mavlink_answering(hover):
    w, c, mav = hover.w, Control(hover.control_port), Mav(hover.mavlink)
    t0 = hover.t_us()
    said = "Thread network restarted (KilledOnPurpose)"
    assert c.request({"op": "_kill", "thread": "network", "id": 1})["ok"]
    killed_at = c.replies[1][0]
    assert mav.pump(5.0, text=said) is not None, mav.texts   # told, at once
    restart_s = mav.heard_s[said] - killed_at

    def param() -> bool:   # the new thread serves MAVLink
        mav.conn.mav.param_request_read_send(1, 1, b"MPC_XY_VEL_MAX", -1)
        return mav.pump(0.05, "PARAM_VALUE") is not None
    _within(param, 1.0)
    assert restart_s < RESTART_WITHIN_S
    w.wait(lambda: said in _notices(w), 5, "the notice over Zenoh")
    assert w.command(1, {"cmd": "mode", "mode": "AUTO.LOITER"})["accepted"]
    assert hover.deviation_since_m(t0) < HOLD_TOL_M
    print(f"\nnetwork thread killed: restarted and told within {restart_s * 1e3:.0f} ms")

