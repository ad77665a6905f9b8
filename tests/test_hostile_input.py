"""Hostile input at a live vehicle in flight: fuzzed frames, hostile values, clamping.

The vehicle (a real `sitl run`) takes off to a hold; then a raw UDP socket throws at its API
link >= 100 000 random and mutated MAVLink frames (every message of the common dialect with
random field values, bit flips, truncations, splices, garbage, MAVLink 1), or hostile values in
every command and setpoint field.  It must keep its hold within 0.5 m (ground truth), answer a
final pymavlink request, never print a traceback, and report what it dropped in its counters
(STATUSTEXT "Link api: ..." and SYS_STATUS).
"""

from __future__ import annotations

import pytest

import csv
import math
import os
import random
import socket
import sys
import time
from pathlib import Path

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

from live_vehicle import live_vehicle  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mavlink_fuzz import Framer, fuzz_frames, hostile_command, hostile_setpoint  # noqa: E402

# CPU-heavy or timing-sensitive: one xdist worker runs this group in turn (make test uses
# --dist loadgroup), so a 20x clock is never starved by a 12-vehicle world next door
pytestmark = pytest.mark.xdist_group("heavy")

M = mavutil.mavlink
NAN = float("nan")
FRAMES = 100_000
FRAMES_PER_DATAGRAM = 8
SEND_RATE_FRAMES_S = 40_000       # the vehicle's network thread keeps up with about this
HOLD_TOL_M = 0.5


class Link:
    """A pymavlink client on the vehicle's API link, collecting its counter reports."""

    def __init__(self, port: int) -> None:
        self.c = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255,
                                            source_component=190)
        assert self.c.wait_heartbeat(timeout=10) is not None
        self.c.target_system, self.c.target_component = 1, 1
        self.counters: dict[str, int] = {}
        self.texts: list[str] = []
        self._chunks: dict[int, list[str]] = {}
        self.last_pos = None

    def pump(self, seconds: float, until=None):
        """Read for up to seconds (or until until(msg) is true); returns the matching msg."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            m = self.c.recv_match(blocking=True, timeout=0.05)
            if m is None:
                continue
            kind = m.get_type()
            if kind == "STATUSTEXT":
                self._text(m)
            elif kind == "LOCAL_POSITION_NED":
                self.last_pos = m
            if until is not None and until(m):
                return m
        return None

    def _text(self, m) -> None:
        if m.id == 0:
            self._report(m.text)
            return
        parts = self._chunks.setdefault(m.id, [])
        parts.append(m.text)
        if len(m.text) < 50:
            self._report("".join(parts))
            del self._chunks[m.id]

    def _report(self, text: str) -> None:
        self.texts.append(text)
        if text.startswith("Link api:"):
            words = text.split(":", 1)[1].split()
            self.counters = {k: int(v) for k, v in zip(words[::2], words[1::2])}

    def command(self, command: int, *p: float) -> int:
        p = list(p) + [0.0] * (7 - len(p))
        self.c.mav.command_long_send(1, 1, command, 0, *p)
        ack = self.pump(5.0, lambda m: m.get_type() == "COMMAND_ACK" and m.command == command)
        assert ack is not None, f"no COMMAND_ACK for {command}"
        return ack.result

    def take_off_to_hold(self) -> tuple[float, float, float]:
        assert self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
        assert self.command(M.MAV_CMD_NAV_TAKEOFF, *[NAN] * 7) == M.MAV_RESULT_ACCEPTED
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            self.pump(0.2)
            p = self.last_pos
            if (p is not None and self.c.flightmode == "LOITER" and abs(p.z + 2.5) < 0.1
                    and math.hypot(p.vx, p.vy, p.vz) < 0.05):
                return p.x, p.y, p.z
        raise AssertionError("no hold after takeoff")

    def final_request(self) -> None:
        """The vehicle still answers: a parameter read and a message request."""
        self.c.mav.param_request_read_send(1, 1, b"MPC_XY_VEL_MAX", -1)
        pv = self.pump(5.0, lambda m: m.get_type() == "PARAM_VALUE")
        assert pv is not None and pv.param_id == "MPC_XY_VEL_MAX"
        assert self.command(M.MAV_CMD_REQUEST_MESSAGE,
                            M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == M.MAV_RESULT_ACCEPTED
        assert self.c.flightmode == "LOITER" and self.c.motors_armed()


def _throw(port: int, frames: list[bytes], rate_frames_s: float, link: Link) -> float:
    """Send frames to 127.0.0.1:port in datagrams, paced; keeps reading the client."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    start = time.monotonic()
    sent = 0
    for k in range(0, len(frames), FRAMES_PER_DATAGRAM):
        sock.sendto(b"".join(frames[k:k + FRAMES_PER_DATAGRAM]), ("127.0.0.1", port))
        sent += FRAMES_PER_DATAGRAM
        ahead = sent / rate_frames_s - (time.monotonic() - start)
        if ahead > 0.02:
            link.pump(ahead)   # the client keeps draining its own telemetry meanwhile
    sock.close()
    return time.monotonic() - start


