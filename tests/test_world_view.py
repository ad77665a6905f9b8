"""A worker's view of the world's states (`runtime.world.states`), over real Zenoh sessions on
loopback: it subscribes on its first read, then keeps the newest decoded state of every
vehicle it hears, counts payloads that are not states and drops them, and is decoded on the
simulation thread's tick (no Zenoh callback per sample)."""

from __future__ import annotations

import time

from sitl.api import Sim
from sitl.links.zenoh import codec
from sitl.links.zenoh.bus import VehicleBus, WorldView
from sitl.links.zenoh.session import open_session
from sitl.testing.ports import free_tcp_port

WORLD = "viewtest"


def _sessions():
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    return open_session("peer", [ep]), open_session("peer", (), [ep])


def _wait(pred, timeout_s: float = 5.0) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.02)
    return False


def test_world_view_keeps_the_newest_state_of_each_vehicle_and_counts_bad_payloads():
    here, there = _sessions()
    view = WorldView(here, WORLD)
    pubs = {v: there.declare_publisher(f"sitl/{WORLD}/vehicle/{v}/state") for v in (7, 8)}
    try:
        assert view.states == {}            # the first read subscribes
        time.sleep(0.3)                     # (the subscription reaches the publisher's side)
        for seq in range(3):
            for v, pub in pubs.items():
                pub.put(codec.encode(v, seq, 1000 * seq + v, [float(v)] * 13, [1.0] * 4))
        pubs[7].put(b"\x02not a state")     # a later layout / garbage: counted, dropped
        assert _wait(lambda: len(view.states) == 2 and view.rx_bad == 1
                     and all(s.seq == 2 for s in view.states.values()))
        st = view.states[8]
        assert (st.vehicle_id, st.t_us, st.pos_ned_m, st.rotor_speeds_radps) == \
            (8, 2008, (8.0, 8.0, 8.0), (1.0,) * 4)
        assert view.states[7].t_us == 2007   # the bad payload did not replace it
    finally:
        view.close()
        assert view.states[7].seq == 2       # closed: the last states stay readable
        for pub in pubs.values():
            pub.undeclare()
        here.close()
        there.close()


def test_a_workers_view_sees_the_other_process_vehicles_drained_on_its_ticks():
    here, there = _sessions()
    mine, theirs = Sim(count=2), Sim(count=3)
    bus = VehicleBus(here, WORLD, mine.engine, [1, 2])
    other = VehicleBus(there, WORLD, theirs.engine, [3, 4, 5])
    try:
        bus.attach()
        other.attach()
        assert bus.world_view.states == {}   # subscribed now: attach's states came before
        time.sleep(0.3)
        theirs.run_for(0.1)   # 50 Hz states: 5 of each vehicle, the last at t = 100 ms
        time.sleep(0.3)
        mine.run_for(0.02)    # its ticks drain what Zenoh queued (1 and 2 hear themselves)
        drained = dict(bus.world_view._states)   # (what the ticks decoded, before a read)
        assert {3, 4, 5} <= set(drained) and drained[4].t_us == 100_000
        assert _wait(lambda: set(bus.world_view.states) == {1, 2, 3, 4, 5})
        assert bus.world_view.rx_bad == 0
    finally:
        bus.close()
        other.close()
        here.close()
        there.close()
