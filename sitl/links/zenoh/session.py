"""Open Zenoh sessions with the project's defaults: explicit TCP endpoints, no multicast."""

from __future__ import annotations

import json
from collections.abc import Sequence

import zenoh

DEFAULT_LISTEN = "tcp/127.0.0.1:7447"


def config(mode: str, listen: Sequence[str] = (), connect: Sequence[str] = (),
           multicast: bool = False) -> zenoh.Config:
    """A Zenoh Config: mode peer|client|router; multicast scouting off unless asked (CI and
    laptops: only the named endpoints are used)."""
    cfg = zenoh.Config()
    cfg.insert_json5("mode", json.dumps(mode))
    if listen:
        cfg.insert_json5("listen/endpoints", json.dumps(list(listen)))
    if connect:
        cfg.insert_json5("connect/endpoints", json.dumps(list(connect)))
    cfg.insert_json5("scouting/multicast/enabled", json.dumps(multicast))
    return cfg


def open_session(mode: str, listen: Sequence[str] = (), connect: Sequence[str] = (),
                 multicast: bool = False) -> zenoh.Session:
    """Open a session; raises ValueError with Zenoh's reason when it cannot."""
    try:
        return zenoh.open(config(mode, listen, connect, multicast))
    except zenoh.ZError as exc:
        where = ", ".join([*(f"listen {e}" for e in listen), *(f"connect {e}" for e in connect)])
        raise ValueError(f"cannot open a Zenoh session ({where}): {exc}") from None
