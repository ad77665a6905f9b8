"""A small MAVLink FTP client on the suite's pymavlink MavlinkClient (not a test module):
requests with their own sequence numbers, answers matched by seq + 1, burst reads."""

from __future__ import annotations

import struct
from dataclasses import dataclass

from sitl.links.mavlink.services import ftp as F

HEADER = struct.Struct("<HBBBBBBI")


@dataclass(frozen=True)
class Answer:
    """One FILE_TRANSFER_PROTOCOL answer, decoded."""

    seq: int
    session: int
    opcode: int
    req_opcode: int
    burst_complete: int
    offset: int
    data: bytes

    @property
    def nak(self) -> int | None:
        """The NAK's error code (None for an ACK)."""
        return self.data[0] if self.opcode == F.NAK else None

    @property
    def u32(self) -> int:
        return struct.unpack_from("<I", self.data)[0]


def decode(msg) -> Answer:
    raw = bytes(msg.payload)
    seq, session, opcode, size, req, burst, _pad, offset = HEADER.unpack_from(raw)
    return Answer(seq, session, opcode, req, burst, offset, raw[12:12 + size])


def frame(seq: int, opcode: int, data: bytes = b"", session: int = 0, offset: int = 0,
          size: int | None = None) -> list[int]:
    """A request payload (size: the header's size field, default len(data))."""
    head = HEADER.pack(seq & 0xFFFF, session, opcode, len(data) if size is None else size,
                       0, 0, 0, offset)
    return list((head + data).ljust(251, b"\0"))


class FtpClient:
    """FTP requests to system 1 on one MavlinkClient connection."""

    def __init__(self, c, seq: int = 0) -> None:
        self.c = c
        self.seq = seq

    def send(self, opcode: int, data: bytes = b"", session: int = 0, offset: int = 0,
             size: int | None = None, seq: int | None = None) -> int:
        """Send one request; its sequence number."""
        if seq is None:
            seq, self.seq = self.seq, (self.seq + 1) & 0xFFFF
        self.c.mav.file_transfer_protocol_send(0, 1, 1, frame(seq, opcode, data, session,
                                                              offset, size))
        return seq

    def answer(self, seq: int, opcode: int, since: int, timeout: float = 5.0) -> Answer:
        """The answer to request seq (seq + 1, the request's opcode)."""
        def mine(m) -> bool:
            a = decode(m)
            return a.seq == (seq + 1) & 0xFFFF and a.req_opcode == opcode

        return decode(self.c.expect("FILE_TRANSFER_PROTOCOL", mine, timeout, since,
                                    what=f"an FTP answer to seq {seq} (opcode {opcode})"))

    def request(self, opcode: int, data: bytes = b"", session: int = 0, offset: int = 0,
                size: int | None = None, timeout: float = 5.0) -> Answer:
        """Send a request and wait for its answer."""
        mark = self.c.mark()
        seq = self.send(opcode, data, session, offset, size)
        return self.answer(seq, opcode, mark, timeout)

    def path(self, opcode: int, path: str, **kw) -> Answer:
        return self.request(opcode, path.encode() + b"\0", **kw)

    def read_all(self, session: int, size: int) -> bytes:
        """A whole file of one open session by plain reads."""
        out = bytearray()
        while len(out) < size:
            a = self.request(F.READ, session=session, offset=len(out))
            assert a.opcode == F.ACK and a.offset == len(out), a
            out += a.data
        return bytes(out)
