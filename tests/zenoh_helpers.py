"""Helpers for the Zenoh tests: free TCP ports, processes read and stopped, a collecting
subscriber session."""

from __future__ import annotations

import json
import signal
import subprocess
import threading
import time
from collections import defaultdict
from collections.abc import Iterator
from contextlib import contextmanager

from sitl.links.zenoh import codec
from sitl.links.zenoh.session import open_session


def read_until(proc: subprocess.Popen, needle: str) -> list[str]:
    """The lines a process printed up to and with the first that holds needle."""
    lines = []
    while True:
        line = proc.stdout.readline()
        if not line:
            raise RuntimeError(f"process ended: {lines} {proc.stderr.read()}")
        lines.append(line)
        if needle in line:
            return lines


@contextmanager
def stopping(proc: subprocess.Popen) -> Iterator[subprocess.Popen]:
    """The process, sent SIGTERM (then killed after 10 s) when the block ends."""
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


class Watcher:
    """A client session that records every state, status, ack and world event of a world."""

    def __init__(self, endpoint: str, world: str, mode: str = "peer") -> None:
        self.session = open_session(mode, (), [endpoint])
        self.world = world
        self.lock = threading.Lock()
        self.states: dict[int, list[codec.State]] = defaultdict(list)
        self.status: list[dict] = []
        self.acks: list[dict] = []
        self.events: list[tuple[float, dict]] = []
        self.notices: dict[int, list[dict]] = defaultdict(list)
        s = self.session
        self._subs = [
            s.declare_subscriber(f"sitl/{world}/vehicle/*/state", self._on_state),
            s.declare_subscriber(f"sitl/{world}/vehicle/*/status",
                                 lambda x: self.status.append(json.loads(x.payload.to_bytes()))),
            s.declare_subscriber(f"sitl/{world}/vehicle/*/cmd/ack",
                                 lambda x: self.acks.append(json.loads(x.payload.to_bytes()))),
            s.declare_subscriber(f"sitl/{world}/vehicle/*/notice", self._on_notice),
            s.declare_subscriber(f"sitl/{world}/event", lambda x: self.events.append(
                (time.monotonic(), json.loads(x.payload.to_bytes())))),
        ]

    def _on_state(self, sample) -> None:
        st = codec.decode(sample.payload.to_bytes())
        with self.lock:
            self.states[st.vehicle_id].append(st)

    def _on_notice(self, sample) -> None:
        vid = int(str(sample.key_expr).split("/")[-2])
        with self.lock:
            self.notices[vid].append(json.loads(sample.payload.to_bytes()))

    def latest(self, vid: int) -> codec.State | None:
        with self.lock:
            got = self.states.get(vid)
            return got[-1] if got else None

    def command(self, vid: int, body: dict, timeout_s: float = 10.0) -> dict:
        """Send a command and wait for its ack (matched by a fresh id)."""
        req = f"r{time.monotonic_ns()}"
        self.session.put(f"sitl/{self.world}/vehicle/{vid}/cmd", json.dumps({**body, "id": req}))
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for ack in list(self.acks):
                if ack.get("id") == req:
                    return ack
            time.sleep(0.01)
        raise AssertionError(f"no ack for {body} from vehicle {vid}")

    def get_json(self, selector: str) -> list[dict]:
        return [json.loads(r.ok.payload.to_bytes()) for r in self.session.get(selector, timeout=5)
                if r.ok is not None]

    def wait(self, predicate, timeout_s: float, what: str):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            value = predicate()
            if value:
                return value
            time.sleep(0.02)
        raise AssertionError(f"timed out waiting for {what}")

    def close(self) -> None:
        self.session.close()
