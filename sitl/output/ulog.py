"""ULog flight logs, one file per flight, where and as PX4's logger writes them.

A flight is arming to disarming (PX4's default ``SDLOG_MODE`` 0); with ``from_boot`` the first
log starts at boot and ends at the first disarm (``SDLOG_MODE`` 1).  Files go to
``<vehicle dir>/log/<YYYY-MM-DD>/<HH_MM_SS>.ulg`` (UTC of the log's start: the run's wall-clock
epoch plus sim time, the clock of the .tlog).  Timestamps inside are us of sim time.

``ULogRecorder`` is a tick hook (``HookOrder.LOGS``): each control period it copies the IMU into
a preallocated row of each logging vehicle, and everything else at the start of every 20 ms and
when a discrete state changes (``sitl.output.ulog_topics``); it takes the vehicle's new notices
from its outbox reader (logged strings) and notices parameter changes.  The rows become 'D'
records on the flusher thread of ``sitl.output.logfile`` (numpy structured arrays, one per
topic, merged in time order), written as whole messages at least every 0.5 s of wall-clock
time: after a SIGKILL the file opens with pyulog up to the last flush; a full disk is told
once and the flight goes on.
"""

from __future__ import annotations

import datetime
import platform
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sitl.autopilot.modes import Notice, Severity
from sitl.autopilot.parameters import Parameters, ParamType
from sitl.output import log_dirs
from sitl.output import ulog_format as fmt
from sitl.output.logfile import LogFile
from sitl.output.ulog_topics import (
    FULL_ROW_US, I_ACC, I_GYRO, I_T, IMU_DIM, NAV_STATE, R_ACC, R_ARMED, R_BAT, R_CRASHED,
    R_EPH, R_EST, R_MAN, R_MAN_ALIVE, R_OUT, R_ROT, R_SP, R_T, ROW_DIM, TOPICS,
    VehicleInfo,
)

if TYPE_CHECKING:
    from sitl.engine.port import VehiclePort
    from sitl.engine.simulation import Simulation

@dataclass(frozen=True)
class SystemInfo:
    """The 'I' messages of a log (PX4's keys)."""

    sysid: int
    ver_sw_release: int          # PX4's encoding: major << 24 | minor << 16 | patch << 8 | type
    ver_sw: str = "sitl"

    def messages(self) -> list[bytes]:
        """The information messages, PX4's keys and types."""
        return [fmt.info_string("sys_name", "PX4"), fmt.info_string("ver_hw", "PX4_SITL"),
                fmt.info_string("ver_sw", self.ver_sw),
                fmt.info_string("ver_sw_branch", "sitl"),
                fmt.info_int("ver_sw_release", "uint32_t", self.ver_sw_release),
                fmt.info_string("sys_os_name", platform.system() or "Linux"),
                fmt.info_string("sys_toolchain", "Python"),
                fmt.info_string("sys_toolchain_ver", platform.python_version()),
                fmt.info_string("sys_mcu", "SITL"),
                fmt.info_string("sys_uuid", f"{0x5117 << 32 | self.sysid:024X}"),
                fmt.info_int("time_ref_utc", "int32_t", 0)]


class _Rows:
    """A growing float64 buffer of rows, filled in place (under the writer's lock)."""

    def __init__(self, width: int, capacity: int = 1024) -> None:
        self.a = np.empty((capacity, width))
        self.n = 0

    def next(self) -> np.ndarray:
        """The next row to fill."""
        if self.n == len(self.a):
            self.a = np.concatenate((self.a, np.empty_like(self.a)))
        self.n += 1
        return self.a[self.n - 1]

    def take(self) -> np.ndarray:
        """Every row so far; the buffer starts afresh."""
        out, self.a, self.n = self.a[:self.n], np.empty_like(self.a), 0
        return out


