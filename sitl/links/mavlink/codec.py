"""MAVLink 2 encoding for the links: pymavlink's messages, packed on a fast path.

pymavlink's generated ``pack()`` builds the payload with one struct call and hands it to
``MAVLink_message._pack``, which spends most of its ~3 us on header objects and a pure-Python
CRC.  Encoders made here pack unsigned MAVLink 2 frames with one struct call and fastcrc instead
(same bytes; signed or MAVLink 1 frames still take pymavlink's own path), and advance the
sequence number per packet as ``MAVLink.send`` would.
"""

from __future__ import annotations

import struct
from typing import Any

from fastcrc.crc16 import mcrf4xx
from pymavlink.dialects.v20 import common as mav

# the header after the magic byte: length, incompat and compat flags, seq, system, component,
# message id (24 bits)
_HEADER = struct.Struct("<BBBBBBHB")
_MAGIC = b"\xfd"
_original_pack = mav.MAVLink_message._pack


_BYTE = [bytes((k,)) for k in range(256)]   # crc_extra and seq bytes


def _fast_pack(self, mavobj, crc_extra, payload, force_mavlink1=False):
    if force_mavlink1 or not getattr(mavobj, "sitl_fast", False) or mavobj.signing.sign_outgoing:
        return _original_pack(self, mavobj, crc_extra, payload, force_mavlink1)
    payload = payload.rstrip(b"\0") or payload[:1]   # MAVLink 2 trims trailing zeros
    mid = self._header.msgId
    body = _HEADER.pack(len(payload), 0, 0, mavobj.seq, mavobj.srcSystem, mavobj.srcComponent,
                        mid & 0xFFFF, mid >> 16) + payload
    # the CRC runs over header (without the magic byte), payload, then crc_extra
    crc = mcrf4xx(body + _BYTE[crc_extra], 0xFFFF)
    self._payload = payload
    self._crc = crc
    packet = b"".join((_MAGIC, body, crc.to_bytes(2, "little")))
    self._msgbuf = packet   # bytes (pymavlink keeps a bytearray; nothing here mutates it)
    return packet


mav.MAVLink_message._pack = _fast_pack  # only encoders with sitl_fast take the fast path

# every pymavlink MAVLink object makes its own struct.Struct unpackers (~0.8 KiB); they are
# read-only, so a swarm's encoders and parsers (two or more per vehicle) share one set
_UNPACKERS = tuple(name for name, value in vars(mav.MAVLink(None)).items()
                   if isinstance(value, struct.Struct))
_SHARED = mav.MAVLink(None)


def share_unpackers(m: mav.MAVLink) -> mav.MAVLink:
    """Give m the shared unpackers in place of its own; returns m."""
    for name in _UNPACKERS:
        setattr(m, name, getattr(_SHARED, name))
    return m


class Encoder(mav.MAVLink):
    """A MAVLink 2 encoder for one link: ``encode(msg)`` returns the packet, seq advanced."""

    sitl_fast = True
    _seqs: Any = None   # with bind_sequence: the array the sequence number lives in
    _slot = 0

    def __init__(self, sysid: int, compid: int) -> None:
        super().__init__(None, srcSystem=sysid, srcComponent=compid)
        share_unpackers(self)

    @property   # type: ignore[override]
    def seq(self) -> int:
        """The next packet's sequence number."""
        seqs = self._seqs
        return self._seq if seqs is None else int(seqs[self._slot])

    @seq.setter
    def seq(self, value: int) -> None:
        if self._seqs is None:
            self._seq = value
        else:
            self._seqs[self._slot] = value

    def bind_sequence(self, seqs: Any, slot: int) -> None:
        """Keep the sequence number in seqs[slot] from now on (a compiled framer that
        sends on this link's behalf advances it there)."""
        seqs[slot] = self.seq
        self._seqs, self._slot = seqs, slot

    def encode(self, msg: mav.MAVLink_message) -> bytes:
        buf = msg.pack(self)
        self.seq = (self.seq + 1) % 256
        self.total_packets_sent += 1
        self.total_bytes_sent += len(buf)
        return buf

    def frame(self, msg_id: int, crc_extra: int, payload: bytes) -> bytes:
        """An unsigned MAVLink 2 frame of a packed payload (trailing zeros trimmed), with this
        encoder's next sequence number: no message object per frame (bulk data, streams)."""
        payload = payload.rstrip(b"\0") or payload[:1]
        seq = self.seq
        body = _HEADER.pack(len(payload), 0, 0, seq, self.srcSystem, self.srcComponent,
                            msg_id & 0xFFFF, msg_id >> 16) + payload
        crc = mcrf4xx(body + _BYTE[crc_extra], 0xFFFF)   # one call: header, payload, extra
        self.seq = (seq + 1) % 256
        self.total_packets_sent += 1
        self.total_bytes_sent += len(body) + 3
        return b"".join((_MAGIC, body, crc.to_bytes(2, "little")))

    def resequence(self, packet: bytes, crc_extra: int) -> bytes:
        """The same unsigned packet with this encoder's next sequence number."""
        seq = self.seq
        body = b"".join((packet[1:4], _BYTE[seq], packet[5:-2]))
        crc = mcrf4xx(body + _BYTE[crc_extra], 0xFFFF)
        self.seq = (seq + 1) % 256
        self.total_packets_sent += 1
        self.total_bytes_sent += len(packet)
        return b"".join((_MAGIC, body, crc.to_bytes(2, "little")))
