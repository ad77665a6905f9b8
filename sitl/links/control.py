"""The clock control channel: JSON requests over UDP, independent of MAVLink.

One datagram per request, one per reply, e.g.
    {"op": "step", "n": 10, "id": 3}  ->  {"ok": true, "id": 3, "t_us": 40000, ...}
Ops are those of `ClockControl.handle` (status, pause, resume, step, run_until, mode).  Requests
are served one at a time on the channel's own thread; step/run_until reply when done.
"""

from __future__ import annotations

import json
import socket
import threading
from typing import Any

from sitl.engine.clock_control import ClockControl

MAX_DATAGRAM = 65507


class ControlServer:
    """Serves a ClockControl on a UDP socket (bound at construction)."""

    def __init__(self, clock: ClockControl, host: str = "127.0.0.1", port: int = 0) -> None:
        self.clock = clock
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, port))
        self.sock.settimeout(0.2)
        self.local: tuple[str, int] = self.sock.getsockname()
        self.bad_requests = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name="sitl-control", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                data, peer = self.sock.recvfrom(MAX_DATAGRAM)
            except (TimeoutError, socket.timeout):
                continue
            except OSError:
                return
            reply = self._reply(data)
            try:
                self.sock.sendto(json.dumps(reply).encode(), peer)
            except OSError:
                pass

    def _reply(self, data: bytes) -> dict[str, Any]:
        try:
            request = json.loads(data)
            if not isinstance(request, dict):
                raise ValueError("a request is a JSON object")
        except (ValueError, UnicodeDecodeError) as exc:
            self.bad_requests += 1
            return {"ok": False, "error": f"bad request: {exc}", "bad_requests": self.bad_requests}
        reply = self.clock.handle(request)
        reply["bad_requests"] = self.bad_requests   # malformed datagrams dropped so far
        if "id" in request:
            reply["id"] = request["id"]
        return reply

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=1.0)
        self.sock.close()


class ControlClient:
    """A blocking client of a ControlServer (tests, scripts, a world coordinator)."""

    def __init__(self, port: int, host: str = "127.0.0.1", timeout_s: float = 30.0) -> None:
        self.addr = (host, port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.settimeout(timeout_s)
        self._id = 0

    def request(self, op: str, **fields: Any) -> dict[str, Any]:
        """Send one request and return its reply; raises RuntimeError if it was refused."""
        self._id += 1
        self.sock.sendto(json.dumps({"op": op, "id": self._id, **fields}).encode(), self.addr)
        while True:
            reply = json.loads(self.sock.recv(MAX_DATAGRAM))
            if reply.get("id") == self._id:
                break
        if not reply.get("ok"):
            raise RuntimeError(reply.get("error", "refused"))
        return reply

    def status(self) -> dict[str, Any]:
        return self.request("status")

    def pause(self) -> dict[str, Any]:
        return self.request("pause")

    def resume(self) -> dict[str, Any]:
        return self.request("resume")

    def step(self, n: int = 1) -> dict[str, Any]:
        """Advance exactly n physics steps (lockstep); returns when done."""
        return self.request("step", n=n)

    def run_until(self, t_s: float) -> dict[str, Any]:
        return self.request("run_until", t_s=t_s)

    def set_mode(self, mode: str, speed_factor: float | None = None) -> dict[str, Any]:
        return self.request("mode", mode=mode, speed_factor=speed_factor)

    def close(self) -> None:
        self.sock.close()
