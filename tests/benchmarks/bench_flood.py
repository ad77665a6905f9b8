"""Flood benchmark (`make bench`): a client sends 5 000 commands/s plus 1 000 setpoints/s.

One `sitl run` at 1x real time (speed factor 1, control port for the clock status), its API
link streaming to a listener that counts the packets per message id.  Two windows of WINDOW_S
each: quiet, then flooded by another process (COMMAND_LONG, each one different so that every
one is decoded, acted on and acknowledged, and SET_POSITION_TARGET_LOCAL_NED).  Figures: the
real-time ratio (simulated / wall time) of each window, the flooded one against the target
>= 0.98 x of the quiet one (the target: no more than 2 % slower), and the stream rates (ATTITUDE
100 Hz, LOCAL_POSITION_NED 30 Hz, HIGHRES_IMU 50 Hz on the API link) with and without the flood.
"""

from __future__ import annotations

import argparse
import socket
import subprocess
import sys
import threading
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchlib import Figures  # noqa: E402
from live_vehicle import free_udp_ports, live_vehicle  # noqa: E402

from sitl.links.control import ControlClient  # noqa: E402

WINDOW_S = 5.0
STREAMS = {30: "ATTITUDE", 32: "LOCAL_POSITION_NED", 105: "HIGHRES_IMU"}

FLOODER = r"""
import os, socket, sys, time
os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import common as mav
port, seconds, cmd_hz, sp_hz = int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
enc = mav.MAVLink(None, srcSystem=255, srcComponent=190)
def pack(m):
    b = m.pack(enc); enc.seq = (enc.seq + 1) % 256; return b
# every command different (param3), so none is a retry: decoded, acted on, acknowledged
cmds = [pack(mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_DO_CHANGE_SPEED, 0, 1, -1,
                                              float(k), 0, 0, 0, 0)) for k in range(cmd_hz)]
sps = [pack(mav.MAVLink_set_position_target_local_ned_message(
    k, 1, 1, mav.MAV_FRAME_LOCAL_NED, 0b110111111000, 0, 0, -2, 0, 0, 0, 0, 0, 0, 0, 0))
    for k in range(sp_hz)]
sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
addr = ("127.0.0.1", port)
per_sp = cmd_hz // sp_hz
start = time.monotonic(); n = 0
while time.monotonic() - start < seconds:
    for _ in range(50):     # 50 commands (and their share of setpoints) per pacing step
        sock.sendto(cmds[n % cmd_hz], addr)
        if n % per_sp == 0:
            sock.sendto(sps[(n // per_sp) % sp_hz], addr)
        n += 1
    ahead = n / cmd_hz - (time.monotonic() - start)
    if ahead > 0:
        time.sleep(ahead)
print(n / (time.monotonic() - start))
"""


class Listener(threading.Thread):
    """Counts packets per message id on the API client port (MAVLink 2 frames, walked)."""

    def __init__(self, port: int) -> None:
        super().__init__(daemon=True)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.sock.bind(("127.0.0.1", port))
        self.sock.settimeout(0.2)
        self.counts: Counter[int] = Counter()
        self.lock = threading.Lock()
        self.stop = False

    def run(self) -> None:
        while not self.stop:
            try:
                data = self.sock.recv(65535)
            except socket.timeout:
                continue
            i = 0
            with self.lock:
                while i + 12 <= len(data) and data[i] == 0xFD:
                    self.counts[int.from_bytes(data[i + 7:i + 10], "little")] += 1
                    i += data[i + 1] + 12 + (13 if data[i + 2] & 1 else 0)

    def snapshot(self) -> Counter[int]:
        with self.lock:
            return Counter(self.counts)


def window(clock: ControlClient, listener: Listener, seconds: float) -> tuple[float, dict]:
    """(simulated / wall time, Hz per stream) over seconds."""
    s0, c0, w0 = clock.status(), listener.snapshot(), time.monotonic()
    time.sleep(seconds)
    s1, c1, w1 = clock.status(), listener.snapshot(), time.monotonic()
    wall = w1 - w0
    ratio = (s1["t_us"] - s0["t_us"]) * 1e-6 / wall
    rates = {name: (c1[mid] - c0[mid]) / wall for mid, name in STREAMS.items()}
    return ratio, rates


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", default="bench_flood.json")
    ap.add_argument("--seconds", type=float, default=WINDOW_S)
    ap.add_argument("--commands-hz", type=int, default=5000)
    ap.add_argument("--setpoints-hz", type=int, default=1000)
    args = ap.parse_args()
    (control,) = free_udp_ports(1)
    with live_vehicle("--control-port", str(control), speed_factor=1.0) as v:
        listener = Listener(v.api_port)
        listener.start()
        clock = ControlClient(control)
        time.sleep(1.0)   # streams settled
        quiet_ratio, quiet_rates = window(clock, listener, args.seconds)
        flood = subprocess.Popen([sys.executable, "-c", FLOODER, str(v.api_local),
                                  str(args.seconds + 1.5), str(args.commands_hz),
                                  str(args.setpoints_hz)], stdout=subprocess.PIPE, text=True)
        time.sleep(1.0)   # flooder started (imports) and flooding
        flood_ratio, flood_rates = window(clock, listener, args.seconds)
        sent_hz = float(flood.communicate(timeout=30)[0].strip() or 0)
        listener.stop = True
        acks = listener.snapshot()[77]
    out = Figures("flood")
    out.add("quiet: real-time ratio at 1x", quiet_ratio, "x")
    out.add(f"flood ({args.commands_hz} commands/s + {args.setpoints_hz} setpoints/s): "
            "real-time ratio at 1x", flood_ratio, "x", target=0.98)
    out.add("flood / quiet real-time ratio", flood_ratio / quiet_ratio, "", target=0.98)
    out.add("flood: commands sent", sent_hz, "commands/s", target=args.commands_hz * 0.95)
    out.add("flood: COMMAND_ACKs received (whole flood)", acks, "acks")
    for name in STREAMS.values():
        out.add(f"{name} rate quiet", quiet_rates[name], "Hz")
        out.add(f"{name} rate under flood / quiet", flood_rates[name] / quiet_rates[name], "",
                target=0.98)
    out.write(args.json, quiet_ratio=quiet_ratio, flood_ratio=flood_ratio,
              quiet_rates_hz=quiet_rates, flood_rates_hz=flood_rates)


if __name__ == "__main__":
    main()
