"""Which service of a link handles which message and command, and the services themselves.

The tables depend only on the list of service factories, so they are built once (from the
first link made with that list, and the declarations of its ``Deferred`` services, which
that link does not build) and shared by every link that has it.  A service that keeps no
hooks (no ``on_events`` / ``on_wall``, not one of the link's entry points) is built only when
a message or command of its own first arrives, or when asked for by name: most links of a
swarm never see a FOLLOW_TARGET, an FTP request or a motor test.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mav

from sitl.links.mavlink.services import Deferred
from sitl.links.mavlink.services.base import Service, ServiceFactory

if TYPE_CHECKING:
    from sitl.links.mavlink.link import MavlinkLink

# per message id: the fields naming its target system and component (None: it has none) and
# the services (by name) that handle it
Route = tuple[str | None, str | None, tuple[str, ...]]
ENTRY_POINTS = ("heartbeat", "statustext", "streams")   # the link binds these at once


@dataclass(frozen=True)
class Tables:
    """A list of services' shared tables."""

    routes: dict[int, Route]
    command_owners: dict[int, str]
    factories: dict[str, ServiceFactory]   # by service name, in registry order
    eager: tuple[str, ...]                 # built with the link (registry order)


_TABLES: dict[tuple[ServiceFactory, ...], Tables] = {}


def target_fields(msg_id: int) -> tuple[str | None, str | None]:
    """The fields of a message that address a system and a component (MANUAL_CONTROL says
    just ``target``; HEARTBEAT has neither, SET_MODE no component)."""
    fields = mav.mavlink_map[msg_id].fieldnames
    system = "target_system" if "target_system" in fields else \
        "target" if "target" in fields else None
    component = "target_component" if system and "target_component" in fields else None
    return system, component


Declared = Service | Deferred   # what the tables are learnt from


def _routes(services: Sequence[Declared]) -> dict[int, Route]:
    table: dict[int, Route] = {}
    for service in services:
        for msg_id in service.messages:
            system, component, names = table.get(msg_id, (*target_fields(msg_id), ()))
            table[msg_id] = (system, component, names + (service.name,))
    return table


def _command_owners(services: Sequence[Declared]) -> dict[int, str]:
    table: dict[int, str] = {}
    for service in services:
        for command in getattr(service, "commands", {}):
            if command in table:
                raise ValueError(f"MAVLink command {command} registered twice "
                                 f"(again by {service.name})")
            table[command] = service.name
    return table


def _is_eager(service: Declared) -> bool:
    return service.name in ENTRY_POINTS or hasattr(service, "on_events") or \
        hasattr(service, "on_wall")


class LinkServices(dict[str, Service]):
    """One link's services by name; a lazy one is built on first use (``__missing__``)."""

    def __init__(self, link: "MavlinkLink", factories: Sequence[ServiceFactory]) -> None:
        super().__init__()
        self._link = link
        key = tuple(factories)
        tables = _TABLES.get(key)
        if tables is None:   # the first link with these services: build them, learn
            built = [make if isinstance(make, Deferred) else make(link) for make in factories]
            names = [s.name for s in built]
            for name in names:
                if names.count(name) > 1:
                    raise ValueError(f"two MAVLink services named {name!r}")
            tables = _TABLES[key] = Tables(
                _routes(built), _command_owners(built), dict(zip(names, factories)),
                tuple(s.name for s in built if _is_eager(s)))
            self.update((s.name, s) for s in built if not isinstance(s, Deferred))
        else:
            for name in tables.eager:
                self[name] = tables.factories[name](link)
        self.tables = tables

    def __missing__(self, name: str) -> Service:
        service = self[name] = self.tables.factories[name](self._link)   # KeyError: unknown
        return service

    def every(self) -> list[Service]:
        """Every service of the link, in registry order (the lazy ones built now)."""
        return [self[name] for name in self.tables.factories]
