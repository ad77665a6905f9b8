"""MAVLink FTP (FILE_TRANSFER_PROTOCOL) over the vehicle's sandboxed file root.

As PX4's mavlink_ftp: a request's payload is a 12-byte header (seq u16, session u8, opcode
u8, size u8, req_opcode u8, burst_complete u8, padding u8, offset u32) and up to 239 data
bytes; the answer is the request with opcode ACK (128) or NAK (129, data[0] an error code,
data[1] the errno for kErrFailErrno), req_opcode the request's opcode and seq + 1.  Opcodes:
list directory, open read-only / write-only, create, read, burst read, write, remove file,
create / remove directory, truncate, rename, CRC32, terminate session, reset sessions.

Beyond PX4 (one session per link): up to ``sandbox.MAX_SESSIONS`` open files, each client
(system, component) numbering its own from 0, so parallel clients never share one.  A request
repeated byte for byte (a client's retry after a lost answer) gets the same answer again and
is not acted on twice.  A burst read streams chunks of 239 bytes, a few per control period,
``BURST_BYTES`` per burst (burst_complete then; the client asks for the next), ending with
NAK kErrEOF at the end of the file, as PX4.  Malformed requests (bad size, unknown opcode, a
path out of the root) are NAKed and counted as refused; a refused upload also says why in a
STATUSTEXT.
"""

from __future__ import annotations

import struct
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mav

from sitl.autopilot.modes import Notice, Severity
from sitl.links import sandbox as fs
from sitl.links.mavlink.services.base import SnapshotFn

if TYPE_CHECKING:
    from sitl.links.mavlink.link import MavlinkLink

HEADER = struct.Struct("<HBBBBBBI")
MAX_DATA = 251 - HEADER.size        # 239
MAX_CLIENTS = 64                    # remembered last answers (for retries)
BURST_BYTES = 35000                 # PX4's empirical burst length
BURST_CHUNKS_PER_TICK = 16          # per control period and burst: ~1 MB/s at 250 Hz

(NONE, TERMINATE, RESET, LIST, OPEN_RO, READ, CREATE, WRITE, REMOVE_FILE, CREATE_DIR,
 REMOVE_DIR, OPEN_WO, TRUNCATE, RENAME, CRC32, BURST_READ) = range(16)
ACK, NAK = 128, 129

# PX4's error codes (NAK data[0])
(ERR_NONE, ERR_FAIL, ERR_FAIL_ERRNO, ERR_INVALID_DATA_SIZE, ERR_INVALID_SESSION,
 ERR_NO_SESSIONS, ERR_EOF, ERR_UNKNOWN_COMMAND, ERR_FILE_EXISTS, ERR_FILE_PROTECTED,
 ERR_FILE_NOT_FOUND) = range(11)
CODE = {fs.Problem.FAIL: ERR_FAIL, fs.Problem.ERRNO: ERR_FAIL_ERRNO,
        fs.Problem.INVALID_SESSION: ERR_INVALID_SESSION,
        fs.Problem.NO_SESSIONS: ERR_NO_SESSIONS, fs.Problem.EOF: ERR_EOF,
        fs.Problem.EXISTS: ERR_FILE_EXISTS, fs.Problem.PROTECTED: ERR_FILE_PROTECTED,
        fs.Problem.NOT_FOUND: ERR_FILE_NOT_FOUND, fs.Problem.NO_SPACE: ERR_FAIL_ERRNO}
ENOSPC = 28
REFUSED = (fs.Problem.PROTECTED, fs.Problem.NO_SPACE, fs.Problem.FAIL)   # counted as refused


