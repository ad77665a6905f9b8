"""What every test file shares: MAVLink 2 for pymavlink, the example scripts on the import path,
one message reader per pymavlink connection, and in-process vehicles built through sitl.api.

pymavlink picks its wire protocol when mavutil is first imported, so MAVLINK20 is set here,
before any test module loads it.

A test connection (the `mavlink` fixture) reads on its own thread from the moment it opens and
keeps every message with its arrival time (time.monotonic()): a wait for one type never drops
another, so a STATUSTEXT that arrives between two ACKs is still there when the test asks for
it.  Waits look at what arrived since the connection's mark (`mark()`), or since any index the
test kept.  Sim time of a message: `sim_s(msg)`, its own time_boot_ms or that of the last
message before it that has one (the vehicle stamps its streams with sim time).
"""

from __future__ import annotations

import importlib
import itertools
import math
import os
import select
import socket
import struct
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any, NamedTuple

import pytest

os.environ["MAVLINK20"] = "1"   # before pymavlink's mavutil first loads: it picks the protocol then
mavutil = importlib.import_module("pymavlink.mavutil")

ROOT = Path(__file__).resolve().parent.parent
VEHICLE_FILES = ROOT / "configs" / "vehicles"
sys.path.insert(0, str(ROOT / "gcs_scripts"))   # the example scripts, run by the tests as-is

M = mavutil.mavlink
HOME = (47.397742, 8.545594, 488.0)   # PX4 SITL's home, the vehicle's default origin


# ------------------------------------------------------------------------ pymavlink client
class Rx(NamedTuple):
    """One received message and when it arrived (time.monotonic())."""

    t: float
    msg: Any


Match = Callable[[Any], bool]
RCVBUF_BYTES = 4 << 20   # (the kernel caps it at net.core.rmem_max)


def _types(types: str | Iterable[str] | None) -> frozenset[str] | None:
    if types is None:
        return None
    return frozenset((types,) if isinstance(types, str) else types)


def joined_texts(statustexts: Iterable[Any]) -> list[str]:
    """STATUSTEXT messages as texts: a chunked one (id > 0) ends with its first chunk shorter
    than the 50-character field."""
    out: list[str] = []
    chunks: dict[int, list[str]] = {}
    for m in statustexts:
        if m.id == 0:
            out.append(m.text)
            continue
        chunks.setdefault(m.id, []).append(m.text)
        if len(m.text) < 50:
            out.append("".join(chunks.pop(m.id)))
    return out


