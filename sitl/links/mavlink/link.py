"""One MAVLink link of one vehicle: streams on sim time, commands, and its services
(heartbeat, STATUSTEXT, parameters, missions, offboard: ``sitl.links.mavlink.services``).

Threads: the network thread calls ``receive`` (parse, queue) and ``heartbeat_floor``; the
simulation thread calls ``handle`` (act on a queued message) and ``on_tick`` (streams).  Every
send goes through one lock, so sequence numbers stay monotonic; nothing here ever blocks.
"""

from __future__ import annotations

import math
import threading
import time
import zlib
from collections.abc import Callable
from queue import SimpleQueue
from typing import Any

from pymavlink.dialects.v20 import common as mav

from sitl.autopilot import commands as cmds
from sitl.autopilot.modes import CommandResult, FlightMode, Refusal
from sitl.engine import limits
from sitl.engine.port import VehiclePort
from sitl.engine.snapshot import VehicleSnapshot
from sitl.links.mavlink import guard, px4, signing
from sitl.links.mavlink.codec import Encoder
from sitl.links.mavlink.endpoints import Endpoint, UdpEndpoint
from sitl.links.mavlink.messages import BUILDERS, DEFAULT_RATES_HZ, LinkContext, LinkProfile
from sitl.links.mavlink.services.heartbeat import HeartbeatService
from sitl.links.mavlink.services.missions import MissionService
from sitl.links.mavlink.services.offboard import OffboardService
from sitl.links.mavlink.services.params import ParamService
from sitl.links.mavlink.services.statustext import StatusTextService
from sitl.sensors.geo import geodetic_to_ned

MAX_DATAGRAM = 1400          # bytes; MAVSDK reads datagrams into a 2048-byte buffer
DUPLICATE_WINDOW_S = 3.0     # MAVSDK retries a command for about 2 s
INT32_MAX = 2**31 - 1
INBOX_MAX = 4096             # queued messages per Runtime inbox; more are dropped and counted
RECENT_MAX = 1024            # remembered commands for retry detection (oldest forgotten first)
RESULT = {None: mav.MAV_RESULT_ACCEPTED,
          Refusal.TEMPORARILY_REJECTED: mav.MAV_RESULT_TEMPORARILY_REJECTED,
          Refusal.DENIED: mav.MAV_RESULT_DENIED, Refusal.UNSUPPORTED: mav.MAV_RESULT_UNSUPPORTED}



def _int(v: float, default: int = -1) -> int:
    """int() of a command parameter that may be NaN or infinite."""
    return int(v) if math.isfinite(v) else default


def _nan_to_none(v: float) -> float | None:
    return None if v is None or math.isnan(v) else float(v)


