"""Property-based generators of hostile JSON input for the channel fuzz tests (not a test module).

Every message is drawn by Hypothesis, derandomized (the same corpus on every run):

- *structured*: a request of each kind of the channel (`{"cmd": ...}`, `{"op": ...}`, a world
  clock message) with hostile values in its fields (huge integers, NaN, Infinity, bools for
  numbers, strings for lists, deep lists, objects, extra keys);
- *mutated*: a well-formed request's bytes with flips, insertions, deletions, truncations;
- *raw*: arbitrary bytes, deep nesting, non-UTF-8.

Requests that would change a hovering vehicle's flight if accepted (land, rtl, disarm, takeoff,
a mode; pause, mode, step on the clock) always carry a poison (a bad value or an unknown key):
whatever is refused must leave the hover as it was.  `corpus(strategy, n)` gives n messages:
a base drawn by Hypothesis, multiplied by seeded byte-level mutations (fast enough for 200 000).
"""

from __future__ import annotations

import json
import math
import random

from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

NAN, INF = math.nan, math.inf
EDGE_NUMBERS = (NAN, INF, -INF, 10**400, -10**400, 2**53 + 1, 2**64, -1, 0, 1e308, -1e308,
                3.5e38, 1e-320, True, False)

# --------------------------------------------------------------------------- values
scalars = st.one_of(
    st.integers(), st.integers(min_value=-10**40, max_value=10**40),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(EDGE_NUMBERS),
    st.booleans(), st.none(), st.text(max_size=12), st.text(alphabet="[]{}\"\\:,", max_size=8))
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=6)
# a value that is valid for no field of any request (force takes a bool, altitude > 0, n an
# int >= 0, t_s >= 0, speed_factor >= 0.01, mode a name): wrong type, out of range, not finite
poison_values = st.one_of(st.sampled_from((NAN, INF, -INF, 10**400, -10**400, -1.0, -1)),
                          st.text(max_size=8), st.lists(scalars, max_size=4),
                          st.dictionaries(st.text(max_size=4), scalars, max_size=2))
extra_keys = st.dictionaries(st.text(max_size=8).filter(lambda k: k not in ("cmd", "op", "id")),
                             values, min_size=1, max_size=2)
ids = st.one_of(st.integers(-2**53, 2**53), st.text(max_size=10), values)


def _dump(obj: object) -> bytes:
    return json.dumps(obj).encode()   # NaN/Infinity tokens, as a hostile client sends them


@st.composite
def mutated(draw: st.DrawFn, templates: st.SearchStrategy[bytes]) -> bytes:
    """A template's bytes with 1..4 byte-level edits."""
    data = bytearray(draw(templates))
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(("flip", "insert", "delete", "truncate", "dup")))
        pos = draw(st.integers(0, max(0, len(data) - 1)))
        if kind == "flip" and data:
            data[pos] ^= 1 << draw(st.integers(0, 7))
        elif kind == "insert":
            data[pos:pos] = draw(st.binary(min_size=1, max_size=3))
        elif kind == "delete" and data:
            del data[pos:pos + draw(st.integers(1, 3))]
        elif kind == "truncate":
            del data[pos:]
        elif kind == "dup":
            data[pos:pos] = data[pos:pos + draw(st.integers(1, 8))]
    return bytes(data)


raw = st.one_of(
    st.binary(max_size=64),
    st.integers(1, 3000).map(lambda n: b"[" * n + b"]" * n),
    st.integers(1, 3000).map(lambda n: b'{"a":' * n + b"1" + b"}" * n),
    st.sampled_from((b"", b"null", b"[]", b"1", b"\xff\xfe{}", b'"x"', b"NaN", b"-Infinity",
                     b"1" * 5000, b'{"cmd": "arm"' + b" " * 5000 + b"}")))

# ------------------------------------------------------------------------ Zenoh commands
SAFE_COMMANDS = ("arm", "setpoint")   # accepted or not, a vehicle in hold stays in hold
DANGEROUS_COMMANDS = ("land", "rtl", "disarm", "takeoff", "mode")
COMMAND_FIELDS = {"arm": ("force",), "disarm": ("force",), "takeoff": ("altitude",),
                  "mode": ("mode",), "land": (), "rtl": (),
                  "setpoint": ("pos", "vel", "acc", "yaw", "yaw_rate")}


