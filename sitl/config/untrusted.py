"""Untrusted JSON in: bytes from a socket, a bus or a file, decoded with limits and read into
typed values with explicit ranges.

The one rule of every JSON channel (the clock control port, Zenoh commands and queries, the
world protocol; later .plan files, FTP, log download): a payload too big for its channel, not
UTF-8, not JSON or nested deeper than the channel allows is refused before any value is used;
then each field is read once into a typed value: a finite float within a range, an integer
within a range (an integer of 400 digits is compared, never converted), a bool only where a
bool belongs (never for a number), a string of bounded length (from a set of choices), a list
of exactly n numbers.  Anything else raises `Refused`, whose text says why in one line.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Collection, Iterable
from dataclasses import dataclass
from typing import Any

FLOAT32_MAX = 3.4028234663852886e38   # the largest value a MAVLink float field carries
SHOWN_CHARS = 40                      # an echoed bad value is cut to this many characters


class Refused(ValueError):
    """An input that cannot be used; str() is the reason, one line."""


class Undecodable(Refused):
    """Refused before any field was read: too big, not UTF-8, too deep, not JSON."""


@dataclass(frozen=True)
class JsonLimits:
    """What one channel accepts before parsing: payload bytes and nesting depth."""

    max_bytes: int
    max_depth: int = 4


_STRING = re.compile(r'"(?:[^"\\]|\\.)*"?', re.DOTALL)
_NOT_BRACKET = re.compile(r"[^\[\]{}]+")


def _depth(text: str) -> int:
    """Deepest nesting of arrays and objects in JSON text (brackets inside strings ignored);
    linear and without recursion, whatever the text."""
    depth = deepest = 0
    for ch in _NOT_BRACKET.sub("", _STRING.sub("", text)):
        depth += 1 if ch in "[{" else -1
        deepest = max(deepest, depth)
    return deepest


def decode(data: bytes | bytearray | memoryview | str, limits: JsonLimits) -> Any:
    """The JSON value of a payload; Refused when too big, not UTF-8, too deep or not JSON.
    NaN and Infinity tokens decode to floats (the field readers refuse them by name)."""
    size = len(data)
    if size > limits.max_bytes:
        raise Undecodable(f"{size} bytes; at most {limits.max_bytes} bytes")
    if isinstance(data, str):
        text = data
    else:
        try:
            text = bytes(data).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise Undecodable(f"not UTF-8 (byte {exc.start})") from None
    # a text with no more brackets than the limit cannot nest deeper (the scan is skipped for
    # the small flat messages of the world clock, a few per control period)
    if text.count("{") + text.count("[") > limits.max_depth and \
            _depth(text) > limits.max_depth:
        raise Undecodable(f"nested deeper than {limits.max_depth} levels")
    try:
        return json.loads(text)
    except RecursionError:   # (unbalanced brackets can fool the depth scan, never json)
        raise Undecodable(f"nested deeper than {limits.max_depth} levels") from None
    except ValueError as exc:   # JSONDecodeError; an integer beyond Python's digit limit
        raise Undecodable(f"not JSON: {str(exc)[:60]}") from None


def shown(value: Any) -> str:
    """A bad value as a reply may echo it: short, one line."""
    if isinstance(value, bool) or value is None:
        return json.dumps(value)
    if isinstance(value, int):
        return str(value) if abs(value) < 10 ** 30 else "an integer of more than 30 digits"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        text = repr(value)
        return text if len(text) <= SHOWN_CHARS else text[:SHOWN_CHARS - 4] + "...'"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if isinstance(value, dict):
        return "an object"
    return type(value).__name__


def is_number(value: Any) -> bool:
    """An int or a float, not a bool."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _range_text(lo: float, hi: float, lo_open: bool, unit: str) -> str:
    u = f" {unit}" if unit else ""
    return f"{'>' if lo_open else '>='} {lo:g} and <= {hi:g}{u}"