def _max_truth_deviation(path: Path, t0_ms: int, t1_ms: int) -> float:
    """Largest distance (m) of the ground-truth position from where it was at t0."""
    ref = None
    worst = 0.0
    with open(path) as fh:
        for row in csv.DictReader(fh):
            t_ms = int(row["t_us"]) // 1000
            if t_ms < t0_ms or t_ms > t1_ms:
                continue
            p = (float(row["n_m"]), float(row["e_m"]), float(row["d_m"]))
            assert all(math.isfinite(v) for v in p)
            if ref is None:
                ref = p
            worst = max(worst, math.dist(ref, p))
    assert ref is not None, "no truth rows in the fuzz window"
    return worst


def _flight_under_fire(tmp_path: Path, frames: list[bytes], label: str,
                       rate_frames_s: float = SEND_RATE_FRAMES_S) -> dict[str, int]:
    truth = tmp_path / "truth.csv"
    with live_vehicle("--truth-log", str(truth), "--truth-rate", "50",
                      speed_factor=2.0) as v:
        link = Link(v.api_port)
        link.take_off_to_hold()
        t0_ms = link.last_pos.time_boot_ms
        wall = _throw(v.api_local, frames, rate_frames_s, link)
        # all processed: the counter report stops changing
        link.pump(4.5)
        link.final_request()
        st = link.pump(3.0, lambda m: m.get_type() == "SYS_STATUS")
        link.pump(2.5)   # the last counter report
        t1_ms = link.last_pos.time_boot_ms
        deviation = _max_truth_deviation(truth, t0_ms, t1_ms)
        print(f"\n{label}: {len(frames)} frames in {wall:.1f} s; vehicle counters "
              f"{link.counters}; SYS_STATUS errors_comm {st.errors_comm} refused "
              f"{st.errors_count1} dropped {st.errors_count3} clamped {st.errors_count4}; "
              f"hold deviation {deviation:.3f} m")
        assert deviation < HOLD_TOL_M
        assert v.proc.poll() is None
    err = v.stderr
    assert "Traceback" not in err, err
    assert "err" not in link.counters, link.counters   # no handler raised
    return {**link.counters, "errors_comm": st.errors_comm, "refused": st.errors_count1}


def test_100k_fuzzed_frames_in_flight(tmp_path):
    frames = list(fuzz_frames(seed=8, n=FRAMES))
    counts = _flight_under_fire(tmp_path, frames, "fuzzed frames")
    # the kernel may drop datagrams on a loaded machine (UDP); what arrives is all accounted
    arrived = counts["rx"] + counts["bad"]
    assert arrived > 0.3 * FRAMES, counts
    assert counts["rx"] > 0.25 * arrived and counts["bad"] > 0.25 * arrived   # valid / bad CRC
    assert counts["errors_comm"] == min(counts["bad"], 65535)   # the same count in SYS_STATUS
    assert counts["unk"] > 0.02 * arrived               # unknown message ids
    assert counts["ign"] > 0.01 * arrived               # wrong targets / sysid 0


def test_hostile_values_in_every_command_and_setpoint_field(tmp_path):
    rng = random.Random(11)
    framer = Framer()
    frames = [framer.pack(hostile_command(rng) if k % 2 else hostile_setpoint(rng))
              for k in range(20_000)]
    # each of these is acted on (ACK, text): slower than parsing, so a gentler rate
    counts = _flight_under_fire(tmp_path, frames, "hostile values", rate_frames_s=8_000)
    assert counts["ref"] > 5_000 and counts["refused"] > 5_000   # refused with ACK / text
    assert counts["clamp"] > 100                                 # usable ones clamped


def test_setpoints_are_clamped_to_the_vehicle_limits(tmp_path):
    """Offboard at 1e30 m/s north flies at MPC_XY_VEL_MAX, says so once, and stays finite."""
    with live_vehicle(speed_factor=2.0) as v:
        link = Link(v.api_port)
        link.take_off_to_hold()
        link.c.mav.param_set_send(1, 1, b"MPC_XY_VEL_MAX", 4.0, M.MAV_PARAM_TYPE_REAL32)
        assert link.pump(3.0, lambda m: m.get_type() == "PARAM_VALUE"
                         and m.param_id == "MPC_XY_VEL_MAX").param_value == 4.0
        mask = 0b110111000111   # velocity only
        speeds = []
        end = time.monotonic() + 3.0
        switched = False
        while time.monotonic() < end:
            link.c.mav.set_position_target_local_ned_send(
                0, 1, 1, M.MAV_FRAME_LOCAL_NED, mask, 0, 0, 0, 1e30, 0, -1e30, 0, 0, 0, 0, 0)
            link.pump(0.05)
            if not switched:
                switched = True
                link.c.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0,
                                             M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0, 0, 0,
                                             0, 0)
            p = link.last_pos
            if p is not None:
                assert all(math.isfinite(x) for x in (p.x, p.y, p.z, p.vx, p.vy, p.vz))
                speeds.append((math.hypot(p.vx, p.vy), p.vz))
        assert link.c.flightmode == "OFFBOARD"
        assert max(s for s, _ in speeds) > 3.0              # it does fly the clamped setpoint
        assert max(s for s, _ in speeds) < 4.0 * 1.15       # ... at MPC_XY_VEL_MAX
        assert min(vz for _, vz in speeds) > -3.0 * 1.15    # climbs at <= MPC_Z_VEL_MAX_UP
        texts = [t for t in link.texts if "clamped" in t]
        assert any("horizontal velocity" in t for t in texts), link.texts
        assert any("vertical velocity" in t for t in texts), link.texts
        assert len(texts) == 2                               # once per kind, not per setpoint