@st.composite
def request(draw: st.DrawFn, key: str, fields: dict[str, tuple[str, ...]],
            dangerous: tuple[str, ...]) -> dict:
    """A request {key: name, ...} of a JSON channel: a known name with some of its fields, or
    any value as the name; a dangerous one always carries one certain reason to refuse it."""
    name = draw(st.one_of(st.sampled_from(list(fields)), st.text(max_size=10), values))
    body: dict = {key: name}
    for field in fields.get(name, ()) if isinstance(name, str) else ():
        if draw(st.booleans()):
            body[field] = draw(values)
    if draw(st.booleans()):
        body["id"] = draw(ids)
    if name in dangerous:
        if fields[name] and draw(st.booleans()):
            body[draw(st.sampled_from(fields[name]))] = draw(poison_values)
        else:
            body.update(draw(extra_keys))
    elif draw(st.integers(0, 3)) == 0:
        body.update(draw(extra_keys))
    return body


def zenoh_command() -> st.SearchStrategy[dict]:
    """A Zenoh vehicle command."""
    return request("cmd", COMMAND_FIELDS, DANGEROUS_COMMANDS)


COMMAND_TEMPLATES = st.sampled_from([
    b'{"cmd": "arm"}', b'{"cmd": "arm", "force": false, "id": 7}',
    b'{"cmd": "setpoint", "vel": [0.0, 0.0, 0.0]}', b'{"cmd": "mode", "mode": "AUTO.LOITER"}',
    b'{"cmd": "setpoint", "pos": [0, 0, -2.5], "yaw": 0.0, "id": "a"}'])
zenoh_messages = st.one_of(zenoh_command().map(_dump), mutated(COMMAND_TEMPLATES), raw)

# ---------------------------------------------------------------------- the clock control
CLOCK_OPS = {"status": (), "pause": (), "resume": (), "step": ("n",),
             "run_until": ("t_s", "t_us"), "mode": ("mode", "speed_factor")}
DANGEROUS_OPS = ("pause", "step", "run_until", "mode")


def clock_request() -> st.SearchStrategy[dict]:
    """A clock control port request."""
    return request("op", CLOCK_OPS, DANGEROUS_OPS)


CLOCK_TEMPLATES = st.sampled_from([
    b'{"op": "status"}', b'{"op": "status", "id": 12}', b'{"op": "resume", "id": "x"}',
    b'{"op": "resume", "id": 3, "x": []}'])
clock_messages = st.one_of(clock_request().map(_dump), mutated(CLOCK_TEMPLATES), raw)

# ------------------------------------------------------------------------ world protocol
@st.composite
def clock_message(draw: st.DrawFn) -> dict:
    body = {k: draw(values) for k in ("seq", "t_us") if draw(st.integers(0, 4))}
    if draw(st.integers(0, 3)) == 0:
        body.update(draw(extra_keys))
    return body


WORLD_TEMPLATES = st.sampled_from([b'{"seq": 12, "t_us": 52000}', b'{"seq": 0, "t_us": 4000}',
                                   b'{"t_us": 1000000, "seq": 249}'])
world_payloads = st.one_of(clock_message().map(_dump), mutated(WORLD_TEMPLATES), raw)
selector_text = st.one_of(st.text(alphabet="0123456789-+e.x ", max_size=6),
                          st.integers().map(str), st.sampled_from(("0", "256", "1" * 400, "")),
                          st.text(max_size=8))
# (where, payload or parameters): "step"/"done" puts, "join"/"info" gets
world_messages = st.one_of(
    st.tuples(st.just("step"), world_payloads), st.tuples(st.just("done"), world_payloads),
    st.tuples(st.just("join"), st.tuples(selector_text, selector_text)),
    st.tuples(st.just("info"), st.tuples(selector_text, selector_text)))


# ------------------------------------------------------------------------------ corpus
def mutate_bytes(rng: random.Random, data: bytes) -> bytes:
    """1..4 byte-level edits (flip, insert, delete, truncate, duplicate), seeded."""
    out = bytearray(data)
    for _ in range(rng.randint(1, 4)):
        kind = rng.randrange(5)
        pos = rng.randrange(len(out) + 1)
        if kind == 0 and pos < len(out):
            out[pos] ^= 1 << rng.randrange(8)
        elif kind == 1:
            out[pos:pos] = rng.randbytes(rng.randint(1, 3))
        elif kind == 2:
            del out[pos:pos + rng.randint(1, 3)]
        elif kind == 3:
            del out[pos:]
        else:
            out[pos:pos] = out[pos:pos + rng.randint(1, 8)]
    return bytes(out)


HOSTILE_JSON = (NAN, INF, -INF, 10**400, -10**400, 2**63, -1, 0, 1.5, True, False, None, "",
                "x" * 300, [], [1, 2], [NAN, 0, 0], {}, {"a": [1]}, [[[[1]]]])


