"""Hostile input at a live vehicle in flight: fuzzed frames, hostile values, clamping.

The vehicle (a real `sitl run`) takes off to a hold; then a raw UDP socket throws at its API
link >= 100 000 random and mutated MAVLink frames (every message of the common dialect with
random field values, bit flips, truncations, splices, garbage, MAVLink 1), hostile values in
every command and setpoint field, or random and mutated MAVLink FTP payloads (hypothesis,
derandomized).  It must keep its hold within 0.5 m (ground truth), answer a
final pymavlink request, never print a traceback, and report what it dropped in its counters
(STATUSTEXT "Link api: ..." and SYS_STATUS).
"""

from __future__ import annotations

import csv
import math
import random
import socket
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st
from pymavlink import mavutil

from conftest import HOLD, OFFBOARD, armed
from sitl.links.mavlink.services import ftp as F
from ftp_client import FtpClient, frame as ftp_frame
from live_vehicle import live_vehicle
from mavlink_fuzz import Framer, fuzz_frames, hostile_command, hostile_setpoint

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
    """A client on the vehicle's API link (the shared reader) and its counter reports."""

    def __init__(self, mavlink, port: int) -> None:
        self.c = mavlink(f"udpin:127.0.0.1:{port}")

    @property
    def texts(self) -> list[str]:
        """Every STATUSTEXT, MAVLink 2 chunks (id, chunk_seq) joined."""
        return self.c.texts(since=0)

    @property
    def counters(self) -> dict[str, int]:
        """The latest "Link api: ..." report."""
        reports = [t for t in self.texts if t.startswith("Link api:")]
        if not reports:
            return {}
        words = reports[-1].split(":", 1)[1].split()
        return {k: int(v) for k, v in zip(words[::2], words[1::2])}

    @property
    def last_pos(self):
        got = self.c.messages("LOCAL_POSITION_NED")
        return got[-1] if got else None

    def command(self, command: int, *p: float) -> int:
        return self.c.command(command, *p).result

    def take_off_to_hold(self) -> tuple[float, float, float]:
        assert self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
        mark = self.c.mark()
        assert self.command(M.MAV_CMD_NAV_TAKEOFF, *[NAN] * 7) == M.MAV_RESULT_ACCEPTED

        def holding():
            p, hb = self.last_pos, self.c.messages("HEARTBEAT", since=mark)
            return (p is not None and hb and hb[-1].custom_mode == HOLD and abs(p.z + 2.5) < 0.1
                    and math.hypot(p.vx, p.vy, p.vz) < 0.05 and p)

        p = self.c.until(holding, 30.0, "a hold after takeoff")
        return p.x, p.y, p.z

    def final_request(self) -> None:
        """The vehicle still answers: a parameter read and a message request."""
        assert self.c.get_param("MPC_XY_VEL_MAX") > 0
        assert self.command(M.MAV_CMD_REQUEST_MESSAGE,
                            M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == M.MAV_RESULT_ACCEPTED
        hb = self.c.heartbeat(since=self.c.mark())
        assert hb.custom_mode == HOLD and armed(hb)


def _throw(port: int, frames: list[bytes], rate_frames_s: float) -> float:
    """Send frames to 127.0.0.1:port in datagrams, paced (the client's reader keeps reading
    its telemetry meanwhile)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    start = time.monotonic()
    sent = 0
    for k in range(0, len(frames), FRAMES_PER_DATAGRAM):
        sock.sendto(b"".join(frames[k:k + FRAMES_PER_DATAGRAM]), ("127.0.0.1", port))
        sent += FRAMES_PER_DATAGRAM
        ahead = sent / rate_frames_s - (time.monotonic() - start)
        if ahead > 0.02:
            time.sleep(ahead)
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


def _flight_under_fire(tmp_path: Path, mavlink, frames: list[bytes], label: str,
                       rate_frames_s: float = SEND_RATE_FRAMES_S, extra: tuple[str, ...] = (),
                       after: Callable[[Link], None] | None = None) -> dict[str, int]:
    truth = tmp_path / "truth.csv"
    with live_vehicle("--truth-log", str(truth), "--truth-rate", "50", *extra,
                      speed_factor=2.0) as v:
        link = Link(mavlink, v.api_port)
        # random MANUAL_CONTROL frames are a joystick stream that stops when the fire does:
        # PX4 would then return (NAV_RCL_ACT); here the vehicle must hold under fire
        link.c.set_param("NAV_RCL_ACT", 0)
        link.take_off_to_hold()
        t0_ms = link.last_pos.time_boot_ms
        wall = _throw(v.api_local, frames, rate_frames_s)
        time.sleep(4.5)                      # all processed: the counter report stops changing
        link.final_request()
        if after is not None:
            after(link)
        st = link.c.expect("SYS_STATUS", since=link.c.mark())
        time.sleep(2.5)                      # the last counter report
        t1_ms = link.last_pos.time_boot_ms
        deviation = _max_truth_deviation(truth, t0_ms, t1_ms)
        print(f"\n{label}: {len(frames)} frames in {wall:.1f} s; vehicle counters "
              f"{link.counters}; SYS_STATUS errors_comm {st.errors_comm} refused "
              f"{st.errors_count1} dropped {st.errors_count3} clamped {st.errors_count4}; "
              f"hold deviation {deviation:.3f} m")
        assert deviation < HOLD_TOL_M
        assert v.proc.poll() is None
        counters = link.counters
    err = v.stderr
    assert "Traceback" not in err, err
    assert "err" not in counters, counters   # no handler raised
    return {**counters, "errors_comm": st.errors_comm, "refused": st.errors_count1}


def test_100k_fuzzed_frames_in_flight(tmp_path, mavlink):
    frames = list(fuzz_frames(seed=8, n=FRAMES))
    counts = _flight_under_fire(tmp_path, mavlink, frames, "fuzzed frames")
    # the kernel may drop datagrams on a loaded machine (UDP); what arrives is all accounted
    arrived = counts["rx"] + counts["bad"]
    assert arrived > 0.3 * FRAMES, counts
    assert counts["rx"] > 0.25 * arrived and counts["bad"] > 0.25 * arrived   # valid / bad CRC
    assert counts["errors_comm"] == min(counts["bad"], 65535)   # the same count in SYS_STATUS
    assert counts["unk"] > 0.02 * arrived               # unknown message ids
    assert counts["ign"] > 0.01 * arrived               # wrong targets / sysid 0


def test_hostile_values_in_every_command_and_setpoint_field(tmp_path, mavlink):
    rng = random.Random(11)
    framer = Framer()
    frames = [framer.pack(hostile_command(rng) if k % 2 else hostile_setpoint(rng))
              for k in range(20_000)]
    # each of these is acted on (ACK, text): slower than parsing, so a gentler rate
    counts = _flight_under_fire(tmp_path, mavlink, frames, "hostile values",
                                rate_frames_s=8_000)
    assert counts["ref"] > 5_000 and counts["refused"] > 5_000   # refused with ACK / text
    assert counts["clamp"] > 100                                 # usable ones clamped


def test_setpoints_are_clamped_to_the_vehicle_limits(tmp_path, mavlink):
    """Offboard at 1e30 m/s north flies at MPC_XY_VEL_MAX, says so once, and stays finite."""
    with live_vehicle(speed_factor=2.0) as v:
        link = Link(mavlink, v.api_port)
        c = link.c
        link.take_off_to_hold()
        assert c.set_param("MPC_XY_VEL_MAX", 4.0).param_value == 4.0
        mask = 0b110111000111   # velocity only
        end = time.monotonic() + 3.0
        start = c.mark()
        switched = False
        while time.monotonic() < end:
            c.mav.set_position_target_local_ned_send(
                0, 1, 1, M.MAV_FRAME_LOCAL_NED, mask, 0, 0, 0, 1e30, 0, -1e30, 0, 0, 0, 0, 0)
            time.sleep(0.05)
            if not switched:
                switched = True
                c.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0,
                                        M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0, 0, 0, 0,
                                        0)
        pos = c.messages("LOCAL_POSITION_NED", since=start)
        assert pos and all(math.isfinite(x) for p in pos
                           for x in (p.x, p.y, p.z, p.vx, p.vy, p.vz))
        speeds = [(math.hypot(p.vx, p.vy), p.vz) for p in pos]
        assert c.heartbeat(since=c.mark()).custom_mode == OFFBOARD
        assert max(s for s, _ in speeds) > 3.0              # it does fly the clamped setpoint
        assert max(s for s, _ in speeds) < 4.0 * 1.15       # ... at MPC_XY_VEL_MAX
        assert min(vz for _, vz in speeds) > -3.0 * 1.15    # climbs at <= MPC_Z_VEL_MAX_UP
        texts = [t for t in link.texts if "clamped" in t]
        assert any("horizontal velocity" in t for t in texts), link.texts
        assert any("vertical velocity" in t for t in texts), link.texts
        assert len(texts) == 2                               # once per kind, not per setpoint


FTP_PATHS = (b"/\0", b"/fz\0", b"fz/a.bin\0", b"../x\0", b"/../../etc\0", b"/etc/passwd\0",
             b"fz\0fz2\0", b"\xff\xfe\0", b"", b"fz/a.bin")
_ftp_request = st.builds(
    ftp_frame, seq=st.integers(0, 0xFFFF), opcode=st.integers(0, 20) | st.integers(0, 255),
    data=st.sampled_from(FTP_PATHS) | st.binary(max_size=239),
    session=st.integers(0, 3) | st.integers(0, 255),
    offset=st.integers(0, 600) | st.integers(0, 0xFFFFFFFF),
    size=st.none() | st.integers(0, 255))
_ftp_mutated = st.tuples(_ftp_request, st.lists(st.tuples(st.integers(0, 250),
                                                          st.integers(0, 255)), max_size=6))


def _ftp_payloads(n: int) -> list[list[int]]:
    """n FTP payloads from hypothesis, seeded (derandomized): well-formed requests of every
    opcode, random opcodes, sizes, sessions, offsets and paths, and byte-mutated ones."""
    out: list[list[int]] = []

    @settings(max_examples=n, derandomize=True, database=None, deadline=None,
              suppress_health_check=list(HealthCheck))
    @given(st.one_of(_ftp_request, _ftp_mutated))
    def collect(p) -> None:
        if isinstance(p, tuple):
            p, edits = p
            p = list(p)
            for i, b in edits:
                p[i] = b
        out.append(p)

    collect()
    return out[:n]


def test_fuzzed_ftp_payloads_in_flight(tmp_path, mavlink):
    """Random and mutated FTP requests while hovering: no crash, the hold keeps, and a
    well-formed request is answered afterwards."""
    framer = Framer()
    payloads = _ftp_payloads(3000)
    frames = [framer.pack(M.MAVLink_file_transfer_protocol_message(0, 1, 1, p))
              for p in payloads]
    root = tmp_path / "root"

    def ftp_answers(link: Link) -> None:
        ftp = FtpClient(link.c, seq=40000)
        assert ftp.request(F.RESET).opcode == F.ACK
        listing = ftp.path(F.LIST, "/")
        assert listing.opcode == F.ACK, listing
        assert ftp.path(F.OPEN_RO, "/../x").nak == F.ERR_FILE_PROTECTED

    counts = _flight_under_fire(tmp_path, mavlink, frames, "fuzzed FTP", rate_frames_s=2000,
                                extra=("--ftp-root", str(root)), after=ftp_answers)
    assert counts["ref"] > 100, counts          # malformed ones refused and counted
    assert root.is_dir() and all(root in p.resolve().parents or p.resolve() == root
                                 for p in root.rglob("*"))