class MavlinkClient:
    """A pymavlink connection whose reader thread keeps every message, in order, with its
    arrival time.  Nothing is consumed: waits search the log from a mark."""

    def __init__(self, address: str, source_system: int = 255, source_component: int = 190,
                 key: bytes | None = None, accept_unsigned: bool = False) -> None:
        self.address = address
        self.conn = mavutil.mavlink_connection(address, source_system=source_system,
                                               source_component=source_component)
        if isinstance(self.conn, mavutil.mavudp):   # room for a second of a fast clock's
            try:                                     # telemetry while a loaded machine stalls
                self.conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
            except OSError:
                pass
        if key is not None:
            self.conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=(
                (lambda *_: True) if accept_unsigned else None))
        self.mav = self.conn.mav
        self.log: list[Rx] = []
        self.cursor = 0
        self.target = (1, 1)
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, name=f"reader {address}",
                                        daemon=True)
        self._thread.start()
        self._beating = threading.Event()
        self._beater: threading.Thread | None = None
        self.last_gcs_heartbeat: float | None = None   # time.monotonic() it left at

    # --------------------------------------------------------------------------- reading
    def _read(self) -> None:
        # whole datagrams (or TCP chunks) through the connection's own parser: ~15x faster
        # than recv_match, so the log keeps up with a fast clock's telemetry
        conn = self.conn
        udp = isinstance(conn, mavutil.mavudp)
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([conn.port], [], [], 0.05)
                if not ready:
                    continue
                data = conn.recv(65535)   # (its bookkeeping: whom a udpin connection answers)
            except (BlockingIOError, InterruptedError):
                continue
            except (OSError, ValueError):
                if self._stop.is_set():
                    return
                raise
            if not data:
                if udp:
                    continue
                return                                 # TCP peer closed
            try:
                msgs = self.mav.parse_buffer(data) or []
            except mavutil.mavlink.MAVError:
                continue
            now = time.monotonic()
            with self._cond:
                for m in msgs:
                    if m.get_type() == "BAD_DATA":
                        continue
                    conn.post_message(m)              # its bookkeeping: flight mode, ...
                    self.log.append(Rx(now, m))
                self._cond.notify_all()

    def close(self) -> None:
        self.gcs_heartbeats(False)
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.conn.close()

    def mark(self) -> int:
        """Index of the next message to arrive; waits default to looking from here on."""
        with self._cond:
            self.cursor = len(self.log)
            return self.cursor

    def _find(self, types: frozenset[str] | None, pred: Match | None, since: int) -> Rx | None:
        for rx in self.log[since:]:
            if (types is None or rx.msg.get_type() in types) and (pred is None or pred(rx.msg)):
                return rx
        return None

    def wait_rx(self, types: str | Iterable[str] | None, pred: Match | None = None,
                timeout: float = 5.0, since: int | None = None) -> Rx | None:
        """The first message (with its arrival time) of one of types matching pred that
        arrived at index since (default: the mark) or later, waiting up to timeout s."""
        wanted = _types(types)
        start = self.cursor if since is None else since
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                found = self._find(wanted, pred, start)
                if found is not None:
                    return found
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(left)

    def wait(self, types: str | Iterable[str] | None, pred: Match | None = None,
             timeout: float = 5.0, since: int | None = None) -> Any | None:
        rx = self.wait_rx(types, pred, timeout, since)
        return None if rx is None else rx.msg

    def expect(self, types: str | Iterable[str] | None, pred: Match | None = None,
               timeout: float = 5.0, since: int | None = None, what: str = "") -> Any:
        """As wait, but a timeout fails the test naming what did arrive of those types."""
        m = self.wait(types, pred, timeout, since)
        if m is None:
            seen = self.messages(types, since=self.cursor if since is None else since)
            raise AssertionError(f"no {what or types} within {timeout} s on {self.address}; "
                                 f"of {types} arrived: {[str(x)[:160] for x in seen[-8:]]}")
        return m

    def until(self, cond: Callable[[], Any], timeout: float = 5.0, what: str = "") -> Any:
        """Wait until cond() is truthy (re-checked every 20 ms while messages arrive); return
        its value, or fail the test after timeout s."""
        deadline = time.monotonic() + timeout
        while True:
            value = cond()
            if value:
                return value
            if time.monotonic() >= deadline:
                raise AssertionError(f"timed out after {timeout} s on {self.address}: {what}")
            time.sleep(0.02)

    def messages(self, types: str | Iterable[str] | None = None, pred: Match | None = None,
                 since: int = 0, until: int | None = None) -> list[Any]:
        """Every message so far (of types, matching pred) from index since up to until."""
        wanted = _types(types)
        with self._cond:
            window = self.log[since:until]
        return [rx.msg for rx in window if (wanted is None or rx.msg.get_type() in wanted)
                and (pred is None or pred(rx.msg))]

    def rx(self, types: str | Iterable[str] | None = None, since: int = 0) -> list[Rx]:
        """As messages, with arrival times."""
        wanted = _types(types)
        with self._cond:
            window = self.log[since:]
        return [rx for rx in window if wanted is None or rx.msg.get_type() in wanted]

    def texts(self, since: int | None = None) -> list[str]:
        """STATUSTEXT texts that arrived since the index (default: the mark), MAVLink 2 chunks
        (id, chunk_seq) joined as a ground station shows them."""
        return joined_texts(self.messages("STATUSTEXT",
                                          since=self.cursor if since is None else since))

    def expect_text(self, start: str, timeout: float = 5.0, since: int | None = None) -> Any:
        return self.expect("STATUSTEXT", lambda m: m.text.startswith(start), timeout, since,
                           what=f"STATUSTEXT {start!r}")

    def latest(self, types: str | Iterable[str], timeout: float = 5.0) -> Any:
        """The next message of types to arrive from now on (waits for it; the mark stays)."""
        since = len(self.log)
        return self.expect(types, timeout=timeout, since=since)

    def newest(self, types: str | Iterable[str]) -> Any | None:
        """The newest message of types received so far (None if none), without waiting."""
        wanted = _types(types)
        with self._cond:
            for rx in reversed(self.log):
                if rx.msg.get_type() in wanted:
                    return rx.msg
        return None

    def index_of(self, msg: Any) -> int:
        with self._cond:
            for k in range(len(self.log) - 1, -1, -1):
                if self.log[k].msg is msg:
                    return k
        raise ValueError("not a message of this connection")

    def arrival(self, msg: Any) -> float:
        return self.log[self.index_of(msg)].t

    def sim_s(self, msg: Any) -> float:
        """Sim time (s) of a message: its time_boot_ms, or that of the newest stamped message
        received before it (streams leave on sim time, so this trails it by < one period)."""
        k = self.index_of(msg)
        for rx in reversed(self.log[:k + 1]):
            if hasattr(rx.msg, "time_boot_ms") and rx.msg.get_srcComponent() == 1:
                return rx.msg.time_boot_ms / 1000.0
        raise AssertionError("no sim-time stamped message before it")

    # --------------------------------------------------------------------------- sending
    def command(self, command: int, *params: float, timeout: float = 5.0) -> Any:
        """COMMAND_LONG to the vehicle; returns its COMMAND_ACK."""
        p = list(params) + [0.0] * (7 - len(params))
        since = len(self.log)
        self.mav.command_long_send(*self.target, command, 0, *p)
        return self.expect("COMMAND_ACK", lambda m: m.command == command, timeout, since,
                           what=f"COMMAND_ACK of {command}")

    def command_int(self, command: int, frame: int, params: tuple[float, ...], x: int, y: int,
                    z: float, timeout: float = 5.0) -> Any:
        p = list(params) + [0.0] * (4 - len(params))
        since = len(self.log)
        self.mav.command_int_send(*self.target, frame, command, 0, 0, *p, x, y, z)
        return self.expect("COMMAND_ACK", lambda m: m.command == command, timeout, since,
                           what=f"COMMAND_ACK of {command}")

    def set_param(self, name: str, value: float, int32: bool | None = None) -> Any:
        """PARAM_SET (INT32 bytewise when int32, or when value is an int); returns the echo."""
        as_int = isinstance(value, int) if int32 is None else int32
        wire = struct.unpack("<f", struct.pack("<i", int(value)))[0] if as_int else float(value)
        since = len(self.log)
        self.mav.param_set_send(*self.target, name.encode(), wire,
                                M.MAV_PARAM_TYPE_INT32 if as_int else M.MAV_PARAM_TYPE_REAL32)
        return self.expect("PARAM_VALUE", lambda m: m.param_id == name, 5.0, since,
                           what=f"PARAM_VALUE {name}")

    def get_param(self, name: str) -> float:
        since = len(self.log)
        self.mav.param_request_read_send(*self.target, name.encode(), -1)
        m = self.expect("PARAM_VALUE", lambda m: m.param_id == name, 5.0, since,
                        what=f"PARAM_VALUE {name}")
        if m.param_type == M.MAV_PARAM_TYPE_INT32:
            return struct.unpack("<i", struct.pack("<f", m.param_value))[0]
        return m.param_value

    def heartbeat(self, pred: Match | None = None, timeout: float = 5.0,
                  since: int | None = None) -> Any:
        """The vehicle's next HEARTBEAT (component 1) matching pred."""
        return self.expect("HEARTBEAT", lambda m: m.get_srcComponent() == 1
                           and (pred is None or pred(m)), timeout, since, what="HEARTBEAT")

    def gcs_heartbeats(self, on: bool = True, period_s: float = 1.0) -> None:
        """Send a ground station's HEARTBEAT (MAV_TYPE_GCS) every period_s from a thread of
        its own until called with on=False (which returns once the last one has left)."""
        if on and self._beater is None:
            quit_ = self._beating = threading.Event()

            def beat() -> None:
                while not quit_.is_set():
                    self.last_gcs_heartbeat = time.monotonic()   # (stamped before it leaves)
                    self.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                    quit_.wait(period_s)

            self._beater = threading.Thread(target=beat, name="gcs heartbeat", daemon=True)
            self._beater.start()
        elif not on and self._beater is not None:
            self._beating.set()
            self._beater.join()
            self._beater = None


