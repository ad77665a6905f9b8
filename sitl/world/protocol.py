"""Messages between the world coordinator and its workers (JSON on keys of keys.py).

    get  sitl/<W>/join?count=N           -> {"worker", "instance", "t_us", "control_dt_us", "mode"}
    put  sitl/<W>/clock/step             {"seq", "t_us"}: advance to t_us (absolute world time)
    put  sitl/<W>/clock/done/<worker>    {"seq", "t_us"}: this worker's vehicles are at t_us
    liveliness sitl/<W>/alive/worker/<worker>   while the worker runs
    put  sitl/<W>/event                  {"t_us", "severity", "text"} (membership changes)
    get  sitl/<W>/info                   -> {"world", "t_us", "mode", "workers", "steps"}
"""

from __future__ import annotations

from sitl.links.zenoh import keys

JOIN = "join"
STEP = "clock/step"
EVENT = "event"
INFO = "info"


def done_key(world: str, worker: str) -> str:
    return keys.world(world, f"clock/done/{worker}")
