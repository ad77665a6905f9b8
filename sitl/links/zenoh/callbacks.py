"""Zenoh callbacks that never raise: an exception in one is counted on its channel (`err`),
told once on stderr, and a query still gets an error reply instead of timing out.  (Zenoh
itself would print a traceback for every sample and leave the query unanswered.)"""

from __future__ import annotations

import json
import sys
import traceback
from collections.abc import Callable
from typing import Any

from sitl.links.channels import ChannelCounters


def guarded(counters: ChannelCounters, what: str,
            callback: Callable[[Any], None]) -> Callable[[Any], None]:
    """callback(x) for Zenoh: whatever it raises is counted, told once on stderr, and a
    query (x with .reply) is answered {"error": ...} rather than left to time out."""
    told = []

    def run(x: Any) -> None:
        try:
            callback(x)
        except Exception as exc:  # noqa: BLE001 - a bad sample must not reach Zenoh
            counters.count("err")
            if not told:
                told.append(exc)
                print(f"sitl: internal error in {what} (counted; the bus goes on):",
                      file=sys.stderr)
                traceback.print_exception(exc, file=sys.stderr)
            if hasattr(x, "reply"):
                try:
                    x.reply(x.key_expr, json.dumps({"error": f"internal error: "
                                                   f"{type(exc).__name__}"}))
                except Exception:  # noqa: BLE001 - (the query may be gone)
                    pass

    return run