def custom_mode(main: int, sub: int = 0) -> int:
    """PX4's custom_mode of a main/sub mode pair (as HEARTBEAT carries it)."""
    return (main << 16) | (sub << 24)


HOLD = custom_mode(4, 3)
MISSION = custom_mode(4, 4)
RTL = custom_mode(4, 5)
LAND = custom_mode(4, 6)
OFFBOARD = custom_mode(6)


def armed(hb: Any) -> bool:
    return bool(hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)


def connect(address: str, timeout: float = 10.0, **kw: Any) -> MavlinkClient:
    """A MavlinkClient on address once the vehicle's first HEARTBEAT has arrived (udpin
    clients answer whoever spoke last, so this also tells the connection where to send)."""
    c = MavlinkClient(address, **kw)
    try:
        hb = c.heartbeat(timeout=timeout, since=0)
    except AssertionError:
        c.close()
        raise
    c.target = (hb.get_srcSystem(), 1)
    return c


_reset_count = itertools.count(1)
FORCE = 21196.0   # param2 of ARM_DISARM: forced


def reset_vehicle(c: MavlinkClient) -> None:
    """Put a live vehicle back in its start state: forced disarm, parameters to their
    defaults (PREFLIGHT_STORAGE 2), reboot; each ACCEPTED.  The reserved param 7 differs every
    time: the vehicle answers a byte-identical command within 3 s as a retry, unacted."""
    for command, params in ((M.MAV_CMD_COMPONENT_ARM_DISARM, (0, FORCE)),
                            (M.MAV_CMD_PREFLIGHT_STORAGE, (2,)),
                            (M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, (1,))):
        p = list(params) + [0.0] * (6 - len(params)) + [float(next(_reset_count))]
        assert c.command(command, *p).result == M.MAV_RESULT_ACCEPTED, command
    pos = c.expect("LOCAL_POSITION_NED", since=c.mark())
    assert max(abs(pos.x), abs(pos.y), abs(pos.z)) < 0.01, "not back at its start"


