"""Messages between the world coordinator and its workers (JSON on keys of keys.py), and their
typed parsing: every message from the bus is checked here before it is used.

    get  sitl/<W>/join?count=N;worker=ID -> {"worker", "instance", "t_us", "control_dt_us",
                                             "step_us", "mode"}
    put  sitl/<W>/clock/step             {"seq", "t_us"}: advance to t_us (absolute world time)
    put  sitl/<W>/clock/done/<worker>    {"seq", "t_us"}: this worker's vehicles are at t_us
    liveliness sitl/<W>/alive/worker/<worker>   while the worker runs
    put  sitl/<W>/event                  {"t_us", "severity", "text"} (membership changes)
    get  sitl/<W>/info                   -> {"world", "t_us", "mode", "workers", "steps",
                                             "inputs": {"world": counters}}

The world clock starts at 0 and steps by step_us, a whole number of control periods (the
world's sync period: workers run that far on their own, so the world exchanges one step and
one done message per sync period, not per control period): step request `seq` always asks
for t_us = (seq + 1) * step_us.  A step that breaks this, a count outside 1..MAX_JOIN_COUNT,
a worker id that is not one key chunk, an integer beyond its range, NaN, a bool for a number,
a payload beyond MESSAGE_LIMITS: refused with the reason (`Refused`), counted by the caller.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from sitl.config.untrusted import Fields, JsonLimits, Refused, decode, shown
from sitl.links.zenoh import keys

JOIN = "join"
STEP = "clock/step"
EVENT = "event"
INFO = "info"

MESSAGE_LIMITS = JsonLimits(max_bytes=1024, max_depth=1)
MAX_T_US = 2**62                 # world time (146 000 years)
MAX_JOIN_COUNT = 4096            # vehicles per worker (more than MAVLink's ids: --no-mavlink)
MAX_CONTROL_DT_US = 1_000_000
MAX_STEP_US = 1_000_000          # a sync period longer than this would stall the clients
WORKER_ID = re.compile(r"[A-Za-z0-9_.-]{1,32}")   # one key chunk
MODES = ("lockstep", "real_time")


def done_key(world: str, worker: str) -> str:
    return keys.world(world, f"clock/done/{worker}")


@dataclass(frozen=True)
class Step:
    """A step request (coordinator -> workers) or a done report (worker -> coordinator)."""

    seq: int
    t_us: int


def _step_fields(payload: bytes) -> Step:
    f = Fields(decode(payload, MESSAGE_LIMITS), "a clock message").only(("seq", "t_us"))
    return Step(f.integer("seq", 0, MAX_T_US), f.integer("t_us", 0, MAX_T_US))


def parse_step(payload: bytes, step_us: int) -> Step:
    """A step request from the coordinator: t_us = (seq + 1) * step_us."""
    step = _step_fields(payload)
    if step.t_us != (step.seq + 1) * step_us:
        raise Refused(f"step {step.seq} is for t_us {(step.seq + 1) * step_us}, not "
                      f"{step.t_us} (step {step_us} us)")
    return step


def parse_done(payload: bytes, control_dt_us: int) -> Step:
    """A worker's report that its vehicles reached t_us (a whole number of periods)."""
    step = _step_fields(payload)
    if step.t_us % control_dt_us:
        raise Refused(f"t_us {step.t_us} is not a whole number of {control_dt_us} us periods")
    return step


def worker_id(text: Any) -> str:
    """A worker id: one key chunk of at most 32 letters, digits, '_', '-', '.'."""
    if not isinstance(text, str) or not WORKER_ID.fullmatch(text):
        raise Refused(f"worker must be 1..32 letters, digits, '_', '-' or '.', got "
                      f"{shown(text)}")
    return text


@dataclass(frozen=True)
class JoinRequest:
    count: int
    worker: str | None


def parse_join(count: str | None, worker: str | None) -> JoinRequest:
    """The parameters of a join query (strings, as Zenoh gives them)."""
    n = 1
    if count is not None:
        digits = 0 < len(count) <= len(str(MAX_JOIN_COUNT)) and count.isascii() and \
            count.isdigit()   # (before int(): a huge string of digits costs its conversion)
        if not digits or not 1 <= int(count) <= MAX_JOIN_COUNT:
            raise Refused(f"count must be an integer 1..{MAX_JOIN_COUNT}, got {shown(count)}")
        n = int(count)
    return JoinRequest(n, None if worker is None else worker_id(worker))


@dataclass(frozen=True)
class Joined:
    worker: str
    instance: int          # first vehicle's instance (vehicle id = instance + 1)
    t_us: int
    control_dt_us: int
    step_us: int           # the world's sync period: a whole number of control periods
    mode: str


def parse_joined(payload: bytes) -> Joined:
    """The coordinator's answer to a join; Refused with its "error" when it refused."""
    body = decode(payload, MESSAGE_LIMITS)
    f = Fields(body, "a join reply")
    if f.has("error"):
        raise Refused(str(f.text("error", max_chars=200)))
    f.only(("worker", "instance", "t_us", "control_dt_us", "step_us", "mode"))
    control_dt_us = f.integer("control_dt_us", 1, MAX_CONTROL_DT_US)
    step_us = f.integer("step_us", 1, MAX_STEP_US)
    if step_us % control_dt_us:
        raise Refused(f"step_us {step_us} is not a whole number of {control_dt_us} us periods")
    return Joined(worker_id(body.get("worker")), f.integer("instance", 0, 65534),
                  f.integer("t_us", 0, MAX_T_US), control_dt_us, step_us,
                  f.text("mode", max_chars=16, choices=MODES))


SEVERITIES = ("INFO", "NOTICE", "WARNING")


@dataclass(frozen=True)
class WorldEvent:
    t_us: int
    severity: str
    text: str


def parse_event(payload: bytes) -> WorldEvent:
    """A world event (membership changes, input counters) as the coordinator publishes it."""
    f = Fields(decode(payload, MESSAGE_LIMITS), "a world event").only(("t_us", "severity", "text"))
    return WorldEvent(f.integer("t_us", 0, MAX_T_US),
                      str(f.text("severity", max_chars=8, choices=SEVERITIES)),
                      str(f.text("text", max_chars=200)))