class Request:
    """One decoded FTP payload."""

    __slots__ = ("seq", "session", "opcode", "size", "offset", "data")

    def __init__(self, payload: bytes) -> None:
        (self.seq, self.session, self.opcode, self.size, _req, _burst, _pad,
         self.offset) = HEADER.unpack_from(payload)
        self.data = payload[HEADER.size:HEADER.size + min(self.size, MAX_DATA)]

    def text(self, index: int = 0) -> str:
        """The index-th NUL-terminated string of the data (a path), UTF-8."""
        parts = self.data.split(b"\0")
        if index >= len(parts):
            raise fs.FsError(fs.Problem.FAIL, "a path is missing")
        try:
            return parts[index].decode("utf-8")
        except UnicodeDecodeError:
            raise fs.FsError(fs.Problem.FAIL, "a path that is not UTF-8") from None


def payload(seq: int, session: int, opcode: int, req_opcode: int, offset: int,
            data: bytes = b"", burst_complete: int = 0) -> bytes:
    """A 251-byte FTP payload."""
    head = HEADER.pack(seq & 0xFFFF, session, opcode, len(data), req_opcode, burst_complete,
                       0, offset & 0xFFFFFFFF)
    return (head + data).ljust(251, b"\0")


def nak_data(exc: fs.FsError) -> bytes:
    """NAK data: PX4's code, and the errno for kErrFailErrno."""
    code = CODE[exc.problem]
    if code != ERR_FAIL_ERRNO:
        return bytes([code])
    return bytes([code, ENOSPC if exc.problem is fs.Problem.NO_SPACE else exc.errno & 0xFF])