def check_number(value: Any, what: str, lo: float, hi: float, *, lo_open: bool = False,
                 unit: str = "") -> float:
    """value as a float if it is a finite number within lo..hi, else Refused."""
    ok = is_number(value) and (lo < value if lo_open else lo <= value) and value <= hi
    if not ok or not math.isfinite(float(value)):   # (float() only of a value within range)
        raise Refused(f"{what} must be a finite number {_range_text(lo, hi, lo_open, unit)}, "
                      f"got {shown(value)}")
    return float(value)


def check_integer(value: Any, what: str, lo: int, hi: int) -> int:
    """value if it is an int (not a bool, not a float) within lo..hi, else Refused."""
    if not isinstance(value, int) or isinstance(value, bool) or not lo <= value <= hi:
        raise Refused(f"{what} must be an integer >= {lo} and <= {hi}, got {shown(value)}")
    return value


_REQUIRED: Any = object()


class Fields:
    """The keys of one JSON object read into typed values; `what` names it in refusals.
    A key whose value is null counts as absent."""

    def __init__(self, obj: Any, what: str) -> None:
        if not isinstance(obj, dict):
            raise Refused(f"{what} must be a JSON object, got {shown(obj)}")
        self._obj = obj
        self.what = what

    def only(self, keys: Iterable[str]) -> "Fields":
        """Refuse any key not in keys (a typo must not be silently ignored)."""
        allowed = list(keys)
        for key in self._obj:
            if key not in allowed:
                shown_keys = ", ".join(allowed) if allowed else "none"
                raise Refused(f"{self.what} has no key {shown(key)} (keys: {shown_keys})")
        return self

    def has(self, key: str) -> bool:
        return self._obj.get(key) is not None

    def _get(self, key: str, default: Any) -> Any:
        value = self._obj.get(key)
        if value is None:
            if default is _REQUIRED:
                raise Refused(f"{self.what} needs {key}")
            return None
        return value

    def number(self, key: str, lo: float, hi: float, *, default: Any = _REQUIRED,
               lo_open: bool = False, unit: str = "") -> float | None:
        value = self._get(key, default)
        if value is None:
            return default
        return check_number(value, key, lo, hi, lo_open=lo_open, unit=unit)

    def integer(self, key: str, lo: int, hi: int, *, default: Any = _REQUIRED) -> int | None:
        value = self._get(key, default)
        return default if value is None else check_integer(value, key, lo, hi)

    def flag(self, key: str, default: bool = False) -> bool:
        value = self._obj.get(key)
        if value is None:
            return default
        if not isinstance(value, bool):
            raise Refused(f"{key} must be true or false, got {shown(value)}")
        return value

    def text(self, key: str, *, max_chars: int, choices: Collection[str] | None = None,
             default: Any = _REQUIRED) -> str | None:
        value = self._get(key, default)
        if value is None:
            return default
        if not isinstance(value, str) or len(value) > max_chars:
            raise Refused(f"{key} must be a string of at most {max_chars} characters, got "
                          f"{shown(value)}")
        if choices is not None and value not in choices:
            raise Refused(f"{key} must be one of {', '.join(choices)}; got {shown(value)}")
        return value

    def numbers(self, key: str, n: int, lo: float, hi: float, *, default: Any = _REQUIRED,
                unit: str = "") -> list[float] | None:
        """A list of exactly n finite numbers within lo..hi."""
        value = self._get(key, default)
        if value is None:
            return default
        if not isinstance(value, list) or len(value) != n:
            raise Refused(f"{key} needs a list of {n} finite numbers, got {shown(value)}")
        return [check_number(v, f"{key}[{k}]", lo, hi, unit=unit) for k, v in enumerate(value)]


def request_id(obj: Any, max_chars: int = 64) -> int | str | None:
    """The "id" a reply echoes: an integer within +-2**53 or a short string; None when absent
    or unusable (the reply then carries no id rather than a hostile one)."""
    if not isinstance(obj, dict):
        return None
    value = obj.get("id")
    if isinstance(value, bool):
        return None
    if isinstance(value, int) and -2**53 <= value <= 2**53:
        return value
    if isinstance(value, str) and len(value) <= max_chars:
        return value
    return None
