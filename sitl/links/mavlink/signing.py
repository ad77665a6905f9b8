"""MAVLink 2 message signing for the links (``sitl run --signing-key-file FILE``).

Key file: the 32-byte secret key, either as exactly 32 raw bytes or as 64 hexadecimal
characters (surrounding whitespace and a trailing newline allowed), e.g. made with
``python -c "import os; print(os.urandom(32).hex())" > key.hex``.  pymavlink clients use the
same bytes: ``conn.setup_signing(key, sign_outgoing=True)``.

When signing is on, every packet the vehicle sends is signed, and a received message that could
change the vehicle's state (anything not in READ_ONLY: commands, parameter sets, mission
uploads, setpoints, mode changes) is dropped and counted unless its signature is valid (right
key, timestamp newer than the last one of its stream).  The key never leaves this module's
objects: it is not printed, logged or sent.
"""

from __future__ import annotations

import hashlib
import time
from pathlib import Path

from pymavlink.dialects.v20 import common as mav

KEY_BYTES = 32
EPOCH_2015_S = 1420070400   # MAVLink signing timestamps count 10 us units since 2015-01-01

# Messages accepted unsigned: they only ask the vehicle to tell something (or acknowledge).
READ_ONLY = frozenset({
    "HEARTBEAT", "PARAM_REQUEST_READ", "PARAM_REQUEST_LIST", "MISSION_REQUEST_LIST",
    "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK", "TIMESYNC", "SYSTEM_TIME", "PING",
    "AUTH_KEY", "STATUSTEXT", "LOG_REQUEST_LIST", "LOG_REQUEST_DATA", "LOG_REQUEST_END",
})


class SigningKeyError(ValueError):
    """A key file that cannot be used; the message names the file and the format."""


def load_key(path: str | Path) -> bytes:
    """The 32-byte key of a key file (raw 32 bytes or 64 hex characters)."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise SigningKeyError(f"signing key file {p}: {exc.strerror}") from None
    if len(data) == KEY_BYTES:
        return data
    text = data.strip()
    if len(text) == 2 * KEY_BYTES:
        try:
            return bytes.fromhex(text.decode("ascii"))
        except (UnicodeDecodeError, ValueError):
            pass
    raise SigningKeyError(f"signing key file {p}: expected 32 raw bytes or 64 hex characters "
                          f"(got {len(data)} bytes)")


def timestamp_now() -> int:
    """The MAVLink signing timestamp of this moment (10 us units since 2015-01-01 UTC)."""
    return int((time.time() - EPOCH_2015_S) * 1e5)


def enable_outgoing(encoder: mav.MAVLink, key: bytes, link_id: int) -> None:
    """Sign every packet encoder packs from now on."""
    encoder.signing.secret_key = key
    encoder.signing.link_id = link_id & 0xFF
    encoder.signing.timestamp = timestamp_now()
    encoder.signing.sign_outgoing = True


class VerifyingParser(mav.MAVLink):
    """A parser that checks signatures and marks each message ``_signed`` (valid) or not.

    Unsigned and badly signed messages are still returned (the link decides what may pass);
    unlike pymavlink's own check, a stream's last timestamp only moves on a valid signature,
    so a forged packet with a far-future timestamp cannot lock the real client out."""

    def __init__(self, key: bytes, sysid: int) -> None:
        super().__init__(None, srcSystem=sysid, srcComponent=1)
        self.robust_parsing = True
        self.signing.secret_key = key
        self.signing.timestamp = timestamp_now()
        self.signing.allow_unsigned_callback = lambda _mav, _msg_id: True

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        key = self.signing.secret_key
        assert key is not None
        tlow, thigh = self.mav_sign_unpacker.unpack(msgbuf[-12:-6])
        timestamp = tlow + (thigh << 32)
        stream = (msgbuf[-13], srcSystem, srcComponent)
        last = self.signing.stream_timestamps.get(stream)
        if last is not None and timestamp <= last:
            return False   # a replay
        if last is None and timestamp + 6_000_000 < self.signing.timestamp:
            return False   # a new stream more than a minute in the past
        if hashlib.sha256(key + bytes(msgbuf[:-6])).digest()[:6] != bytes(msgbuf[-6:]):
            return False
        self.signing.stream_timestamps[stream] = timestamp
        self.signing.timestamp = max(self.signing.timestamp, timestamp)
        return True


def needs_signature(kind: str) -> bool:
    """Must a received message of this type be validly signed to be acted on?"""
    return kind not in READ_ONLY
