"""A notice longer than one STATUSTEXT goes out in MAVLink 2 chunks, as PX4 sends a long log
message: whole UTF-8 characters per chunk, the text whole up to PX4's 127 bytes (the live
check: test_one_port's clamp text, 64 characters, arrives whole after joining)."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from sitl.links.mavlink.services.statustext import MAX_TEXT_BYTES, TEXT_BYTES, text_chunks


def test_a_short_text_is_one_chunk_and_a_long_one_several():
    assert text_chunks("Armed") == [b"Armed"]
    assert text_chunks("a" * 50) == [b"a" * 50]
    assert text_chunks("a" * 51) == [b"a" * 50, b"a"]
    assert text_chunks("a" * 100) == [b"a" * 50, b"a" * 50, b" "]   # the end said
    assert b"".join(text_chunks("x" * 300)) == b"x" * MAX_TEXT_BYTES
    assert b"".join(text_chunks("x" * 300, None)) == b"x" * 300 + b" "


@settings(max_examples=300, derandomize=True)
@given(st.text(max_size=200))
def test_chunks_hold_whole_characters_and_join_to_the_text(text):
    chunks = text_chunks(text)
    assert all(len(c) <= TEXT_BYTES for c in chunks)
    joined = b"".join(c.decode("utf-8").encode("utf-8") for c in chunks)   # each decodes alone
    whole = text.encode("utf-8")
    if len(whole) <= MAX_TEXT_BYTES:
        assert joined.rstrip(b" ") == whole.rstrip(b" ")
    else:
        joined = joined.removesuffix(b" ") if len(joined) % TEXT_BYTES == 1 else joined
        assert whole.startswith(joined) and len(joined) > MAX_TEXT_BYTES - 4
