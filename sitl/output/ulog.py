"""ULog flight logs, one file per flight, where and as PX4's logger writes them.

A flight is arming to disarming (PX4's default ``SDLOG_MODE`` 0); with ``from_boot`` the first
log starts at boot and ends at the first disarm (``SDLOG_MODE`` 1).  Files go to
``<vehicle dir>/log/<YYYY-MM-DD>/<HH_MM_SS>.ulg`` (UTC of the log's start: the run's wall-clock
epoch plus sim time, the clock of the .tlog).  Timestamps inside are us of sim time.

``ULogRecorder`` is a tick hook (``HookOrder.LOGS``): each control period it copies one row of
numbers per logging vehicle (one numpy block for all vehicles), takes the vehicle's new notices
from its outbox reader (logged strings) and notices parameter changes.  The rows become 'D'
records on the flusher thread of ``sitl.output.logfile`` (numpy structured arrays, one per
topic, merged in time order), written as whole messages at least every 0.5 s of wall-clock
time: after a SIGKILL the file opens with pyulog up to the last flush; a full disk is told
once and the flight goes on.
"""

from __future__ import annotations

import datetime
import os
import platform
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sitl.autopilot.modes import Notice, Severity
from sitl.autopilot.parameters import Parameters, ParamType
from sitl.output import ulog_format as fmt
from sitl.output.logfile import LogFile
from sitl.output.ulog_topics import (
    MAX_OUTPUTS, NAV_STATE, R_ACC, R_ARMED, R_BAT, R_CRASHED, R_EPH, R_EST, R_GYRO, R_LANDED,
    R_NAV, R_OUT, R_ROT, R_SP, R_T, ROW_DIM, TOPICS, VehicleInfo,
)

if TYPE_CHECKING:
    from sitl.engine.port import VehiclePort
    from sitl.engine.simulation import Simulation

_OPEN: set[Path] = set()          # logs being written now (log download lists, never erases)
_OPEN_LOCK = threading.Lock()


def log_files(root: Path) -> list[Path]:
    """Every ULog under a vehicle's directory, oldest first (PX4's log/<date>/<time>.ulg)."""
    return sorted((root / "log").glob("*/*.ulg"))


def is_open(path: Path) -> bool:
    """Is this log still being written?"""
    with _OPEN_LOCK:
        return path in _OPEN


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


class ULogWriter:
    """One ULog file: definitions at open, then data as whole messages."""

    def __init__(self, path: Path, start_us: int, info: VehicleInfo, system: SystemInfo,
                 params: Parameters) -> None:
        self.path = path
        self.info = info
        self.file = LogFile(path, "Flight log", truncate=True, whole=fmt.whole_messages)
        self.file.pre_flush = self._format   # rows become records on the flusher thread
        self._lock = threading.Lock()
        self._rows: list[np.ndarray] = []
        self._extra: list[tuple[int, bytes]] = []   # (t_us, 'L' or 'P' message)
        self._prev: np.ndarray | None = None        # the last row of the previous flush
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
        with _OPEN_LOCK:
            _OPEN.add(path)

    def record(self, row: np.ndarray) -> None:
        """One control period's row (simulation thread)."""
        with self._lock:
            self._rows.append(row)

    def log(self, t_us: int, severity: int, text: str) -> None:
        """A logged string (a notice)."""
        with self._lock:
            self._extra.append((t_us, fmt.logging(severity, t_us, text)))

    def param_changed(self, t_us: int, name: str, value: float) -> None:
        """A parameter's new value, logged where it changed."""
        with self._lock:
            self._extra.append((t_us, fmt.parameter(name, value, name in self._int)))

    def _format(self) -> None:
        """The rows since the last flush as records of every topic, in time order, with the
        strings and parameter changes among them; one sync marker after."""
        with self._lock:
            rows, self._rows = self._rows, []
            extra, self._extra = self._extra, []
        blocks = []
        if rows:
            new = np.vstack(rows)
            ext = new if self._prev is None else np.vstack((self._prev, new))
            skip = 0 if self._prev is None else 1
            self._prev = new[-1:]
            for k, topic in enumerate(TOPICS):
                picked = ext[topic.due(ext)[skip:].nonzero()[0] + skip]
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
        with _OPEN_LOCK:
            _OPEN.discard(self.path)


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
        self._orders = [np.asarray(o, int)[:MAX_OUTPUTS] for o in motor_orders]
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
                           float(sim.battery.capacity_mah[k]), self._systems[k].sysid)

    def __call__(self, sim: Simulation) -> None:
        block = None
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
            if block is None:
                block = self._block(sim)
            self._row(sim, k, block)
            w.record(block[k])
            self._tell(sim.t_us, k, w, events)

    def _start(self, sim: Simulation, k: int, root: Path) -> ULogWriter | None:
        path = self._path(root, sim.t_us)
        w = ULogWriter(path, sim.t_us, self._info[k], self._systems[k], self._ports[k].params)
        self._param_seen[k] = (self._ports[k].params, self._ports[k].params.version)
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

    def _block(self, sim: Simulation) -> np.ndarray:
        """The rows of every vehicle now: one copy per source array."""
        s, bat = sim.sensors, sim.battery
        block = np.empty((sim.n, ROW_DIM))
        block[:, R_T] = sim.t_us
        block[:, R_EST:R_ACC] = sim.estimator.estimate
        block[:, R_ACC:R_GYRO] = s.accel_frd_mps2
        block[:, R_GYRO:R_SP] = s.gyro_frd_radps
        block[:, R_SP:R_OUT] = sim.setpoints
        block[:, R_OUT:R_ROT] = sim.ctrl_out
        block[:, R_BAT] = bat.voltage_v
        block[:, R_BAT + 1] = bat.current_a
        block[:, R_BAT + 2] = bat.consumed_mah
        block[:, R_BAT + 3] = bat.remaining
        block[:, R_EPH] = s.gps_eph_m
        return block

    def _row(self, sim: Simulation, k: int, block: np.ndarray) -> None:
        """The vehicle's own columns: outputs in PX4's motor order, discrete states."""
        ap, m = sim.autopilots[k], sim.models[k]
        order = self._orders[k]
        rot = block[k, R_ROT:R_ROT + MAX_OUTPUTS]
        rot[:] = 0.0
        rot[:len(order)] = sim.bodies.rotor_speed_radps[k, order] / (m.max_speed_radps or 1.0)
        block[k, R_ARMED] = ap.armed
        block[k, R_NAV] = NAV_STATE.get(ap.mode, 4)
        block[k, R_LANDED] = int(ap.landed_state)
        block[k, R_CRASHED] = ap.crashed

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


def vehicle_dir(log_dir: Path, sysid: int) -> Path:
    """A vehicle's directory under the run's log directory (its ULogs go to <it>/log/)."""
    return Path(os.fspath(log_dir)) / f"vehicle{sysid}"
