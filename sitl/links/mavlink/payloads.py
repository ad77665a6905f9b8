"""Telemetry payloads packed straight from a snapshot, without a pymavlink message object.

A packer returns the payload bytes that pymavlink's generated ``pack()`` would put in the
frame of the builder's message (messages.py): it takes the builder's own field values
(``FIELDS``, the same function) and packs them in pymavlink's wire order with the message
class's struct.  The wire function of a class is generated from the class's metadata, as
pymavlink generates ``pack()`` itself: the constructor's parameters (and defaults) in, the
``ordered_fieldnames`` out (arrays element by element) through ``cls.unpacker``.  Nothing is
rounded or clamped here: the values are the builder's.

The streams (services/streams.py) frame these payloads with ``Encoder.frame`` on unsigned
links: about half the Python work of building the object and encoding it.
"""

from __future__ import annotations

import inspect
import keyword
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mav

from sitl.engine.snapshot import VehicleSnapshot
from sitl.links.mavlink.messages import FIELDS, FieldsFn, LinkContext

WireFn = Callable[..., bytes]           # the constructor's arguments -> payload bytes
Packer = Callable[[VehicleSnapshot, LinkContext], bytes]


def _parameters(cls: type[mav.MAVLink_message]) -> list[inspect.Parameter]:
    """cls's constructor parameters after self (checked to be its field names, plain
    identifiers, of no character-array type: those pack as one string, not element-wise)."""
    params = list(inspect.signature(cls.__init__).parameters.values())[1:]
    names = [p.name for p in params]
    if names != list(cls.fieldnames):
        raise TypeError(f"{cls.msgname}: constructor parameters {names} are not its fields")
    if any(keyword.iskeyword(n) or not n.isidentifier() for n in names):
        raise TypeError(f"{cls.msgname}: a field name is not a plain identifier")
    if any(t.startswith("char") for t in cls.fieldtypes):
        raise TypeError(f"{cls.msgname}: character fields are not packed here")
    return params


def wire_source(cls: type[mav.MAVLink_message]) -> str:
    """The source of cls's wire function: the constructor's parameters, and the arguments of
    pymavlink's ``pack()`` to the class's struct (``ordered_fieldnames``; an array field of
    length n as its elements 0..n-1)."""
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    params = ", ".join(p.name for p in _parameters(cls))
    terms: list[str] = []
    for name in cls.ordered_fieldnames:
        n = lengths[name]
        terms += [f"{name}[{k}]" for k in range(n)] if n else [name]
    return (f"def {cls.msgname.lower()}_payload({params}):\n"
            f"    return _pack({', '.join(terms)})\n")


def wire_function(cls: type[mav.MAVLink_message]) -> WireFn:
    """A function with cls's constructor signature (defaults included) that returns the
    payload ``cls(*args).pack`` packs: pymavlink's struct call, without the object."""
    namespace = {"_pack": cls.unpacker.pack}
    code = compile(wire_source(cls), f"<{cls.msgname} payload>", "exec")
    exec(code, namespace)   # generated from pymavlink's metadata only (see wire_source)
    wire = namespace[f"{cls.msgname.lower()}_payload"]
    defaults = tuple(p.default for p in _parameters(cls) if p.default is not p.empty)
    wire.__defaults__ = defaults or None
    wire.__doc__ = f"The {cls.msgname} payload of the constructor's arguments."
    return wire


def packer(msg_id: int, fields: FieldsFn) -> Packer:
    """The payload packer of message msg_id: its builder's field values, packed."""
    wire = wire_function(mav.mavlink_map[msg_id])

    def pack(s: VehicleSnapshot, c: LinkContext) -> bytes:
        return wire(*fields(s, c))
    pack.__name__ = pack.__qualname__ = wire.__name__
    pack.__doc__ = f"The {mav.mavlink_map[msg_id].msgname} payload of a snapshot."
    return pack


PACKERS: dict[int, tuple[int, Packer]] = {
    mid: (mav.mavlink_map[mid].crc_extra, packer(mid, fields)) for mid, fields in FIELDS.items()}
"""(crc_extra, packer) of every message a builder makes, by message id."""
