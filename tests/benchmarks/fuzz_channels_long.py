"""The long fuzz run of every JSON channel (not part of `make test`, nor of `make bench`: it
takes minutes): 200 000 generated and mutated messages each on the Zenoh command key, the
clock control port and the world protocol, while a vehicle hovers (the corpus and the checks
of tests/test_json_channels.py, ten times longer).

    python tests/benchmarks/fuzz_channels_long.py [--messages N] [--json FILE]

Figures per channel: the messages sent, what the channel counted (rx) and refused (bad: not
decodable; ref: refused for a field; drop: no room; err: an internal error, target 0), the
hover's largest deviation (target <= 0.3 m) and whether a well-formed request was answered
afterwards (target 1).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import channel_fuzz as cf  # noqa: E402
from benchlib import Figures  # noqa: E402
from channel_helpers import (  # noqa: E402
    HOLD_TOL_M, blocking_publisher, hovering_vehicle, hovering_worker, paced, windowed_udp,
    world_sender,
)

RATE_PER_S = 4000


def _channel(out: Figures, name: str, sent: int, counts: dict, deviation_m: float,
             answered: bool) -> None:
    print(f"{name}: {sent} sent; counters {counts}", flush=True)   # (exact, not 3 digits)
    out.add(f"{name}: messages sent", sent)
    for kind in ("rx", "bad", "ref", "drop"):
        out.add(f"{name}: {kind}", counts.get(kind, 0))
    out.add(f"{name}: refused (bad + ref)", counts.get("bad", 0) + counts.get("ref", 0))
    out.add(f"{name}: internal errors", counts.get("err", 0), target=0, op="<=")
    out.add(f"{name}: hover deviation", deviation_m, "m", target=HOLD_TOL_M, op="<=")
    out.add(f"{name}: answers a good request after", float(answered), target=1)


def zenoh_and_control(out: Figures, n: int) -> None:
    zenoh_msgs = cf.corpus(cf.zenoh_messages, n, avoid=cf.ZENOH_AVOID)
    clock_msgs = cf.corpus(cf.clock_messages, n, avoid=cf.CLOCK_AVOID)
    with hovering_vehicle() as hover:
        w = hover.w
        pub = blocking_publisher(w.session, f"sitl/{hover.world}/vehicle/1/cmd")
        t0 = hover.t_us()
        rx0 = hover.inputs("zenoh")["rx"]
        wall = paced(zenoh_msgs, RATE_PER_S, pub.put)
        pub.undeclare()
        got = hover.inputs("zenoh", lambda c: c["rx"] >= rx0 + n, timeout_s=120)
        hover.report("zenoh", int(0.9 * n), timeout_s=30)   # and the report said so
        answered = w.command(1, {"cmd": "mode", "mode": "AUTO.LOITER"})["accepted"]
        out.add("zenoh: wall time", wall, "s")
        _channel(out, "zenoh", n, got, hover.deviation_since_m(t0), answered)

        c = hover.control()
        before = c.status()
        t0 = hover.t_us()
        sent, replies, wall = windowed_udp(hover.control_port, clock_msgs, 48)
        after = c.status()
        got = hover.inputs("control")
        hover.report("control", before["requests"] + n // 2, timeout_s=30)
        out.add("control: wall time", wall, "s")
        out.add("control: replies", replies)
        _channel(out, "control", sent, got, hover.deviation_since_m(t0),
                 bool(after["ok"]) and after["mode"] == before["mode"])
        c.close()


def world(out: Figures, n: int) -> None:
    messages = cf.corpus(cf.world_messages, n)
    with hovering_worker() as hover:
        w = hover.w
        (wid,) = w.get_json(f"sitl/{hover.world}/info")[0]["workers"]
        t0 = hover.t_us()
        send, close, counts = world_sender(hover, wid)
        wall = paced(messages, RATE_PER_S, send)
        close()
        coordinator, steps = hover.inputs("world"), hover.inputs("world-steps")
        hover.report("world", n // 8, timeout_s=30)
        info = w.get_json(f"sitl/{hover.world}/info")[0]
        answered = list(info["workers"]) == [wid]
        merged = {k: coordinator.get(k, 0) + steps.get(k, 0) for k in cf_kinds()}
        merged["rx"] = counts["step"] + counts["done"] + counts["join"] + counts["info"]
        out.add("world: wall time", wall, "s")
        out.add("world: joins refused with a reason", counts["join_error"])
        _channel(out, "world", n, merged, hover.deviation_since_m(t0), answered)


def cf_kinds() -> tuple[str, ...]:
    return ("bad", "ref", "drop", "err")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--messages", type=int, default=200_000)
    ap.add_argument("--json", default="fuzz_channels_long.json")
    args = ap.parse_args()
    out = Figures("fuzz_channels_long")
    start = time.monotonic()
    zenoh_and_control(out, args.messages)
    world(out, args.messages)
    out.add("wall time in all", time.monotonic() - start, "s")
    out.write(args.json, messages_per_channel=args.messages)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