def mutate_json(rng: random.Random, data: bytes) -> bytes:
    """A JSON object with one key's value replaced by a hostile one, a key dropped, or one
    added; bytes that are not a JSON object get byte-level edits instead."""
    try:
        obj = json.loads(data)
    except (ValueError, RecursionError):
        obj = None
    if not isinstance(obj, dict) or not obj:
        return mutate_bytes(rng, data)
    key = rng.choice(sorted(obj, key=str))
    kind = rng.randrange(3)
    if kind == 0:
        obj[key] = rng.choice(HOSTILE_JSON)
    elif kind == 1:
        del obj[key]
    else:
        obj[rng.choice(("x", "Id", "n", "pos", "mode", "t_us", key + "_"))] = \
            rng.choice(HOSTILE_JSON)
    return json.dumps(obj).encode()


def _is_object(data: object) -> bool:
    try:
        return isinstance(json.loads(data), dict)
    except (ValueError, RecursionError, TypeError):
        return False


def _payload(message: object) -> object:
    return message if isinstance(message, bytes) else message[1]


def _mutate(rng: random.Random, message: object, as_json: bool) -> object:
    edit = mutate_json if as_json else mutate_bytes
    if isinstance(message, bytes):
        return edit(rng, message)
    where, what = message   # a world message
    if isinstance(what, bytes):
        return where, edit(rng, what)
    return where, tuple(mutate_bytes(rng, t.encode()).decode("utf-8", "replace") for t in what)


def _text(message: object) -> bytes:
    return message if isinstance(message, bytes) else repr(message).encode()


def draw(strategy: st.SearchStrategy, n: int) -> list:
    """n values drawn by Hypothesis (derandomized: the same list every run)."""
    out: list = []

    @settings(max_examples=n, derandomize=True, database=None, deadline=None,
              phases=[Phase.generate], suppress_health_check=list(HealthCheck))
    @given(strategy)
    def one(value: object) -> None:
        out.append(value)

    one()
    return out


def corpus(strategy: st.SearchStrategy, n: int, base: int = 500, seed: int = 17,
           avoid: tuple[bytes, ...] = ()) -> list:
    """n messages: `base` drawn by Hypothesis, the rest seeded byte-level mutations of them.
    A mutant that contains a word of `avoid` (a command that would change the flight if it
    were accepted) is drawn again: a mutation must not strip a poison from such a request."""
    drawn = draw(strategy, min(n, base))
    rng = random.Random(seed)
    safe = [m for m in drawn if not any(w in _text(m) for w in avoid)] or drawn
    objects = [m for m in safe if _is_object(_payload(m))] or safe   # requests, for the
    out = list(drawn)                                                # value-level edits
    while len(out) < n:
        as_json = rng.random() < 0.6
        m = _mutate(rng, rng.choice(objects if as_json else safe), as_json)
        if not any(w in _text(m) for w in avoid):
            out.append(m)
    return out


ZENOH_AVOID = tuple(w.encode() for w in DANGEROUS_COMMANDS)
CLOCK_AVOID = tuple(w.encode() for w in DANGEROUS_OPS)


# ---------------------------------------------------------------- hostile values, by field
# JSON text of values a field must refuse; HUGE is an integer of 401 digits, DEEP a list
# nested 100 000 deep, BIG a 2 MB string
HUGE, DEEP, BIG = "1" + "0" * 400, "[" * 100_000 + "]" * 100_000, '"' + "x" * 2_000_000 + '"'
COMMON = (HUGE, "-" + HUGE, "NaN", "Infinity", "-Infinity", DEEP, BIG, "{}", '{"a": [1]}')
WRONG = {
    "number": (*COMMON, "true", "false", '"5"', "[5]", "1e400"),
    "count": (*COMMON, "true", "1.5", '"10"', "[10]", "-1"),
    "list3": (*COMMON, "true", '"1,2,3"', "[1, 2]", "[1, 2, NaN]", "[true, 0, 0]",
              f"[{HUGE}, 0, 0]", "[1, 2, 3, 4]"),
    "bool": (*COMMON, "1", "0", '"true"', "[true]"),
    "text": (*COMMON, "true", "7", '["OFFBOARD"]', '""', '"' + "M" * 100 + '"'),
    "id": (HUGE, "NaN", "true", "[1]", "{}", "1.5", '"' + "i" * 65 + '"', DEEP, BIG),
}
COMMAND_FIELD_TYPES = {"force": "bool", "altitude": "number", "mode": "text", "pos": "list3",
                       "vel": "list3", "acc": "list3", "yaw": "number", "yaw_rate": "number",
                       "cmd": "text", "id": "id"}
CLOCK_FIELD_TYPES = {"n": "count", "t_s": "number", "t_us": "count", "mode": "text",
                     "speed_factor": "number", "op": "text", "id": "id"}


def with_field(base: dict, key: str, value_text: str) -> bytes:
    """JSON of base with key set to the raw JSON text value_text (which json cannot make)."""
    body = dict(base)
    body[key] = "\0PLACEHOLDER\0"
    return json.dumps(body).replace('"\\u0000PLACEHOLDER\\u0000"', value_text).encode()