# the GCS link's 50 Hz streams a test may not need (SET_MESSAGE_INTERVAL -1 stops one; the
# link keeps its rates across a reboot)
BUSY_STREAMS = (M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, M.MAVLINK_MSG_ID_ATTITUDE_TARGET,
                M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW)


def quiet(c: MavlinkClient, streams: Iterable[int] = BUSY_STREAMS) -> None:
    """Stop streams the test does not read: less for a loaded machine to carry."""
    for msg_id in streams:
        assert c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, -1).result == \
            M.MAV_RESULT_ACCEPTED


@pytest.fixture(autouse=True)
def _mavsdk_destroyed() -> Iterator[None]:
    """MAVSDK instances of the test destroyed at its end on this thread, never by the garbage
    collector on a reader thread (async_helpers.OPEN_MAVSDKS)."""
    yield
    helpers = sys.modules.get("async_helpers")
    if helpers is not None:
        helpers.destroy_mavsdks()


@pytest.fixture
def mavlink() -> Iterator[Callable[..., MavlinkClient]]:
    """connect(address, **kw) for this test; every connection is closed afterwards."""
    opened: list[MavlinkClient] = []

    def _connect(address: str, timeout: float = 10.0, wait_heartbeat: bool = True,
                 **kw: Any) -> MavlinkClient:
        c = connect(address, timeout, **kw) if wait_heartbeat else MavlinkClient(address, **kw)
        opened.append(c)
        return c

    yield _connect
    for c in opened:
        c.close()



@pytest.fixture(scope="module")
def vehicle(request: pytest.FixtureRequest) -> Iterator[Any]:
    """One live `sitl run` shared by a test module, at the module's SPEED_FACTOR (default 4)."""
    from live_vehicle import live_vehicle
    with live_vehicle(speed_factor=getattr(request.module, "SPEED_FACTOR", 4.0)) as v:
        yield v

# ------------------------------------------------------------------------ mission protocol
class Item(NamedTuple):
    """The fields of one MISSION_ITEM_INT a client sends (seq and mission_type: by position)."""

    frame: int
    command: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    current: int = 0
    autocontinue: int = 1


def item_of(m: Any) -> Item:
    return Item(m.frame, m.command, m.param1, m.param2, m.param3, m.param4, m.x, m.y, m.z,
                m.current, m.autocontinue)


