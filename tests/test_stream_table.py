"""The stream table: every link's batched streams framed in one compiled pass per tick.

Its frames are the encoder's bytes; a swarm streaming through it sends, link by link, the same
packets (the same payloads at the same sim times, one sequence per link) as the per-packet
path a link with a tlog takes."""

from __future__ import annotations

import collections
import socket
import threading

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav

from sitl.app.vehicles import LinkPorts, RunOptions, build_runtime
from sitl.engine.loop import HookOrder
from sitl.links.mavlink.batch import BATCHED, pack_rows
from sitl.links.mavlink.codec import Encoder
from sitl.links.mavlink.frames import write_frame
from sitl.links.mavlink.payloads import PACKERS
from sitl.links.mavlink.stream_table import BLOCK_BYTES
from sitl.physics.state import YAW
from sitl.testing.ports import free_udp_port_blocks
from test_payload_batch import _random_cases, columns_of


@pytest.mark.parametrize("mid", sorted(BATCHED), ids=lambda m: mav.mavlink_map[m].msgname)
def test_compiled_frames_are_the_encoders_bytes(mid):
    rows, ok = pack_rows(mid, columns_of(_random_cases(200, seed=mid)))
    rows = np.vstack([rows, np.zeros_like(rows[:1])])   # and an all-zero payload (one byte kept)
    crc_extra = PACKERS[mid][0]
    buf = np.zeros(BLOCK_BYTES, np.uint8)
    for k, row in enumerate(rows):
        if k < len(ok) and not ok[k]:
            continue
        seq, sysid, compid = (k * 37) % 256, 1 + k % 250, (1, 0, 191)[k % 3]
        end = write_frame(buf, 0, row, mid, crc_extra, seq, sysid, compid)
        encoder = Encoder(sysid, compid)
        encoder.seq = seq
        assert buf[:end].tobytes() == encoder.frame(mid, crc_extra, row.tobytes()), k


def _packets(datagrams: list[bytes]) -> dict[tuple[int, int], list[mav.MAVLink_message]]:
    """Every packet of the datagrams, by (receiving socket, sender system id)."""
    out: dict[tuple[int, int], list] = collections.defaultdict(list)
    parsers: dict[tuple[int, int], mav.MAVLink] = {}
    for port, data in datagrams:
        parser = parsers.setdefault(port, mav.MAVLink(None))
        parser.robust_parsing = True
        for msg in parser.parse_buffer(data) or []:
            assert msg.get_type() != "BAD_DATA", msg
            out[(port, msg.get_srcSystem())].append(msg)
    return out


def _stream(tmp_path, with_tlog: bool, hook=None
            ) -> dict[tuple[int, int], list[mav.MAVLink_message]]:
    """Two vehicles run 1.5 s of sim time in free run, links to sockets here: every packet
    (hook: a tick hook run just before the links')."""
    api, api_local, gcs_local, gcs = free_udp_port_blocks(4, 2)
    socks = []
    for port in (api, api + 1, gcs):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        s.bind(("127.0.0.1", port))
        s.settimeout(0.5)
        socks.append(s)
    runtime, _ = build_runtime(RunOptions(
        count=2, free_run=True, duration_s=1.5, ports=LinkPorts(api, api_local, gcs, gcs_local),
        log_dir=tmp_path if with_tlog else None))
    if hook is not None:
        runtime.add_tick_hook(hook, HookOrder.LINKS - 1)
    datagrams: list[tuple[int, bytes]] = []
    done = threading.Event()

    def read(s: socket.socket) -> None:
        port = s.getsockname()[1]
        while True:
            try:
                datagrams.append((port, s.recv(65535)))
            except socket.timeout:
                if done.is_set():
                    return

    readers = [threading.Thread(target=read, args=(s,)) for s in socks]
    for r in readers:
        r.start()
    try:
        assert (runtime._table is None) == with_tlog
        runtime.run()
    finally:
        done.set()
        for r in readers:
            r.join()
        runtime.close()
        for s in socks:
            s.close()
    return _packets(datagrams)


# what differs between two runs: the wall clock (SYSTEM_TIME's Unix time) and the 1 Hz
# wall-clock HEARTBEAT floor
_WALL = {mav.MAVLINK_MSG_ID_HEARTBEAT, mav.MAVLINK_MSG_ID_SYSTEM_TIME}


def _by_payload(msgs: list[mav.MAVLink_message]) -> collections.Counter:
    return collections.Counter((m.get_msgId(), bytes(m.get_payload())) for m in msgs
                               if m.get_msgId() not in _WALL)


def test_a_swarms_table_streams_the_packets_of_the_per_packet_path(tmp_path):
    table = _stream(tmp_path / "a", with_tlog=False)
    per_packet = _stream(tmp_path / "b", with_tlog=True)
    # the links are named by where they send to: the same set in both runs
    api_a = sorted(k for k in table if k[0] != max(p for p, _ in table))
    assert len(table) == len(per_packet) == 4
    for (port_a, sysid), (port_b, sysid_b) in zip(sorted(table), sorted(per_packet)):
        assert sysid == sysid_b
        got, want = table[(port_a, sysid)], per_packet[(port_b, sysid)]
        # one monotonic sequence per link, nothing lost or repeated
        seqs = [m.get_seq() for m in got]
        assert all((b - a) % 256 == 1 for a, b in zip(seqs, seqs[1:])), seqs[:20]
        counts = collections.Counter(m.get_msgId() for m in got)
        assert BATCHED & set(counts), counts
        assert _by_payload(got) == _by_payload(want), (port_a, sysid)
    # the API link streams ATTITUDE at 100 Hz of sim time: 1.5 s, the first tick included
    for key in api_a:
        n = sum(m.get_msgId() == mav.MAVLINK_MSG_ID_ATTITUDE for m in table[key])
        assert 150 <= n <= 152, n


def test_a_row_the_batch_cannot_pack_goes_out_built_from_the_snapshot(tmp_path):
    """Vehicle 1's yaw unknown for one tick (a NaN the batch does not pack) at 0.512 s, when
    of the messages with a yaw only the API link's ATTITUDE (100 Hz, due at 0.51 s) goes
    out: it still goes out, built from the snapshot (yaw NaN), in sequence with the rest."""
    def unknown_yaw(sim) -> None:
        if sim.t_us == 512_000:
            sim.estimator.estimate[0, YAW] = float("nan")

    packets = _stream(tmp_path, with_tlog=False, hook=unknown_yaw)
    gcs = max(port for port, _ in packets)
    for (port, sysid), msgs in packets.items():
        seqs = [m.get_seq() for m in msgs]
        assert all((b - a) % 256 == 1 for a, b in zip(seqs, seqs[1:]))
        at = [m for m in msgs if m.get_type() == "ATTITUDE" and m.time_boot_ms == 512]
        if port == gcs:   # 50 Hz there: none at 0.512 s
            assert not at
            continue
        assert len(at) == 1, (port, sysid)
        assert (at[0].yaw != at[0].yaw) == (sysid == 1), (port, sysid, at[0].yaw)