class MavlinkLink:
    """A vehicle's MAVLink presence on one endpoint."""

    def __init__(self, endpoint: Endpoint, name: str, vehicle: int, sysid: int,
                 profile: LinkProfile, ctx: LinkContext, inbox: SimpleQueue,
                 port: VehiclePort, tlog: Any | None = None,
                 signing_key: bytes | None = None) -> None:
        self.endpoint = endpoint
        self.name = name
        self.vehicle = vehicle
        self.sysid = sysid
        self.profile = profile
        self.ctx = ctx
        self.inbox = inbox
        self.port = port
        self.tlog = tlog
        self._lock = threading.Lock()
        self._mav = Encoder(sysid, 1)
        self._parsers: dict[Any, mav.MAVLink] = {}
        self.intervals_us: dict[int, int] = {}
        self._next_due_us: dict[int, int] = {}
        self._earliest_due_us = 0
        self.restore_default_rates()
        self.last_snapshot: VehicleSnapshot | None = None
        self._last_state: tuple[bool, FlightMode] | None = None
        self._recent: dict[tuple, tuple[float, int, tuple]] = {}
        self.stats = guard.new_counters()
        self.signing_key = signing_key
        if signing_key is not None:
            signing.enable_outgoing(self._mav, signing_key, zlib.crc32(name.encode()))
        self.heartbeat = HeartbeatService(self)
        self.texts = StatusTextService(self)
        self.params = ParamService(self)
        self.missions = MissionService(self)
        self.offboard = OffboardService(self)
        self.send_heartbeat = self.heartbeat.send
        self.statustext = self.texts.statustext

    # ------------------------------------------------------------------------------ sending
    def send(self, msg: mav.MAVLink_message) -> None:
        with self._lock:
            buf = self._mav.encode(msg)
            self.endpoint.send(buf)
            self.stats["tx"] += 1
            if self.tlog is not None:
                self.tlog.write(buf)

    # -------------------------------------------------------------------------- streaming
    def restore_default_rates(self, msg_id: int | None = None) -> None:
        defaults = DEFAULT_RATES_HZ[self.profile]
        ids = [msg_id] if msg_id is not None else list(defaults)
        for mid in ids:
            hz = defaults.get(mid, 0.0)
            if hz > 0:
                self.intervals_us[mid] = int(round(1e6 / hz))
            else:
                self.intervals_us.pop(mid, None)
            self._next_due_us.pop(mid, None)
        self._earliest_due_us = 0

    def due(self, t_us: int) -> bool:
        """Is any stream (or the first snapshot) due at sim time t_us?"""
        return t_us >= self._earliest_due_us or self.last_snapshot is None

    def on_tick(self, t_us: int, snapshot: Callable[[], VehicleSnapshot],
                built: dict[int, tuple[mav.MAVLink_message, bytes]] | None = None) -> None:
        """Send every stream that is due at sim time t_us (simulation thread).

        ``built`` caches this tick's messages across the vehicle's links; the due packets go out
        together in as few datagrams as fit (MAVLink allows several packets per datagram).
        """
        if not self.due(t_us):
            return  # nothing due yet (most ticks at low rates)
        intervals = self.intervals_us
        next_due = self._next_due_us
        due = []
        earliest = None   # of the streams not due now (the due ones are rescheduled below)
        for mid in intervals:
            nd = next_due.get(mid, t_us)
            if nd <= t_us:
                due.append(mid)
            elif earliest is None or nd < earliest:
                earliest = nd
        snap = None
        if due or self.last_snapshot is None:
            snap = snapshot()
            state = (snap.armed, snap.mode)
            changed = state != self._last_state
            self._last_state = state
            self.last_snapshot = snap
            if changed:
                self.send_heartbeat(snap)  # tell clients about arming and mode changes at once
        if not due or snap is None:
            self._earliest_due_us = t_us if earliest is None else earliest
            return
        cache = built if built is not None else {}
        out = bytearray()
        with self._lock:
            for mid in due:
                iv = intervals[mid]
                nxt = next_due.get(mid, t_us) + iv
                nxt = next_due[mid] = nxt if nxt > t_us else t_us + iv  # no burst after a gap
                if earliest is None or nxt < earliest:
                    earliest = nxt
                entry = cache.get(mid)
                if entry is None or self.signing_key is not None:  # build and pack (signed:
                    # the signature covers the sequence number, so no resequencing)
                    msg = entry[0] if entry is not None else BUILDERS[mid](snap, self.ctx)
                    buf = self._mav.encode(msg)
                    cache[mid] = (msg, buf)
                else:  # same message on another link: only the sequence number differs
                    buf = self._mav.resequence(entry[1], entry[0].crc_extra)
                if len(out) + len(buf) > MAX_DATAGRAM:
                    self.endpoint.send(bytes(out))
                    out.clear()
                out += buf
                if self.tlog is not None:
                    self.tlog.write(buf)
            self.stats["tx"] += len(due)
            if out:
                self.endpoint.send(bytes(out))
        self._earliest_due_us = t_us if earliest is None else earliest

    def heartbeat_floor(self) -> None:
        """Network thread: the 1 Hz wall-clock heartbeat floor and the counters report."""
        self.heartbeat.on_wall()
        self.texts.on_wall()

    # -------------------------------------------------------------------------- receiving
    def receive(self, data: bytes, peer: Any) -> None:
        """Network thread: parse bytes from a peer, queue valid messages for the sim thread."""
        stats = self.stats
        parser = self._parsers.get(peer)
        if parser is None:
            if len(self._parsers) > 64:   # peers come and go (or are spoofed): start afresh
                self._parsers.clear()
            if self.signing_key is not None:
                parser = signing.VerifyingParser(self.signing_key, self.sysid)
            else:
                parser = mav.MAVLink(None, srcSystem=self.sysid, srcComponent=1)
                parser.robust_parsing = True
            self._parsers[peer] = parser
        try:
            msgs = parser.parse_buffer(data) or []
        except Exception:  # pymavlink raises on some malformed input even when robust
            msgs = []
            stats["rx_bad"] += 1
            self.ctx.rx_errors += 1
            parser.buf, parser.buf_index = bytearray(), 0
        if isinstance(self.endpoint, UdpEndpoint) and parser.buf_len():
            # a frame never spans datagrams: a truncated tail must not swallow the next one
            stats["rx_bad"] += 1
            self.ctx.rx_errors += 1
            parser.buf, parser.buf_index = bytearray(), 0
            parser.expected_length = mav.HEADER_LEN_V1 + 2
        for msg in msgs:
            kind = msg.get_type()
            if kind == "BAD_DATA":
                stats["rx_bad"] += 1
                self.ctx.rx_errors += 1
                continue
            stats["rx"] += 1
            self.ctx.rx_total += 1
            if self.tlog is not None:
                self.tlog.write(msg.get_msgbuf())
            if kind.startswith("UNKNOWN_"):
                stats["rx_unknown"] += 1
                continue
            if msg._msgbuf[0] == mav.PROTOCOL_MARKER_V1:
                stats["rx_mavlink1"] += 1
            if msg.get_srcSystem() == 0:
                stats["rx_ignored"] += 1
                continue
            if self.signing_key is not None and not msg._signed and \
                    signing.needs_signature(kind):
                stats["rx_unsigned"] += 1   # unsigned or wrongly signed: never acted on
                self.ctx.rx_rejected += 1
                continue
            if self.inbox.qsize() >= INBOX_MAX:
                stats["rx_dropped"] += 1
                self.ctx.rx_dropped += 1
                continue
            self.inbox.put((self, msg))

    def refused(self) -> None:
        """Count a message refused for its content (bad value, unknown name, ...)."""
        self.stats["rx_refused"] += 1
        self.ctx.rx_refused += 1

    def _for_us(self, target_system: int, target_component: int | None = None) -> bool:
        ok = target_system in (0, self.sysid) and target_component in (None, 0, 1)
        if not ok:
            self.stats["rx_ignored"] += 1
        return ok

    # --------------------------------------------------------------- acting (sim thread)
    def handle(self, msg: mav.MAVLink_message) -> None:
        """Act on one received message (simulation thread)."""
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            self.heartbeat.handle(msg)
        elif kind in ("COMMAND_LONG", "COMMAND_INT"):
            if self._for_us(msg.target_system, msg.target_component):
                self._command(msg)
        elif kind == "SET_MODE":
            if self._for_us(msg.target_system):
                main, sub = (msg.custom_mode >> 16) & 0xFF, (msg.custom_mode >> 24) & 0xFF
                self._run(self._mode_command(float(msg.base_mode), main, sub))
        elif kind in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            if self._for_us(msg.target_system, msg.target_component):
                self.params.handle(msg)
        elif kind.startswith("MISSION_") and kind not in ("MISSION_ACK", "MISSION_CURRENT",
                                                          "MISSION_ITEM_REACHED"):
            if self._for_us(msg.target_system, msg.target_component):
                self.missions.handle(msg)
        elif kind in ("SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT",
                      "SET_ATTITUDE_TARGET"):
            if self._for_us(msg.target_system, msg.target_component):
                self.offboard.handle(msg)

    def _ack(self, msg: mav.MAVLink_message, result: int) -> None:
        self.send(mav.MAVLink_command_ack_message(msg.command, result, 0, 0,
                                                  msg.get_srcSystem(), msg.get_srcComponent()))

    def _command(self, msg: mav.MAVLink_message) -> None:
        key = (msg.get_srcSystem(), msg.get_srcComponent(), msg.get_msgId(),
               bytes(msg.get_payload() or b""))
        now = time.monotonic()
        recent_cmds = self._recent
        while recent_cmds:   # oldest first (insertion order): O(1) per command under a flood
            oldest = next(iter(recent_cmds))
            if now - recent_cmds[oldest][0] <= DUPLICATE_WINDOW_S and \
                    len(recent_cmds) < RECENT_MAX:
                break
            del recent_cmds[oldest]
        port = self.port
        recent = self._recent.get(key)
        if recent is not None and recent[2] == (port.armed, port.mode) and \
                msg.command != mav.MAV_CMD_INJECT_FAILURE:  # faults: idempotent, may toggle
            # a retry (same bytes, nothing changed since): answer again, act once
            self._ack(msg, recent[1])
            return
        result = self._command_result(msg)
        if result != mav.MAV_RESULT_ACCEPTED:
            self.refused()
        self._recent.pop(key, None)
        self._recent[key] = (now, result, (port.armed, port.mode))
        self._ack(msg, result)
        self._after_ack(msg, result)

    def _run(self, cmd: cmds.Command | CommandResult) -> int:
        if isinstance(cmd, CommandResult):
            res = self.port.refuse(cmd)
        else:
            res = self.port.command(cmd)
        return RESULT[res.refusal] if not res.accepted else mav.MAV_RESULT_ACCEPTED

    def _mode_command(self, base: float, main: int, sub: int) -> cmds.Command | CommandResult:
        if not _int(base, 0) & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return CommandResult.refuse(Refusal.UNSUPPORTED, "Set mode denied: only PX4 custom modes")
        mode = px4.mode_from_px4(main, sub)
        if isinstance(mode, str):
            return CommandResult.refuse(Refusal.TEMPORARILY_REJECTED, mode)
        return cmds.SetMode(mode)

    def _command_result(self, msg: mav.MAVLink_message) -> int:
        c = msg.command
        p = [msg.param1, msg.param2, msg.param3, msg.param4]
        is_int = msg.get_type() == "COMMAND_INT"
        if is_int:
            x, y, z = msg.x, msg.y, msg.z
            lat = None if x == INT32_MAX else x * 1e-7
            lon = None if y == INT32_MAX else y * 1e-7
            frame = msg.frame
        else:
            lat, lon, z = _nan_to_none(msg.param5), _nan_to_none(msg.param6), msg.param7
            frame = mav.MAV_FRAME_GLOBAL
        snap = self.last_snapshot
        if c == mav.MAV_CMD_COMPONENT_ARM_DISARM:
            force = abs(p[1] - 21196.0) < 0.5 if math.isfinite(p[1]) else False
            return self._run(cmds.Arm(force) if p[0] == p[0] and p[0] > 0.5 else cmds.Disarm(force))
        if c == mav.MAV_CMD_DO_SET_MODE:
            return self._run(self._mode_command(p[0] if p[0] == p[0] else 0.0, _int(p[1]),
                                                    _int(p[2], 0)))
        if c == mav.MAV_CMD_NAV_TAKEOFF:
            alt = None
            if z == z and snap is not None:
                alt = float(z) - snap.home_alt_m
                if not math.isfinite(alt) or alt <= 0.0:
                    return self._run(CommandResult.refuse(
                        Refusal.DENIED, f"Takeoff denied: altitude {z:g} m AMSL is not above home"))
                if alt > limits.MAX_ALTITUDE_M:
                    return self._run(CommandResult.refuse(
                        Refusal.DENIED, f"Takeoff denied: {alt:.3g} m above home is too high"))
            return self._run(cmds.Takeoff(alt))
        if c == mav.MAV_CMD_NAV_LAND:
            return self._run(cmds.Land())
        if c == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self._run(cmds.ReturnToLaunch())
        if c == mav.MAV_CMD_DO_REPOSITION:
            if not _int(p[1], 0) & 1:
                return mav.MAV_RESULT_UNSUPPORTED  # PX4: needs MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
            return self._run(self._reposition(p, lat, lon, z, frame,
                                                   self.port.params["MPC_XY_VEL_MAX"]))
        if c == mav.MAV_CMD_DO_CHANGE_SPEED:
            if not (p[1] == p[1] and p[1] > 0):
                return mav.MAV_RESULT_ACCEPTED  # -1 / NaN: no change
            return self._run(cmds.ChangeSpeed(float(p[1])))
        if c == mav.MAV_CMD_DO_SET_HOME:
            if (p[0] == p[0] and p[0] > 0.5) or lat is None or lon is None:
                return self._run(cmds.SetHome())
            if not (math.isfinite(lat) and math.isfinite(lon) and abs(lat) <= 90
                    and abs(lon) <= 180):
                return self._run(CommandResult.refuse(Refusal.DENIED,
                                                           "Set home denied: bad coordinates"))
            n, e, d = self._to_ned(lat, lon, z, frame)
            problem = limits.position_problem(n, e, d)
            if problem is not None:
                return self._run(CommandResult.refuse(Refusal.DENIED,
                                                           f"Set home denied: {problem}"))
            return self._run(cmds.SetHome(n, e, d))
        if c == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            return self._set_interval(_int(p[0]), p[1])
        if c == mav.MAV_CMD_REQUEST_MESSAGE:
            return mav.MAV_RESULT_ACCEPTED if _int(p[0]) in BUILDERS else mav.MAV_RESULT_DENIED
        if c == mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return mav.MAV_RESULT_ACCEPTED
        if c == mav.MAV_CMD_MISSION_START:
            return self._run(cmds.StartMission(_int(p[0], 0)))
        if c == mav.MAV_CMD_DO_SET_MISSION_CURRENT:
            res = self.port.command(cmds.SetMissionCurrent(_int(p[0])))
            return mav.MAV_RESULT_ACCEPTED if res.accepted else mav.MAV_RESULT_DENIED
        if c == mav.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN:
            if _int(p[0]) == 1:
                return self._run(cmds.Reboot())
            if _int(p[0], 0) == 0:
                return mav.MAV_RESULT_ACCEPTED
            return self._run(CommandResult.refuse(
                Refusal.UNSUPPORTED, "Shutdown not supported: stop the simulator instead"))
        if c == mav.MAV_CMD_PREFLIGHT_STORAGE:
            if _int(p[0]) != 2:   # 2: reset parameters to their defaults (PX4); 0/1: no-op
                return mav.MAV_RESULT_ACCEPTED if _int(p[0]) in (0, 1) else \
                    mav.MAV_RESULT_UNSUPPORTED
            return self._run(cmds.ResetParams())
        if c == mav.MAV_CMD_INJECT_FAILURE:
            return self._run(self._inject_failure(p))
        if c == mav.MAV_CMD_DO_FLIGHTTERMINATION:
            if p[0] == p[0] and p[0] > 0.5:
                return self._run(cmds.Terminate())
            return mav.MAV_RESULT_ACCEPTED
        return mav.MAV_RESULT_UNSUPPORTED

    def _after_ack(self, msg: mav.MAVLink_message, result: int) -> None:
        if result != mav.MAV_RESULT_ACCEPTED:
            return
        snap = self.port.snapshot()
        if msg.command == mav.MAV_CMD_REQUEST_MESSAGE:
            self.send(BUILDERS[int(msg.param1)](snap, self.ctx))
        elif msg.command == mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self.send(BUILDERS[mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION](snap, self.ctx))

    def _inject_failure(self, p: list[float]) -> cmds.Command:
        """MAV_CMD_INJECT_FAILURE: param1 unit, param2 type, param3 instance (PX4's motor
        number for motors, translated to the vehicle file's numbering)."""
        unit, ftype, inst = _int(p[0]), _int(p[1]), _int(p[2], 0)
        order = self.ctx.motor_order
        if unit == mav.FAILURE_UNIT_SYSTEM_MOTOR and 1 <= inst <= len(order):
            inst = order[inst - 1] + 1
        return cmds.InjectFailure(unit, ftype, inst)

    def _set_interval(self, msg_id: int, interval_us: float) -> int:
        if msg_id not in BUILDERS or interval_us != interval_us:
            return mav.MAV_RESULT_FAILED
        if math.isinf(interval_us):
            return mav.MAV_RESULT_DENIED
        self._earliest_due_us = 0
        if interval_us < 0:
            self.intervals_us.pop(msg_id, None)
            self._next_due_us.pop(msg_id, None)
        elif interval_us == 0:
            self.restore_default_rates(msg_id)
        else:
            self.intervals_us[msg_id] = max(1, int(interval_us))
            self._next_due_us.pop(msg_id, None)
        return mav.MAV_RESULT_ACCEPTED

    def _to_ned(self, lat: float, lon: float, alt: float, frame: int) -> tuple[float, float, float]:
        c = self.ctx
        snap = self.last_snapshot
        if alt != alt:
            alt_amsl = math.nan
        elif frame in (mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
            alt_amsl = alt + (snap.home_alt_m if snap else c.home_alt_m)
        else:
            alt_amsl = alt
        n, e, d = geodetic_to_ned(lat, lon, 0.0 if alt_amsl != alt_amsl else alt_amsl,
                                  c.home_lat_deg, c.home_lon_deg, c.home_alt_m)
        return n, e, (math.nan if alt_amsl != alt_amsl else d)

    def _reposition(self, p: list[float], lat: float | None, lon: float | None, z: float,
                    frame: int, speed_max_mps: float = math.inf) -> cmds.Command | CommandResult:
        n = e = d = None
        if lat is not None and lon is not None:
            if not (math.isfinite(lat) and math.isfinite(lon) and abs(lat) <= 90 and abs(lon) <= 180):
                return CommandResult.refuse(Refusal.DENIED, "Reposition denied: bad coordinates")
            n, e, dd = self._to_ned(lat, lon, z, frame)
            d = None if dd != dd else dd
        elif z == z:
            _, _, dd = self._to_ned(self.ctx.home_lat_deg, self.ctx.home_lon_deg, z, frame)
            d = dd
        problem = limits.position_problem(*(math.nan if v is None else v for v in (n, e, d)))
        if problem is not None:
            return CommandResult.refuse(Refusal.DENIED, f"Reposition denied: target {problem}")
        speed = p[0] if p[0] == p[0] and p[0] > 0 else None
        if speed is not None:
            speed = min(speed, speed_max_mps)   # a silly speed is clamped, as PX4 does
        yaw = p[3] if math.isfinite(p[3]) else None
        return cmds.Reposition(n, e, d, speed, yaw)