def _f32(v: float) -> float | str:
    """v as MAVLink carries it (float32); NaN compares equal to NaN."""
    return "nan" if math.isnan(v) else struct.unpack("<f", struct.pack("<f", v))[0]


def wire(item: Item) -> tuple:
    """An item as it travels, field by field: what a download must return exactly."""
    return (item.frame, item.command, *(_f32(p) for p in item[2:6]), item.x, item.y,
            _f32(item.z), item.current, item.autocontinue)


def send_item(c: MavlinkClient, seq: int, it: Item, mission_type: int = 0) -> None:
    c.mav.mission_item_int_send(*c.target, seq, it.frame, it.command, it.current,
                                it.autocontinue, it.param1, it.param2, it.param3, it.param4,
                                it.x, it.y, it.z, mission_type)


def upload(c: MavlinkClient, items: list[Item], mission_type: int = 0,
           timeout: float = 10.0) -> Any:
    """The whole upload micro-service as a ground station runs it; returns the MISSION_ACK."""
    since = len(c.log)
    c.mav.mission_count_send(*c.target, len(items), mission_type)
    deadline = time.monotonic() + timeout
    answered = since
    while time.monotonic() < deadline:
        m = c.wait(("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"),
                   lambda m: m.mission_type == mission_type, deadline - time.monotonic(),
                   answered)
        if m is None:
            break
        answered = c.index_of(m) + 1
        if m.get_type() == "MISSION_ACK":
            return m
        send_item(c, m.seq, items[m.seq], mission_type)
    raise AssertionError(f"upload of {len(items)} items (type {mission_type}) did not finish")


def download(c: MavlinkClient, mission_type: int = 0, timeout: float = 5.0) -> list[Item]:
    """Every stored item of a mission type, requested one by one (then acknowledged)."""
    since = len(c.log)
    c.mav.mission_request_list_send(*c.target, mission_type)
    count = c.expect("MISSION_COUNT", lambda m: m.mission_type == mission_type, timeout, since)
    out = []
    for seq in range(count.count):
        since = len(c.log)
        c.mav.mission_request_int_send(*c.target, seq, mission_type)
        m = c.expect("MISSION_ITEM_INT", lambda m, seq=seq: m.seq == seq, timeout, since)
        assert m.mission_type == mission_type
        out.append(item_of(m))
    c.mav.mission_ack_send(*c.target, M.MAV_MISSION_ACCEPTED, mission_type)
    return out


def deg_e7(north_m: float, east_m: float, home: tuple[float, float, float] = HOME
           ) -> tuple[int, int]:
    """lat, lon (degE7) of a point north/east of home."""
    from sitl.sensors.geo import ned_to_geodetic

    lat, lon, _ = ned_to_geodetic(north_m, east_m, 0.0, *home)
    return int(round(lat * 1e7)), int(round(lon * 1e7))


# ------------------------------------------------------------------------ in-process vehicles
def scenario_text(vehicle: str = "seed_x", *, params: dict[str, float] | None = None,
                  noise: bool = False, seed: int = 0, position=None, velocity=None, euler=None,
                  body_rates=None, armed: bool = False, extra: str = "") -> str:
    """A scenario file's text for sitl.api.Sim: one vehicle file, its start, its parameters."""
    initial = {"position": position, "velocity": velocity, "euler": euler,
               "body_rates": body_rates}
    lines = [f'vehicle = "{(VEHICLE_FILES / f"{vehicle}.toml").as_posix()}"', f"seed = {seed}",
             "[run]", "duration = 1000.0", "[sensors]", f"noise = {str(noise).lower()}",
             "[initial]", f"armed = {str(armed).lower()}"]
    lines += [f"{k} = [{', '.join(repr(float(x)) for x in v)}]"
              for k, v in initial.items() if v is not None]
    if params:
        lines.append("[params]")
        lines += [f"{k} = {v!r}" for k, v in params.items()]
    return "\n".join(lines) + "\n" + extra


def api_sim(vehicle: str = "seed_x", *, count: int | None = None, **kw: Any):
    """A sitl.api.Sim of configs/vehicles/<vehicle>.toml built from a scenario file (the
    public way to set parameters, noise and the start state)."""
    from sitl.api import Sim

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "scenario.toml"
        path.write_text(scenario_text(vehicle, **kw))
        return Sim.from_scenario(path, count)

