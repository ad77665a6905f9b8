"""A hovering vehicle with every JSON channel open, for the channel hardening tests (not a test
module): a real `sitl run --zenoh --control-port` (or a world worker of a real `sitl world`),
a Zenoh Watcher, a control client, senders that pace hostile input without waiting for
replies, and the checks made afterwards (the hover held, the channels' counter reports)."""

from __future__ import annotations

import json
import math
import re
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass

import zenoh

from live_vehicle import ROOT, free_udp_ports, live_vehicle
from sitl.links.control import ControlClient
from sitl.testing.ports import free_tcp_port
from zenoh_helpers import Watcher, read_until, stopping

HOVER_ALT_M = 2.5
HOLD_TOL_M = 0.3            # the hover may not move more than this while under fire
REPORT = re.compile(r"Link ([\w-]+): rx (\d+)((?: \w+ \d+)*)")


@dataclass
class Hover:
    """A vehicle holding 2.5 m with its ways in: Zenoh (w, world), control port (port)."""

    proc: subprocess.Popen
    w: Watcher
    world: str
    endpoint: str
    control_port: int | None
    vid: int = 1
    coordinator: subprocess.Popen | None = None   # a world's `sitl world`
    mavlink: str | None = None                     # pymavlink's address of the GCS link
    stderr_of: Callable[[], str] | None = None     # the live vehicle's drained stderr

    def stderr(self) -> str:
        """What the vehicle wrote on stderr (all of it once it has exited)."""
        return self.stderr_of() if self.stderr_of is not None else self.proc.stderr.read()

    def control(self) -> ControlClient:
        assert self.control_port is not None
        return ControlClient(self.control_port, timeout_s=10.0)

    def t_us(self) -> int:
        st = self.w.latest(self.vid)
        return st.t_us if st is not None else -1

    def deviation_since_m(self, t0_us: int, span_us: int = 500_000) -> float:
        """deviation_m from t0 to now, once at least span_us of sim time has passed since t0
        (a quick action, a restart or a refusal, would otherwise leave a window of a few
        states that proves nothing about the hover)."""
        self.w.wait(lambda: self.t_us() >= t0_us + span_us, 10.0,
                    f"{span_us} us of sim time after {t0_us}")
        return self.deviation_m(t0_us, self.t_us())

    def deviation_m(self, t0_us: int, t1_us: int) -> float:
        """Largest distance of the true position (Zenoh states) from where it was at t0."""
        with self.w.lock:
            window = [s for s in self.w.states[self.vid] if t0_us <= s.t_us <= t1_us]
        assert len(window) > 10, f"only {len(window)} states in the window"
        ref = window[0].pos_ned_m
        assert all(math.isfinite(v) for s in window for v in s.pos_ned_m)
        return max(math.dist(ref, s.pos_ned_m) for s in window)

    def report(self, channel: str, at_least_rx: int, timeout_s: float = 15.0) -> dict:
        """The last counter report of a channel (a notice of the vehicle, a world event)
        once its rx reached at_least_rx."""
        def latest() -> dict | None:
            found = None
            texts = [n.get("text", "") for n in list(self.w.notices.get(self.vid, []))]
            texts += [e.get("text", "") for _, e in list(self.w.events)]
            for text in texts:
                m = REPORT.fullmatch(text)
                if m and m.group(1) == channel and int(m.group(2)) >= at_least_rx:
                    words = m.group(3).split()
                    found = {"rx": int(m.group(2)),
                             **{k: int(v) for k, v in zip(words[::2], words[1::2])}}
            return found
        return self.w.wait(latest, timeout_s, f"a {channel} report with rx >= {at_least_rx}")

    def inputs(self, channel: str, until: Callable[[dict], bool] = lambda c: True,
               timeout_s: float = 30.0) -> dict:
        """A channel's counters now, from `get .../info` (the vehicle's, or for "world" the
        coordinator's), once until(counters) holds."""
        key = f"sitl/{self.world}/info" if channel == "world" else \
            f"sitl/{self.world}/vehicle/{self.vid}/info"

        def now() -> dict | None:
            got = self.w.get_json(key)
            counts = got[0]["inputs"][channel] if got else None
            return counts if counts is not None and until(counts) else None
        return self.w.wait(now, timeout_s, f"{channel} counters")

    def hold(self, timeout_s: float = 60.0) -> None:
        """Arm and take off over Zenoh; return once holding still at 2.5 m."""
        w = self.w
        w.wait(lambda: w.latest(self.vid), 30, "a first state")
        assert w.command(self.vid, {"cmd": "arm"})["accepted"]
        assert w.command(self.vid, {"cmd": "takeoff", "altitude": HOVER_ALT_M})["accepted"]

        def still() -> bool:
            st, status = w.latest(self.vid), w.status[-1]
            return st is not None and abs(st.pos_ned_m[2] + HOVER_ALT_M) < 0.05 and \
                math.hypot(*st.vel_ned_mps) < 0.02 and status["mode"] == "AUTO.LOITER" and \
                status["landed"] == "IN_AIR"
        w.wait(still, timeout_s, "a still hover at 2.5 m")


