"""The clock control channel: JSON requests over UDP, independent of MAVLink.

One datagram per request, one per reply, e.g.
    {"op": "step", "n": 10, "id": 3}  ->  {"ok": true, "id": 3, "t_us": 40000, ...}
Ops are those of `sitl.engine.clock_control.parse_request` (status, pause, resume, step,
run_until, mode).  A datagram that is not a small UTF-8 JSON object is answered
`{"ok": false, "error": "bad request: ..."}`; a request with a field out of its range (or an
unknown op) `{"ok": false, "error": ...}`; both are counted ("bad_requests", "refused" in
every reply, and the channel report).  step/run_until reply when the simulation got there;
meanwhile the channel goes on serving (at most MAX_PENDING such replies wait at once).  The
server thread runs under a Supervisor when given one: a thread that dies is restarted with
its socket, counters and pending replies.
"""

from __future__ import annotations

import json
import socket
import threading
import time
from dataclasses import dataclass
from typing import Any

from sitl.config.untrusted import Refused, decode, request_id
from sitl.engine.clock_control import REQUEST_LIMITS, ClockControl, parse_request
from sitl.links.channels import ChannelCounters
from sitl.links.supervisor import Supervisor, test_hooks_enabled

MAX_DATAGRAM = 65507
MAX_PENDING = 64            # step/run_until replies waiting at once; more are refused
REPLY_TIMEOUT_S = 60.0      # a step not done by then is answered with an error
IDLE_POLL_S = 0.2
PENDING_POLL_S = 0.002


@dataclass
class _Pending:
    target_steps: int
    deadline_s: float
    peer: Any
    req_id: int | str | None


class ControlServer:
    """Serves a ClockControl on a UDP socket (bound at construction)."""

    def __init__(self, clock: ClockControl, host: str = "127.0.0.1", port: int = 0) -> None:
        self.clock = clock
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, port))
        self.local: tuple[str, int] = self.sock.getsockname()
        self.counters = ChannelCounters("control")
        self.supervisor: Supervisor | None = None
        self.hooks = test_hooks_enabled()
        self._pending: list[_Pending] = []
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def bad_requests(self) -> int:
        return self.counters["bad"]

    def start(self, supervisor: Supervisor | None = None) -> None:
        """Serve on a thread of its own (restarted by supervisor if it dies)."""
        self.supervisor = supervisor
        if supervisor is not None:
            supervisor.spawn("control", self._serve, self._stop)
        else:
            self._thread = threading.Thread(target=self._serve, name="sitl-control",
                                            daemon=True)
            self._thread.start()

    # ------------------------------------------------------------------ server thread
    def _serve(self) -> None:
        while not self._stop.is_set():
            self.sock.settimeout(PENDING_POLL_S if self._pending else IDLE_POLL_S)
            try:
                data, peer = self.sock.recvfrom(MAX_DATAGRAM)
            except (TimeoutError, socket.timeout):
                data = peer = None
            except OSError:
                if self.sock.fileno() < 0:
                    return   # closed: we are stopping
                time.sleep(0.01)   # e.g. an ICMP error queued on the socket: serve on
                continue
            if data is not None:
                reply = self._reply(data, peer)
                if reply is not None:
                    self._send(reply, peer)
            if self._pending:
                self._answer_pending()

    def _send(self, reply: dict[str, Any], peer: Any) -> None:
        try:
            self.sock.sendto(json.dumps(reply).encode(), peer)
        except OSError:
            pass

    def _answer(self, req_id: int | str | None, error: str | None = None,
                **extra: Any) -> dict[str, Any]:
        reply: dict[str, Any] = {"ok": error is None, **extra}
        if error is not None:
            reply["error"] = error
        reply.update(self.clock.status())
        reply["requests"] = self.counters["rx"]        # every datagram, so far
        reply["bad_requests"] = self.counters["bad"]   # not parsed at all
        reply["refused"] = self.counters["ref"]        # parsed, refused for their content
        if req_id is not None:
            reply["id"] = req_id
        return reply

    def _reply(self, data: bytes, peer: Any) -> dict[str, Any] | None:
        """The reply to one datagram, or None when it will come once the clock got there."""
        counters = self.counters
        counters.count("rx")
        try:
            obj = decode(data, REQUEST_LIMITS)
            if not isinstance(obj, dict):
                raise Refused("a request is a JSON object")
        except Refused as exc:
            counters.count("bad")
            return self._answer(None, f"bad request: {exc}")
        req_id = request_id(obj)
        try:
            if obj.get("id") is not None and req_id is None:
                raise Refused("id must be an integer within +-2**53 or a string of at most "
                              "64 characters")
            if self.hooks and obj.get("op") == "_kill":
                return self._kill(obj, req_id, peer)
            req = parse_request(obj)
            if req.op in ("step", "run_until") and len(self._pending) >= MAX_PENDING:
                raise Refused(f"busy: {MAX_PENDING} step/run_until replies are pending")
            target = self.clock.begin(req)
        except ValueError as exc:   # Refused, or the clock's own refusal
            counters.count("ref")
            return self._answer(req_id, str(exc))
        if target is not None and not self.clock.reached(target):
            self._pending.append(_Pending(target, time.monotonic() + REPLY_TIMEOUT_S, peer,
                                          req_id))
            return None
        return self._answer(req_id)

    def _answer_pending(self) -> None:
        now = time.monotonic()
        waiting = []
        for p in self._pending:
            if self.clock.reached(p.target_steps):
                self._send(self._answer(p.req_id), p.peer)
            elif now > p.deadline_s:
                self._send(self._answer(p.req_id, f"simulation did not reach step "
                                        f"{p.target_steps} in {REPLY_TIMEOUT_S:g} s"), p.peer)
            else:
                waiting.append(p)
        self._pending[:] = waiting

    def _kill(self, obj: dict, req_id: int | str | None, peer: Any) -> dict[str, Any]:
        """Test hook (SITL_TEST_HOOKS=1): {"op": "_kill", "thread": NAME} kills a supervised
        thread on purpose; killing "control" replies first, then this thread dies."""
        name = obj.get("thread")
        sup = self.supervisor
        if sup is None or not isinstance(name, str) or name not in sup.names():
            raise Refused(f"_kill needs thread: one of {sup.names() if sup else []}")
        if name == "control":
            self._send(self._answer(req_id, killed=name), peer)
            sup.kill(name)   # raises here
        return self._answer(req_id, killed=name) if sup.kill(name) else \
            self._answer(req_id, f"thread {name} is not running")

    def close(self) -> None:
        self._stop.set()
        if self.supervisor is not None:
            deadline = time.monotonic() + 1.0
            while self.supervisor.alive("control") and time.monotonic() < deadline:
                time.sleep(0.01)
        elif self._thread is not None and self._thread.is_alive():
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