class FtpService:
    """FILE_TRANSFER_PROTOCOL of one link."""

    name = "ftp"
    messages = (mav.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL,)

    def __init__(self, link: "MavlinkLink") -> None:
        self.link = link
        self.sandbox: fs.Sandbox = link.ctx.files if link.ctx.files is not None else fs.Sandbox()
        self.sessions = fs.Sessions(self.sandbox)
        self._last: dict[tuple[int, int], tuple[bytes, bytes]] = {}   # request, answer
        self._bursts: set[tuple[tuple[int, int], int]] = set()   # (client, session)

    def handle(self, msg: mav.MAVLink_message) -> None:
        """Answer one request (or repeat the answer to a repeated one)."""
        raw = bytes(msg.payload)
        client = (msg.get_srcSystem(), msg.get_srcComponent())
        last = self._last.get(client)
        if last is not None and last[0] == raw:
            self._send(client, last[1])
            return
        req = Request(raw)
        try:
            if req.size > MAX_DATA:
                self.link.refused()
                answer = self._nak(req, bytes([ERR_INVALID_DATA_SIZE]))
            else:
                answer = self._answer(client, req)
        except fs.FsError as exc:
            if exc.problem in REFUSED:
                self.link.refused()
            if exc.problem is fs.Problem.NO_SPACE:
                self.link.port.post(Notice(Severity.WARNING, f"FTP upload refused: {exc}"))
            answer = self._nak(req, nak_data(exc))
        if answer is None:      # a burst: its chunks follow
            self._last.pop(client, None)
            return
        if len(self._last) >= MAX_CLIENTS and client not in self._last:
            self._last.clear()      # spoofed ids by the thousand: forget the old answers
        self._last[client] = (raw, answer)
        self._send(client, answer)

    # ------------------------------------------------------------------------- requests
    def _answer(self, client: tuple[int, int], req: Request) -> bytes | None:
        """The ACK of a request, or None for a burst; FsError for a NAK."""
        op, box, sessions = req.opcode, self.sandbox, self.sessions
        data = b""
        if op == NONE:
            pass
        elif op == TERMINATE:
            self._bursts.discard((client, req.session))
            sessions.close(client, req.session)
        elif op == RESET:
            self._bursts = {k for k in self._bursts if k[0] != client}
            sessions.close_all(client)
        elif op == LIST:
            data = self._list(req)
        elif op in (OPEN_RO, CREATE, OPEN_WO):
            sid, session = sessions.start(client, box.resolve(req.text()),
                                          {OPEN_RO: "r", CREATE: "x", OPEN_WO: "w"}[op])
            return self._ack(req, struct.pack("<I", session.size), session=sid)
        elif op == READ:
            data = sessions.read(sessions.get(client, req.session), req.offset, MAX_DATA)
        elif op == BURST_READ:
            self._start_burst(client, req)
            return None
        elif op == WRITE:
            n = sessions.write(sessions.get(client, req.session), req.offset, req.data)
            data = struct.pack("<I", n)
        elif op == CRC32:
            data = struct.pack("<I", fs.crc32_px4(box.resolve(req.text())))
        elif op in (REMOVE_FILE, CREATE_DIR, REMOVE_DIR, TRUNCATE, RENAME):
            verb = {REMOVE_FILE: "rm", CREATE_DIR: "mkdir", REMOVE_DIR: "rmdir",
                    TRUNCATE: "truncate", RENAME: "rename"}[op]
            fs.operate(box, verb, req.text(), req.text(1) if op == RENAME else "", req.offset)
        else:
            self.link.refused()
            return self._nak(req, bytes([ERR_UNKNOWN_COMMAND]))
        return self._ack(req, data)

    def _list(self, req: Request) -> bytes:
        """Entries from req.offset as PX4 packs them: "F<name>\\t<size>\\0", "D<name>\\0",
        "S\\0", as many as fit; kErrEOF when asked past the last one."""
        entries = fs.list_entries(self.sandbox.resolve(req.text()))
        out = bytearray()
        for kind, name, size in entries[req.offset:]:
            text = (kind + name + (f"\t{size}" if kind == "F" else "")).encode("utf-8",
                                                                             "replace")
            if len(out) + len(text) + 1 > MAX_DATA:
                break
            out += text + b"\0"
        if req.offset and not out:
            raise fs.FsError(fs.Problem.EOF)
        return bytes(out)

    def _ack(self, req: Request, data: bytes, session: int | None = None) -> bytes:
        return payload(req.seq + 1, req.session if session is None else session, ACK,
                       req.opcode, req.offset, data)

    def _nak(self, req: Request, data: bytes) -> bytes:
        return payload(req.seq + 1, req.session, NAK, req.opcode, req.offset, data)

    def _send(self, client: tuple[int, int], data: bytes) -> None:
        self.link.send(mav.MAVLink_file_transfer_protocol_message(0, client[0], client[1],
                                                                  data))

    # --------------------------------------------------------------------------- bursts
    def _start_burst(self, client: tuple[int, int], req: Request) -> None:
        """Stream the session's file from req.offset (chunks sent by on_tick)."""
        session = self.sessions.get(client, req.session)
        session.burst_offset, session.burst_seq, session.burst_sent = \
            req.offset, req.seq + 1, 0
        self._bursts.add((client, req.session))
        self.link.ticking(self.on_tick)

    def on_tick(self, t_us: int, snapshot: SnapshotFn) -> None:
        """Simulation thread, while bursts run: a few chunks of each."""
        for key in list(self._bursts):
            client, sid = key
            session = self.sessions.open.get(key)
            for _ in range(BURST_CHUNKS_PER_TICK):
                if session is None or session.burst_offset is None or \
                        not self._burst_chunk(client, sid, session):
                    self._bursts.discard(key)
                    break
        if not self._bursts:
            self.link.ticking(self.on_tick, False)

    def _burst_chunk(self, client: tuple[int, int], sid: int, session: fs.Session) -> bool:
        """Send the next chunk of a burst; False once the burst is over."""
        offset, seq = session.burst_offset or 0, session.burst_seq
        session.burst_seq = (seq + 1) & 0xFFFF
        try:
            chunk = self.sessions.read(session, offset, MAX_DATA)
        except fs.FsError as exc:
            session.burst_offset = None
            self._send(client, payload(seq, sid, NAK, BURST_READ, offset, nak_data(exc)))
            return False
        session.burst_offset = offset + len(chunk)
        session.burst_sent += len(chunk)
        complete = session.burst_sent >= BURST_BYTES
        self._send(client, payload(seq, sid, ACK, BURST_READ, offset, chunk, int(complete)))
        if complete:
            session.burst_offset = None
        return not complete
