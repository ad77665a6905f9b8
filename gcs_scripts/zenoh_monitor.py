"""Live table of every vehicle of a Zenoh world (id, sim time, position, mode, battery), and
optionally a record of every state, status and event to a JSON-lines file.

    python gcs_scripts/zenoh_monitor.py --connect tcp/127.0.0.1:7447 [--world default]
        [--record world.jsonl] [--duration S] [--once]
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time

from sitl.links.zenoh import codec
from sitl.links.zenoh.session import open_session


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--connect", default="tcp/127.0.0.1:7447", help="router or peer endpoint")
    ap.add_argument("--world", default="default")
    ap.add_argument("--record", metavar="FILE", help="append every message as JSON lines")
    ap.add_argument("--period", type=float, default=1.0, help="seconds between tables")
    ap.add_argument("--duration", type=float, help="stop after S wall seconds")
    ap.add_argument("--once", action="store_true", help="print one table (after --period)")
    args = ap.parse_args(argv)
    session = open_session("client", (), [args.connect])
    lock = threading.Lock()
    states: dict[int, codec.State] = {}
    status: dict[int, dict] = {}
    rec = open(args.record, "a", encoding="utf-8") if args.record else None

    def write(kind: str, body: dict) -> None:
        if rec is not None:
            with lock:
                rec.write(json.dumps({"kind": kind, **body}) + "\n")

    def on_state(sample) -> None:
        try:
            st = codec.decode(sample.payload.to_bytes())
        except codec.DecodeError:
            return
        states[st.vehicle_id] = st
        if rec is not None:
            write("state", st._asdict())

    def on_json(kind: str):
        def cb(sample) -> None:
            try:
                body = json.loads(sample.payload.to_bytes())
            except ValueError:
                return
            if kind == "status":
                status[int(body.get("id", -1))] = body
            elif kind == "event":
                print(f"event: {body.get('text')}", flush=True)
            write(kind, body)
        return cb

    w = args.world
    subs = [session.declare_subscriber(f"sitl/{w}/vehicle/*/state", on_state),
            session.declare_subscriber(f"sitl/{w}/vehicle/*/status", on_json("status")),
            session.declare_subscriber(f"sitl/{w}/event", on_json("event"))]
    for reply in session.get(f"sitl/{w}/vehicle/*/status", timeout=2.0):   # status so far
        if reply.ok is not None:
            on_json("status")(reply.ok)
    start = time.monotonic()
    try:
        while True:
            time.sleep(args.period)
            print(f"{'id':>4} {'t_s':>9} {'north_m':>9} {'east_m':>9} {'alt_m':>8} "
                  f"{'mode':<13} {'armed':<5} {'batt%':>5}")
            for vid in sorted(states):
                st, s = states[vid], status.get(vid, {})
                n, e, d = st.pos_ned_m
                print(f"{vid:>4} {st.t_s:>9.3f} {n:>9.2f} {e:>9.2f} {-d:>8.2f} "
                      f"{s.get('mode', '?'):<13} {str(s.get('armed', '?')):<5} "
                      f"{s.get('battery_remaining_pct', '?'):>5}", flush=True)
            if args.once or (args.duration and time.monotonic() - start >= args.duration):
                break
    except KeyboardInterrupt:
        pass
    finally:
        for s in subs:
            s.undeclare()
        session.close()
        if rec is not None:
            rec.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
