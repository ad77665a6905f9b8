"""The untrusted-input readers (sitl.config.untrusted) word for word: what each refusal says
(the field, its range and unit, the bad value as echoed), each range edge, and the echo of a
bad value (short, one line); the reply id a channel may echo."""

from __future__ import annotations

import math

import pytest

from sitl.config.untrusted import (
    SHOWN_CHARS, Fields, JsonLimits, Refused, check_integer, check_number, decode, request_id,
    shown,
)


@pytest.mark.parametrize("value,text", [
    (True, "true"), (None, "null"), (0, "0"), (-12, "-12"), (10 ** 30 - 1, str(10 ** 30 - 1)),
    (10 ** 30, "an integer of more than 30 digits"), (-(10 ** 30), "an integer of more than 30 digits"),
    (1.5, "1.5"), (math.inf, "inf"), ("abc", "'abc'"), ("x" * (SHOWN_CHARS - 2), repr("x" * 38)),
    ("x" * (SHOWN_CHARS - 1), "'" + "x" * (SHOWN_CHARS - 5) + "...'"),
    ([1, 2, 3], "a list of 3"), ({"a": 1}, "an object"), (b"raw", "bytes"),
])
def test_a_bad_value_is_echoed_short_and_on_one_line(value, text):
    assert shown(value) == text
    assert len(shown("y" * 1000)) == SHOWN_CHARS


def _refusal(fn, *args, **kw) -> str:
    with pytest.raises(Refused) as err:
        fn(*args, **kw)
    return str(err.value)


def test_numbers_are_finite_and_within_their_range_edges_included():
    assert check_number(0, "x", 0.0, 1.0) == 0.0 and check_number(1.0, "x", 0.0, 1.0) == 1.0
    assert isinstance(check_number(1, "x", 0.0, 1.0), float)
    assert _refusal(check_number, 1.5, "speed_factor", 0.01, 1.0, unit="x") == \
        "speed_factor must be a finite number >= 0.01 and <= 1 x, got 1.5"
    assert _refusal(check_number, 0.0, "dt", 0.0, 2.0, lo_open=True) == \
        "dt must be a finite number > 0 and <= 2, got 0.0"
    assert check_number(1e-9, "dt", 0.0, 2.0, lo_open=True) == 1e-9
    assert _refusal(check_number, -0.1, "x", 0.0, 1.0).endswith(">= 0 and <= 1, got -0.1")
    for bad in (math.nan, math.inf, True, "1", None):
        assert _refusal(check_number, bad, "x", -math.inf, math.inf).startswith(
            "x must be a finite number")


def test_integers_are_ints_within_their_range_edges_included():
    assert check_integer(0, "n", 0, 5) == 0 and check_integer(5, "n", 0, 5) == 5
    for bad in (-1, 6, 2.0, True):
        assert _refusal(check_integer, bad, "n", 0, 5) == \
            f"n must be an integer >= 0 and <= 5, got {shown(bad)}"


def test_fields_read_each_kind_and_say_what_is_wrong_by_name():
    with pytest.raises(Refused, match=r"^a request must be a JSON object, got a list of 0$"):
        Fields([], "a request")
    f = Fields({"a": 1.5, "n": 3, "ok": True, "name": "lockstep", "v": [1, 2, 3], "z": None},
               "the thing")
    assert f.only(("a", "n", "ok", "name", "v", "z")) is f
    assert _refusal(f.only, ("a", "n")) == "the thing has no key 'ok' (keys: a, n)"
    assert _refusal(Fields({"q": 1}, "it").only, ()) == "it has no key 'q' (keys: none)"
    assert f.has("a") and not f.has("z") and not f.has("missing")
    assert f.number("a", 0.0, 2.0) == 1.5 and f.number("z", 0.0, 1.0, default=0.25) == 0.25
    assert f.number("a", 0.0, 2.0, lo_open=True, unit="m") == 1.5
    assert _refusal(f.number, "a", 0.0, 1.0, unit="m") == \
        "a must be a finite number >= 0 and <= 1 m, got 1.5"
    assert _refusal(f.number, "a", 1.5, 2.0, lo_open=True) == \
        "a must be a finite number > 1.5 and <= 2, got 1.5"
    assert _refusal(f.number, "missing", 0.0, 1.0) == "the thing needs missing"
    assert f.integer("n", 0, 3) == 3 and f.integer("z", 0, 3, default=7) == 7
    assert _refusal(f.integer, "n", 0, 2) == "n must be an integer >= 0 and <= 2, got 3"
    assert f.flag("ok") is True and f.flag("z") is False and f.flag("missing", True) is True
    assert _refusal(f.flag, "n") == "n must be true or false, got 3"
    assert f.text("name", max_chars=8) == "lockstep"
    assert f.text("name", max_chars=8, choices=("lockstep", "free-run")) == "lockstep"
    assert f.text("z", max_chars=8, default="d") == "d"
    assert _refusal(f.text, "name", max_chars=7) == \
        "name must be a string of at most 7 characters, got 'lockstep'"
    assert _refusal(f.text, "n", max_chars=7) == \
        "n must be a string of at most 7 characters, got 3"
    assert _refusal(f.text, "name", max_chars=8, choices=("a", "b")) == \
        "name must be one of a, b; got 'lockstep'"
    assert f.numbers("v", 3, 0.0, 3.0) == [1.0, 2.0, 3.0]
    assert f.numbers("z", 3, 0.0, 3.0, default=[0.0]) == [0.0]
    assert _refusal(f.numbers, "v", 2, 0.0, 3.0) == \
        "v needs a list of 2 finite numbers, got a list of 3"
    assert _refusal(f.numbers, "v", 3, 0.0, 2.5, unit="m") == \
        "v[2] must be a finite number >= 0 and <= 2.5 m, got 3"


