"""Transports in pymavlink's connection-string form: udpin / udp, udpout, tcpin.

An endpoint owns its sockets, knows its peers and sends every datagram to all of them; it never
blocks: sockets are non-blocking and a peer that cannot take data loses it (UDP semantics).
"""

from __future__ import annotations

import socket
import time
from dataclasses import dataclass

PEER_TIMEOUT_S = 10.0          # learned UDP peers silent this long are forgotten (as MAVSDK does)
TCP_MAX_BUFFER = 1 << 20       # a TCP client that falls this far behind is dropped

Address = tuple[str, int]


class EndpointError(ValueError):
    """A connection string that cannot be used; the message says why."""


@dataclass(frozen=True)
class EndpointSpec:
    kind: str        # "udpin" | "udpout" | "tcpin"
    host: str
    port: int

    def describe(self) -> str:
        return f"{self.kind}:{self.host}:{self.port}"


def parse_endpoint(text: str) -> EndpointSpec:
    """Parse 'udpin:HOST:PORT', 'udp:HOST:PORT', 'udpout:HOST:PORT' or 'tcpin:HOST:PORT'."""
    kind, sep, rest = text.partition(":")
    host, sep2, port_text = rest.rpartition(":")
    kinds = {"udpin": "udpin", "udp": "udpin", "udpout": "udpout", "tcpin": "tcpin"}
    if not sep or not sep2 or kind not in kinds or rest.startswith("//"):
        raise EndpointError(f"unknown link {text!r}: use udpin:HOST:PORT, udpout:HOST:PORT or "
                            "tcpin:HOST:PORT (pymavlink's forms)")
    try:
        port = int(port_text)
    except ValueError:
        raise EndpointError(f"link {text!r}: port {port_text!r} is not a number") from None
    if not 0 < port < 65536:
        raise EndpointError(f"link {text!r}: port must be 1..65535")
    return EndpointSpec(kinds[kind], host or "127.0.0.1", port)


RCVBUF_BYTES = 1 << 20


class UdpEndpoint:
    """A bound UDP socket that sends to fixed remotes and to every peer that talks to it."""

    def __init__(self, bind: Address, remotes: list[Address],
                 sock: socket.socket | None = None) -> None:
        # packets already sent from this socket: the boot beacon's HEARTBEAT (sequence 0)
        self.sent_before = 1 if sock is not None else 0
        if sock is not None:   # already bound (the boot beacon's)
            self.sock = sock
        else:
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                self.sock.bind(bind)
            except OSError as exc:
                self.sock.close()
                raise EndpointError(f"cannot bind UDP {bind[0]}:{bind[1]}: {exc.strerror}") \
                    from None
        try:   # room for bursts (the kernel caps it at net.core.rmem_max)
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
        except OSError:
            pass
        self.sock.setblocking(False)
        self.local = self.sock.getsockname()
        self.fixed = list(remotes)
        self.learned: dict[Address, float] = {}
        self.tx_errors = 0

    def sockets(self) -> list[socket.socket]:
        return [self.sock]

    def read(self, sock: socket.socket) -> list[tuple[bytes, Address]]:
        out = []
        while True:
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return out
            except OSError:  # e.g. ICMP port unreachable surfacing on Linux
                continue
            self.learned[addr] = time.monotonic()
            out.append((data, addr))

    def peers(self) -> list[Address]:
        if not self.learned:   # the common case: only the fixed remote (no client spoke)
            return self.fixed
        now = time.monotonic()
        for addr, seen in list(self.learned.items()):
            if now - seen > PEER_TIMEOUT_S:
                del self.learned[addr]
        return self.fixed + [a for a in self.learned if a not in self.fixed]

    def send(self, data: bytes) -> None:
        for addr in self.peers():
            try:
                self.sock.sendto(data, addr)
            except OSError:
                self.tx_errors += 1

    def close(self) -> None:
        self.sock.close()


class TcpServerEndpoint:
    """A listening TCP socket (MAVProxy's tcp:HOST:PORT); every client gets every message."""

    def __init__(self, bind: Address) -> None:
        self.server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.server.bind(bind)
        except OSError as exc:
            self.server.close()
            raise EndpointError(f"cannot bind TCP {bind[0]}:{bind[1]}: {exc.strerror}") from None
        self.server.listen(8)
        self.server.setblocking(False)
        self.local = self.server.getsockname()
        self.clients: dict[socket.socket, bytearray] = {}
        self.tx_errors = 0
        self.new_sockets: list[socket.socket] = []   # the network thread registers these

    def sockets(self) -> list[socket.socket]:
        return [self.server, *self.clients]

    def read(self, sock: socket.socket) -> list[tuple[bytes, Address]]:
        if sock is self.server:
            try:
                client, _ = self.server.accept()
            except OSError:
                return []
            client.setblocking(False)
            self.clients[client] = bytearray()
            self.new_sockets.append(client)
            return []
        try:
            data = sock.recv(65536)
        except (BlockingIOError, InterruptedError):
            return []
        except OSError:
            data = b""
        if not data:
            self._drop(sock)
            return []
        return [(data, sock.getpeername() if sock.fileno() >= 0 else ("?", 0))]

    def _drop(self, sock: socket.socket) -> None:
        self.clients.pop(sock, None)
        try:
            sock.close()
        except OSError:
            pass

    def send(self, data: bytes) -> None:
        for sock, buf in list(self.clients.items()):
            buf += data
            try:
                sent = sock.send(buf)
                del buf[:sent]
            except (BlockingIOError, InterruptedError):
                pass
            except OSError:
                self._drop(sock)
                continue
            if len(buf) > TCP_MAX_BUFFER:
                self.tx_errors += 1
                self._drop(sock)

    def close(self) -> None:
        for sock in list(self.clients):
            self._drop(sock)
        self.server.close()


Endpoint = UdpEndpoint | TcpServerEndpoint


def open_endpoint(spec: EndpointSpec) -> Endpoint:
    """Open the sockets of a connection string."""
    if spec.kind == "udpin":
        return UdpEndpoint((spec.host, spec.port), [])
    if spec.kind == "udpout":
        return UdpEndpoint(("0.0.0.0" if spec.host not in ("127.0.0.1", "localhost")
                            else "127.0.0.1", 0), [(spec.host, spec.port)])
    return TcpServerEndpoint((spec.host, spec.port))
