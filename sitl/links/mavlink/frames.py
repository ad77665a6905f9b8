"""Unsigned MAVLink 2 frames of a tick's batched payloads, for every link in one compiled pass.

The streams of a swarm's links are mostly the batched messages (batch.py) at fixed intervals;
scheduled in Python, each packet costs a few microseconds of bookkeeping, framing and CRC.
Here the schedule of those streams is an interval and a next due time per link and message
(arrays), and one kernel call per control tick walks every link: reschedules what is due, frames
the vehicle's payload with the link's next sequence number (the bytes Encoder.frame makes:
trailing zeros trimmed, CRC-16/MCRF4XX over header, payload and crc_extra) and writes the
link's packets of the tick into its row of an output buffer.
"""

from __future__ import annotations

import numpy as np
from numba import njit

MAGIC_V2 = 0xFD
HEADER_LEN = 10     # magic, len, incompat, compat, seq, sysid, compid, msgid (3)
CRC_LEN = 2
NOT_DUE = np.iinfo(np.int64).max


@njit(cache=True, inline="always")
def _crc_byte(crc: int, b: int) -> int:
    """One byte into a CRC-16/MCRF4XX (X.25) accumulator (MAVLink's crc_accumulate)."""
    tmp = (b ^ crc) & 0xFF
    tmp = (tmp ^ (tmp << 4)) & 0xFF
    return ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF


@njit(cache=True)
def write_frame(buf: np.ndarray, pos: int, payload: np.ndarray, msg_id: int, crc_extra: int,
                seq: int, sysid: int, compid: int) -> int:
    """Write one unsigned MAVLink 2 frame of payload at buf[pos:]; the position after it."""
    n = payload.shape[0]
    while n > 1 and payload[n - 1] == 0:   # MAVLink 2 trims trailing zeros (keeps one byte)
        n -= 1
    buf[pos] = MAGIC_V2
    buf[pos + 1] = n
    buf[pos + 2] = 0
    buf[pos + 3] = 0
    buf[pos + 4] = seq
    buf[pos + 5] = sysid
    buf[pos + 6] = compid
    buf[pos + 7] = msg_id & 0xFF
    buf[pos + 8] = (msg_id >> 8) & 0xFF
    buf[pos + 9] = (msg_id >> 16) & 0xFF
    for k in range(n):
        buf[pos + HEADER_LEN + k] = payload[k]
    crc = 0xFFFF
    for k in range(pos + 1, pos + HEADER_LEN + n):
        crc = _crc_byte(crc, buf[k])
    crc = _crc_byte(crc, crc_extra)
    end = pos + HEADER_LEN + n
    buf[end] = crc & 0xFF
    buf[end + 1] = crc >> 8
    return end + CRC_LEN


@njit(cache=True)
def due_types(t_us: int, schedule: np.ndarray, out: np.ndarray) -> bool:
    """out[m]: is message m due on any link at t_us (schedule as emit's)?  Returns whether
    any is."""
    interval_us, next_due_us = schedule[0], schedule[1]
    out[:] = False
    anything = False
    for j in range(interval_us.shape[0]):
        for m in range(interval_us.shape[1]):
            if interval_us[j, m] > 0 and next_due_us[j, m] <= t_us:
                out[m] = True
                anything = True
    return anything


# the columns of a link's row in emit's links array
VEHICLE, SYSID, COMPID, SEQ, FILL, SENT = range(6)
# the rows of emit's meta array (one column per message)
MSG_ID, CRC_EXTRA, OFFSET, SIZE = range(4)


@njit(cache=True)
def emit(t_us, links, schedule, payloads, meta, ok, out, fallback, active):
    """Every link's due batched streams at t_us, framed into out[j].

    links[j]: the link's vehicle, system and component id and sequence number (advanced
    here), then how many bytes and packets of out[j] are this tick's (written here).
    schedule[0] / [1]: (link, message) interval and next due time (0: not streamed / due at
    once), rescheduled here at PX4's fixed intervals, no burst after a gap.  payloads[i]:
    vehicle i's payloads side by side (meta: each message's id, crc_extra, offset and size),
    ok[m, i] whether it holds message m's.  A due payload that is not ok is left to the
    caller: fallback[j, m].  Returns (the earliest next due time, how many links have
    packets: their indices are active[:that], how many fallbacks there are)."""
    earliest = NOT_DUE
    n_active = 0
    n_fallback = 0
    interval_us, next_due_us = schedule[0], schedule[1]
    for j in range(links.shape[0]):
        i = links[j, VEHICLE]
        pos = 0
        count = 0
        s = links[j, SEQ]
        for m in range(interval_us.shape[1]):
            iv = interval_us[j, m]
            if iv <= 0:
                continue
            nd = next_due_us[j, m]
            if nd > t_us:
                earliest = min(earliest, nd)
                continue
            nxt = nd + iv
            if nxt <= t_us:
                nxt = t_us + iv
            next_due_us[j, m] = nxt
            earliest = min(earliest, nxt)
            if not ok[m, i]:
                fallback[j, m] = True
                n_fallback += 1
                continue
            off = meta[OFFSET, m]
            pos = write_frame(out[j], pos, payloads[i, off:off + meta[SIZE, m]],
                              meta[MSG_ID, m], meta[CRC_EXTRA, m], s, links[j, SYSID],
                              links[j, COMPID])
            s = (s + 1) & 0xFF
            count += 1
        links[j, SEQ] = s
        links[j, FILL] = pos
        links[j, SENT] = count
        if pos:
            active[n_active] = j
            n_active += 1
    return earliest, n_active, n_fallback