@contextmanager
def hovering_vehicle(*extra: str, speed_factor: float = 4.0) -> Iterator[Hover]:
    """`sitl run --zenoh EP --control-port P` holding 2.5 m."""
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    world = f"fz{free_tcp_port()}"
    (port,) = free_udp_ports(1)
    with live_vehicle("--zenoh", ep, "--world", world, "--control-port", str(port), *extra,
                      speed_factor=speed_factor) as v:
        w = Watcher(ep, world)
        try:
            hover = Hover(v.proc, w, world, ep, port, mavlink=v.pymavlink_address,
                          stderr_of=lambda: v.stderr)
            hover.hold()
            yield hover
        finally:
            w.close()


@contextmanager
def hovering_worker(speed_factor: float = 4.0) -> Iterator[Hover]:
    """A real-time `sitl world` and one `sitl run --world --connect` worker holding 2.5 m."""
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    world = f"fw{free_tcp_port()}"
    api, api_local, gcs, gcs_local = free_udp_ports(4)
    with ExitStack() as stack:
        coord = stack.enter_context(stopping(subprocess.Popen(
            [sys.executable, "-m", "sitl", "world", "--name", world, "--listen", ep,
             "--speed-factor", str(speed_factor)], stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True, cwd=ROOT)))
        read_until(coord, "ready")
        worker = stack.enter_context(stopping(subprocess.Popen(
            [sys.executable, "-m", "sitl", "run", "--world", world, "--connect", ep,
             "--api-port-base", str(api), "--api-local-base", str(api_local), "--gcs-port",
             str(gcs), "--gcs-local-base", str(gcs_local)], stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True, cwd=ROOT)))
        read_until(worker, "worker ")
        w = Watcher(ep, world, mode="client")
        stack.callback(w.close)
        hover = Hover(worker, w, world, ep, None, coordinator=coord)
        hover.hold()
        yield hover


def paced(items: Sequence, rate_per_s: float, send: Callable[[object], None]) -> float:
    """send(item) for every item at about rate_per_s; returns the wall time it took."""
    start = time.monotonic()
    for k, item in enumerate(items):
        send(item)
        ahead = (k + 1) / rate_per_s - (time.monotonic() - start)
        if ahead > 0.005:
            time.sleep(ahead)
    return time.monotonic() - start


def udp_sender(port: int) -> tuple[socket.socket, Callable[[bytes], None]]:
    """A socket that throws datagrams at 127.0.0.1:port (replies left unread)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)

    def send(data: bytes) -> None:
        sock.sendto(data, ("127.0.0.1", port))
    return sock, send


def blocking_publisher(session: zenoh.Session, key: str) -> zenoh.Publisher:
    """Every put arrives (no congestion drop), so every message is accounted for."""
    return session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)


def windowed_udp(port: int, messages: list[bytes], window: int) -> tuple[int, int, float]:
    """Send every datagram, at most `window` of them awaiting a reply (a reply not there
    within 0.2 s counts as lost); returns (sent, replies, seconds)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(0.2)
    sent = replies = lost = 0
    start = time.monotonic()
    for data in messages:
        if sent - replies - lost >= window:
            try:
                sock.recv(65535)
                replies += 1
            except socket.timeout:
                lost += 1
        sock.sendto(data, ("127.0.0.1", port))
        sent += 1
    while replies + lost < sent:
        try:
            sock.recv(65535)
            replies += 1
        except socket.timeout:
            break
    sock.close()
    return sent, replies, time.monotonic() - start


def world_sender(hover, wid: str):
    """send((where, what)) for the world protocol: puts on clock/step and clock/done/<w>,
    gets on join and info; counts what was sent and the replies by kind."""
    s, world = hover.w.session, hover.world
    step = blocking_publisher(s, f"sitl/{world}/clock/step")
    done = [blocking_publisher(s, f"sitl/{world}/clock/done/{x}") for x in (wid, "ghost")]
    counts = {"step": 0, "done": 0, "join": 0, "info": 0, "unsendable": 0,
              "join_ok": 0, "join_error": 0, "info_ok": 0, "no_answer": 0}

    def on_reply(where: str):
        def count(reply) -> None:
            if reply.ok is None:
                counts["no_answer"] += 1
            else:
                body = json.loads(reply.ok.payload.to_bytes())
                counts[f"{where}_{'error' if 'error' in body else 'ok'}"] += 1
        return count

    def send(message) -> None:
        where, what = message
        try:
            if where == "step":
                step.put(what)
            elif where == "done":
                done[counts["done"] % 2].put(what)
            else:
                s.get(f"sitl/{world}/{where}?count={what[0]};worker={what[1]}",
                      on_reply(where), timeout=10.0,
                      congestion_control=zenoh.CongestionControl.BLOCK)
        except zenoh.ZError:   # not even a valid selector: never left this process
            counts["unsendable"] += 1
            return
        counts[where] += 1

    def answered() -> int:
        return counts["join_ok"] + counts["join_error"] + counts["info_ok"] + \
            counts["no_answer"]

    def close() -> None:
        for p in (step, *done):
            p.undeclare()
        hover.w.wait(lambda: answered() >= counts["join"] + counts["info"], 15,
                     "every join and info query answered")
    return send, close, counts