class ULogWriter:
    """One ULog file: definitions at open, then data as whole messages."""

    def __init__(self, path: Path, start_us: int, info: VehicleInfo, system: SystemInfo,
                 params: Parameters) -> None:
        self.path = path
        self.info = info
        self.file = LogFile(path, "Flight log", truncate=True, whole=fmt.whole_messages)
        self.file.pre_flush = self._format   # rows become records on the flusher thread
        self.lock = threading.Lock()   # held while a row is filled
        self.full, self.imu = _Rows(ROW_DIM), _Rows(IMU_DIM)
        self._extra: list[tuple[int, bytes]] = []   # (t_us, 'L' or 'P' message)
        self._prev: list[np.ndarray | None] = [None, None]   # last full, IMU row flushed
        self._dtypes = [fmt.record_dtype(t.fields) for t in TOPICS]
        self.params = {name: float(params[name]) for name in params}
        self._int = {name for name in params
                     if params.definition(name).type is ParamType.INT32}
        head = [fmt.file_header(start_us), fmt.flag_bits()]
        head += [fmt.format_message(t.name, t.fields) for t in TOPICS]
        head += system.messages()
        head += [fmt.parameter(n, v, n in self._int) for n, v in self.params.items()]
        head += [fmt.add_subscription(k, t.name) for k, t in enumerate(TOPICS)]
        self.file.append(b"".join(head))
        log_dirs.opened(path)

    def log(self, t_us: int, severity: int, text: str) -> None:
        """A logged string (a notice)."""
        with self.lock:
            self._extra.append((t_us, fmt.logging(severity, t_us, text)))

    def param_changed(self, t_us: int, name: str, value: float) -> None:
        """A parameter's new value, logged where it changed."""
        with self.lock:
            self._extra.append((t_us, fmt.parameter(name, value, name in self._int)))

    def _format(self) -> None:
        """The rows since the last flush as records of every topic, in time order, with the
        strings and parameter changes among them; one sync marker after."""
        with self.lock:
            rows = [self.full.take(), self.imu.take()]
            extra, self._extra = self._extra, []
        blocks = []
        ext = []
        for j, new in enumerate(rows):   # each with the last row of the previous flush
            prev = self._prev[j]
            ext.append(new if prev is None or not len(new) else np.vstack((prev, new)))
            if len(new):
                self._prev[j] = new[-1:].copy()
        for k, topic in enumerate(TOPICS):
            src = ext[1 if topic.imu else 0]
            skip = 1 if len(src) > len(rows[1 if topic.imu else 0]) else 0
            picked = src[topic.due(src)[skip:].nonzero()[0] + skip]
            if not len(picked):
                continue
            rec = fmt.empty_records(self._dtypes[k], k, len(picked))
            topic.fill(rec, picked, self.info)
            blocks.append((picked[:, R_T], rec.view(np.uint8).reshape(len(rec), -1)))
        for t_us, msg in extra:
            blocks.append((np.array([float(t_us)]), np.frombuffer(msg, np.uint8)[None, :]))
        if blocks:
            self.file.append(fmt.interleave(blocks) + fmt.sync())

    def close(self) -> None:
        self.file.close()
        log_dirs.closed(self.path)