def test_decode_refuses_by_size_encoding_depth_and_syntax():
    limits = JsonLimits(max_bytes=20, max_depth=2)
    assert decode(b'{"a": [1, 2]}', limits) == {"a": [1, 2]}
    assert decode("[[1]]", limits) == [[1]]
    assert decode(b"1", limits) == 1                               # depth 0
    assert _refusal(decode, b"x" * 21, limits) == "21 bytes; at most 20 bytes"
    assert _refusal(decode, b'"\xff"', limits) == "not UTF-8 (byte 1)"
    assert _refusal(decode, "[[[1]]]", limits) == "nested deeper than 2 levels"
    assert decode('["[[[["]', limits) == ["[[[["]                   # brackets in a string
    assert _refusal(decode, b"{oops", limits).startswith("not JSON: ")


@pytest.mark.parametrize("obj,rid", [
    ({"id": 7}, 7), ({"id": -2 ** 53}, -2 ** 53), ({"id": 2 ** 53}, 2 ** 53),
    ({"id": 2 ** 53 + 1}, None), ({"id": "abc"}, "abc"), ({"id": "x" * 65}, None),
    ({"id": True}, None), ({"id": 1.0}, None), ({}, None), ([1], None),
])
def test_the_reply_id_is_a_safe_integer_or_a_short_string(obj, rid):
    assert request_id(obj) == rid


def test_decode_measures_the_depth_of_objects_and_arrays_past_their_contents():
    limits = JsonLimits(max_bytes=100, max_depth=2)
    assert _refusal(decode, '{"a": {"b": {"c": 1}}}', limits) == "nested deeper than 2 levels"
    assert _refusal(decode, '{"a": [[1]]}', limits) == "nested deeper than 2 levels"
    assert _refusal(decode, "[[1], [[2]]]", limits) == "nested deeper than 2 levels"
    assert decode("[[1], [2], {}]", limits) == [[1], [2], {}]        # many brackets, depth 2
    assert decode(b"\"" + b"y" * 98 + b"\"", limits) == "y" * 98         # exactly 100 bytes


def test_decode_refuses_what_the_json_parser_cannot_nest_and_says_why_it_is_not_json():
    deep = "[" * 50_000 + "]" * 50_000          # within a channel's own depth limit
    assert _refusal(decode, deep, JsonLimits(max_bytes=10**6, max_depth=10**6)) == \
        "nested deeper than 1000000 levels"
    assert _refusal(decode, b"{oops", JsonLimits(max_bytes=20)) == \
        "not JSON: Expecting property name enclosed in double quotes: line 1 co"


def test_required_fields_are_refused_when_absent_and_units_shown_only_when_given():
    f = Fields({"v": [1, 2, 3]}, "the thing")
    assert _refusal(f.text, "name", max_chars=8) == "the thing needs name"
    assert _refusal(f.numbers, "v", 3, 0.0, 2.5) == \
        "v[2] must be a finite number >= 0 and <= 2.5, got 3"
    assert _refusal(f.numbers, "w", 3, 0.0, 2.5) == "the thing needs w"


def test_the_reply_id_edges_are_included_and_a_channel_may_allow_shorter_strings():
    assert request_id({"id": -2 ** 53 - 1}) is None                 # just past the edge
    assert request_id({"id": "x" * 64}) == "x" * 64                 # the longest string
    assert request_id({"id": "y" * 8}, max_chars=7) is None
    assert request_id({"id": "y" * 7}, max_chars=7) == "y" * 7
