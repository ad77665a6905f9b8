"""The ULog file format as PX4's logger writes it: the header, the definition messages and the
data messages, packed with struct (single records) and numpy structured arrays (many records).

A ULog file is a 16-byte header (magic, version 1, start timestamp in us) followed by messages,
each a 3-byte header (uint16 payload size, uint8 type) and its payload, little-endian, no
padding.  The definitions section holds the flag bits ('B', first), the formats ('F'), the
information ('I') and the initial parameters ('P'); the data section starts with the first
subscription ('A') and holds data ('D'), logged strings ('L'), parameter changes ('P') and
sync markers ('S').  pyulog, Flight Review and PlotJuggler read it.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

import numpy as np

MAGIC = b"ULog\x01\x12\x35"
VERSION = 1
SYNC_MAGIC = bytes((0x2F, 0x73, 0x13, 0x20, 0x25, 0x0C, 0xBB, 0x12))

_MSG_HEADER = struct.Struct("<HB")
_HEADER = struct.Struct("<7sBQ")
_FLAGS = struct.Struct("<8s8s3Q")
_LOGGING = struct.Struct("<HBBQ")      # header + level + timestamp, then the text
_ADD = struct.Struct("<HBBH")          # header + multi_id + msg_id, then the topic name

# ULog field type -> numpy type code (little-endian)
NUMPY_TYPES = {"int8_t": "i1", "uint8_t": "u1", "int16_t": "<i2", "uint16_t": "<u2",
               "int32_t": "<i4", "uint32_t": "<u4", "int64_t": "<i8", "uint64_t": "<u8",
               "float": "<f4", "double": "<f8", "bool": "u1", "char": "S1"}

Field = tuple[str, str]        # (type with optional [n], name), e.g. ("float[4]", "q")


def _message(kind: bytes, payload: bytes) -> bytes:
    return _MSG_HEADER.pack(len(payload), kind[0]) + payload


def file_header(start_us: int) -> bytes:
    """The 16-byte file header: magic, version, the logger's start time (us)."""
    return _HEADER.pack(MAGIC, VERSION, start_us)


def flag_bits() -> bytes:
    """'B': no compatible or incompatible flags, nothing appended."""
    return _message(b"B", _FLAGS.pack(bytes(8), bytes(8), 0, 0, 0))


def format_message(name: str, fields: Sequence[Field]) -> bytes:
    """'F': "name:type field;type field;...", the first field a uint64_t timestamp."""
    text = name + ":" + "".join(f"{t} {n};" for t, n in fields)
    return _message(b"F", text.encode("ascii"))


def _key_value(kind: bytes, type_name: str, key: str, value: bytes) -> bytes:
    k = f"{type_name} {key}".encode("ascii")
    return _message(kind, bytes((len(k),)) + k + value)


def info_string(key: str, value: str) -> bytes:
    """'I' of a string: the key's type is char[len]."""
    data = value.encode("utf-8")
    return _key_value(b"I", f"char[{len(data)}]", key, data)


def info_int(key: str, type_name: str, value: int) -> bytes:
    """'I' of an integer of a ULog type (int32_t, uint32_t...)."""
    return _key_value(b"I", type_name, key, np.array(value, NUMPY_TYPES[type_name]).tobytes())


def parameter(name: str, value: float, is_int: bool) -> bytes:
    """'P': a parameter as PX4 logs it, an int32_t or a float."""
    if is_int:
        return _key_value(b"P", "int32_t", name, struct.pack("<i", int(value)))
    return _key_value(b"P", "float", name, struct.pack("<f", value))


def add_subscription(msg_id: int, name: str, multi_id: int = 0) -> bytes:
    """'A': data messages with msg_id are topic `name`, instance multi_id."""
    text = name.encode("ascii")
    return _ADD.pack(3 + len(text), ord("A"), multi_id, msg_id) + text


def logging(level: int, t_us: int, text: str) -> bytes:
    """'L': a logged string; level is PX4's (and MAV_SEVERITY's) 0 emergency .. 7 debug,
    written as the ASCII digit."""
    data = text.encode("utf-8")
    return _LOGGING.pack(9 + len(data), ord("L"), ord("0") + max(0, min(7, level)),
                         t_us) + data


def sync() -> bytes:
    """'S': the sync marker a reader can find again after a damaged stretch."""
    return _message(b"S", SYNC_MAGIC)


def record_dtype(fields: Sequence[Field]) -> np.dtype:
    """A packed numpy dtype of whole 'D' messages: size, type, msg_id, then the fields."""
    out: list[tuple] = [("_size", "<u2"), ("_type", "u1"), ("_msg_id", "<u2")]
    for type_name, name in fields:
        base, _, count = type_name.partition("[")
        if count:
            out.append((name, NUMPY_TYPES[base], (int(count.rstrip("]")),)))
        else:
            out.append((name, NUMPY_TYPES[base]))
    return np.dtype(out)


def empty_records(dtype: np.dtype, msg_id: int, n: int) -> np.ndarray:
    """n zeroed 'D' records of a topic, headers filled in."""
    rec = np.zeros(n, dtype)
    rec["_size"] = dtype.itemsize - 3
    rec["_type"] = ord("D")
    rec["_msg_id"] = msg_id
    return rec


def whole_messages(data: bytes | bytearray | memoryview) -> int:
    """Length of the complete ULog messages at the start of data (the file header, when data
    starts with it, counts as one)."""
    i = _HEADER.size if bytes(data[:len(MAGIC)]) == MAGIC else 0
    size = len(data)
    while i + 3 <= size:
        n = 3 + (data[i] | (data[i + 1] << 8))
        if i + n > size:
            break
        i += n
    return i if i <= size else 0


def interleave(blocks: Sequence[tuple[np.ndarray, np.ndarray]]) -> bytes:
    """Concatenate records from several blocks in timestamp order (stable): each block is
    (timestamps (n,), records as bytes of n equal-size messages, shape (n, size))."""
    blocks = [(t, r) for t, r in blocks if len(t)]
    if not blocks:
        return b""
    times = np.concatenate([t for t, _ in blocks])
    sizes = np.concatenate([np.full(len(t), r.shape[1], np.int64) for t, r in blocks])
    flat = np.concatenate([r.reshape(-1) for _, r in blocks])
    starts = np.concatenate(([0], np.cumsum(sizes)[:-1]))
    order = np.argsort(times, kind="stable")
    s, n = starts[order], sizes[order]
    out_starts = np.concatenate(([0], np.cumsum(n)[:-1]))
    index = np.repeat(s - out_starts, n) + np.arange(int(n.sum()))
    return flat[index].tobytes()