class ULogRecorder:
    """Tick hook: a ULog per flight of each vehicle that has a directory."""

    def __init__(self, sim: Simulation, ports: Sequence[VehiclePort],
                 roots: Sequence[Path | None], systems: Sequence[SystemInfo],
                 motor_orders: Sequence[Sequence[int]], wall_epoch_us: int,
                 from_boot: bool = False) -> None:
        self._ports = ports
        self._roots = roots
        self._systems = systems
        self._epoch_us = wall_epoch_us
        self._orders = motor_orders
        self._disc: list[tuple | None] = [None] * len(ports)   # discrete states of the last row
        self._full_bucket = -1
        self._readers = [p.notices(replay=False) for p in ports]
        self._writers: list[ULogWriter | None] = [None] * len(ports)
        self._boot = [from_boot and root is not None for root in roots]
        self._failed = [False] * len(ports)
        self._param_seen: list[tuple[Parameters | None, int]] = [(None, -1)] * len(ports)
        self._info = [self._vehicle_info(sim, k) for k in range(len(ports))]

    def _vehicle_info(self, sim: Simulation, k: int) -> VehicleInfo:
        m = sim.models[k]
        lat0, lon0, alt0 = self._ports[k].origin
        return VehicleInfo(lat0, lon0, alt0, m.max_thrust_n, m.n_rotors, m.battery_cells,
                           float(sim.battery.capacity_mah[k]), self._systems[k].sysid,
                           tuple(self._orders[k]), m.max_speed_radps)

    def __call__(self, sim: Simulation) -> None:
        bucket = sim.t_us // FULL_ROW_US
        full_due, self._full_bucket = bucket != self._full_bucket, bucket
        for k, root in enumerate(self._roots):
            if root is None:
                continue
            armed = sim.autopilots[k].armed
            w = self._writers[k]
            if w is None and (armed or self._boot[k]) and not self._failed[k]:
                w = self._start(sim, k, root)
            elif w is not None and not armed and not self._boot[k]:
                self._stop(k)
                w = None
            if armed:
                self._boot[k] = False   # from boot until the first disarm
            else:
                self._failed[k] = False   # a log that failed is tried again next flight
            events = self._readers[k].take() if self._readers[k] else ()
            if w is None:
                continue
            self._record(sim, k, w, full_due)
            self._tell(sim.t_us, k, w, events)

    def _start(self, sim: Simulation, k: int, root: Path) -> ULogWriter | None:
        path = self._path(root, sim.t_us)
        w = ULogWriter(path, sim.t_us, self._info[k], self._systems[k], self._ports[k].params)
        self._param_seen[k] = (self._ports[k].params, self._ports[k].params.version)
        self._disc[k] = None   # a log starts with a full row
        self._writers[k] = w
        return w

    def _path(self, root: Path, t_us: int) -> Path:
        """log/<date>/<time>.ulg of the log's start (UTC); a name taken moves a second on."""
        start = datetime.datetime.fromtimestamp((self._epoch_us + t_us) / 1e6,
                                                datetime.timezone.utc)
        while True:
            path = root / "log" / start.strftime("%Y-%m-%d") / start.strftime("%H_%M_%S.ulg")
            if not path.exists():
                return path
            start += datetime.timedelta(seconds=1)

    def _stop(self, k: int) -> None:
        w = self._writers[k]
        self._writers[k] = None
        if w is not None:
            w.close()

    def _record(self, sim: Simulation, k: int, w: ULogWriter, full_due: bool) -> None:
        """The IMU row of vehicle k, and its full row when due or a discrete state changed."""
        ap, s = sim.autopilots[k], sim.sensors
        disc = (ap.armed, NAV_STATE.get(ap.mode, 4), int(ap.landed_state), ap.crashed)
        with w.lock:
            imu = w.imu.next()
            imu[I_T] = sim.t_us
            imu[I_ACC:I_GYRO] = s.accel_frd_mps2[k]
            imu[I_GYRO:] = s.gyro_frd_radps[k]
            if not full_due and disc == self._disc[k]:
                return
            self._disc[k] = disc
            bat = sim.battery
            row = w.full.next()
            row[R_T] = sim.t_us
            row[R_EST:R_ACC] = sim.estimator.estimate[k]
            row[R_ACC:R_SP] = imu[I_ACC:]
            row[R_SP:R_OUT] = sim.setpoints[k]
            row[R_OUT:R_ROT] = sim.ctrl_out[k]
            rotors = sim.bodies.rotor_speed_radps[k]
            row[R_ROT:R_ROT + len(rotors)] = rotors
            row[R_BAT:R_EPH + 1] = (bat.voltage_v[k], bat.current_a[k], bat.consumed_mah[k],
                                    bat.remaining[k], s.gps_eph_m[k])
            row[R_ARMED:R_CRASHED + 1] = disc
            man = ap.state.manual
            sticks = man.sticks
            row[R_MAN:R_MAN_ALIVE + 1] = (sticks.pitch, sticks.roll, sticks.throttle,
                                          sticks.yaw, man.seen, man.alive)

    def _tell(self, t_us: int, k: int, w: ULogWriter, events) -> None:
        """Notices as logged strings; parameter changes; a log that stopped, told once."""
        for e in events:
            if isinstance(e, Notice):
                w.log(t_us, int(e.severity), e.text)
        params = self._ports[k].params
        seen, version = self._param_seen[k]
        if params is not seen or params.version != version:
            self._param_seen[k] = (params, params.version)
            for name in params:
                value = float(params[name])
                if w.params.get(name) != value:
                    w.params[name] = value
                    w.param_changed(t_us, name, value)
        if not w.file.ok:
            self._stop(k)
            self._failed[k] = True
            self._boot[k] = False
            self._ports[k].notify(w.file.notice_text(), Severity.CRITICAL)

    def close(self) -> None:
        """Close every open log (at shutdown)."""
        for k in range(len(self._writers)):
            self._stop(k)
