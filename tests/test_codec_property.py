"""The fast packer (sitl.links.mavlink.codec) patches pymavlink's private MAVLink_message._pack:
for every message type the vehicle sends, with any field values, its frames must be the bytes
pymavlink itself produces (a pymavlink release that changes those internals fails here)."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl.links.mavlink.codec import Encoder
from sitl.links.mavlink.messages import BUILDERS
from pymavlink.dialects.v20 import common as mav

# what the links send besides the streams of BUILDERS (answers, notices, the mission protocol)
ANSWERS = ("COMMAND_ACK", "STATUSTEXT", "PARAM_VALUE", "MISSION_ACK", "MISSION_COUNT",
           "MISSION_ITEM_INT", "MISSION_ITEM_REACHED", "MISSION_REQUEST_INT")
SENT = sorted(set(BUILDERS) | {getattr(mav, f"MAVLINK_MSG_ID_{name}") for name in ANSWERS})

_INTS = {"int8_t": 8, "int16_t": 16, "int32_t": 32, "int64_t": 64}


def _scalar(ftype: str) -> st.SearchStrategy:
    if ftype == "float":
        return st.floats(width=32) | st.just(0.0)
    if ftype == "double":
        return st.floats() | st.just(0.0)
    if ftype in _INTS:
        bits = _INTS[ftype]
        return st.integers(-(2 ** (bits - 1)), 2 ** (bits - 1) - 1) | st.just(0)
    if ftype.startswith("uint8_t"):
        return st.integers(0, 255) | st.just(0)
    bits = int(ftype.removeprefix("uint").removesuffix("_t"))
    return st.integers(0, 2 ** bits - 1) | st.just(0)


def _field(ftype: str, length: int) -> st.SearchStrategy:
    if ftype == "char":
        return st.binary(max_size=length).map(lambda b: b.replace(b"\0", b"x"))
    if length:
        return st.lists(_scalar(ftype), min_size=length, max_size=length)
    return _scalar(ftype)


def _message(cls: type) -> st.SearchStrategy:
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    fields = [_field(t, lengths[n]) for n, t in zip(cls.fieldnames, cls.fieldtypes)]
    return st.tuples(*fields)


def test_every_message_the_links_send_is_covered():
    assert len(SENT) >= 30
    assert mav.MAVLINK_MSG_ID_HEARTBEAT in SENT and mav.MAVLINK_MSG_ID_STATUSTEXT in SENT


@pytest.mark.parametrize("msg_id", SENT, ids=lambda i: mav.mavlink_map[i].msgname)
def test_fast_packer_gives_pymavlinks_bytes(msg_id):
    cls = mav.mavlink_map[msg_id]

    @settings(max_examples=60, deadline=None)
    @given(values=_message(cls), sysid=st.integers(1, 255), compid=st.integers(0, 255),
           seq=st.integers(0, 255), reseq=st.integers(0, 255))
    def check(values, sysid, compid, seq, reseq):
        fast = Encoder(sysid, compid)
        fast.seq = seq
        packet = fast.encode(cls(*values))
        reference = mav.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        reference.seq = seq
        assert packet == bytes(cls(*values).pack(reference))
        assert fast.seq == (seq + 1) % 256
        # the same frame re-sequenced for another link equals pymavlink's frame at that seq
        other = Encoder(sysid, compid)
        other.seq = reseq
        reference.seq = reseq
        assert other.resequence(packet, cls.crc_extra) == bytes(cls(*values).pack(reference))
        # and pymavlink reads the fast frame back to the same message
        decoded = mav.MAVLink(None).decode(bytearray(packet))
        assert decoded.get_msgId() == msg_id and decoded.get_srcSystem() == sysid

    check()
