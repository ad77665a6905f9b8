"""Hostile-input counters of a MAVLink link.

Everything a link receives is untrusted.  The rule: a malformed or unusable message is dropped
or refused (with the matching ACK), counted here, and the flight goes on.  Clamping a usable
setpoint to the vehicle's limits is the port's job (sitl.engine.limits), the same for every
transport.
"""

from __future__ import annotations

from collections.abc import Mapping

# per-link counters (MavlinkLink.stats); the "bad" ones are reported in STATUSTEXT and SYS_STATUS
COUNTERS = ("rx", "tx", "rx_bad", "rx_ignored", "rx_mavlink1", "rx_unknown", "rx_refused",
            "rx_unsigned", "rx_dropped", "sp_clamped", "handler_errors", "tx_suppressed",
            "tx_forwarded")
REPORTED = (("bad", "rx_bad"), ("unk", "rx_unknown"), ("ign", "rx_ignored"),
            ("ref", "rx_refused"), ("sig", "rx_unsigned"), ("drop", "rx_dropped"),
            ("clamp", "sp_clamped"), ("err", "handler_errors"))


def new_counters() -> dict[str, int]:
    """A link's counters, all zero."""
    return dict.fromkeys(COUNTERS, 0)


def counters_report(name: str, stats: Mapping[str, int]) -> str:
    """One line of the hostile-input counters, e.g. 'Link api: rx 1200 bad 3 ref 1 ...'."""
    parts = [f"{label} {stats[key]}" for label, key in REPORTED if stats[key]]
    return f"Link {name}: rx {stats['rx']} " + " ".join(parts)
