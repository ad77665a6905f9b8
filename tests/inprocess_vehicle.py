"""`sitl run` inside the test process (not a test module): the runtime that `sitl run` builds
(its links on real UDP sockets on 127.0.0.1, free ports), its simulation thread started here.

A live vehicle in a subprocess is the end-to-end check; this one runs the same code in the
test's own process, so a tool that watches which code a test runs (mutation testing) sees it,
and it starts in a fraction of a second.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager

from live_vehicle import free_udp_ports
from sitl.app.vehicles import LinkPorts, RunOptions, build_runtime
from sitl.app.runtime import Runtime


@contextmanager
def inprocess_vehicle(speed_factor: float = 1.0) -> Iterator[tuple[Runtime, str]]:
    """A running one-vehicle runtime and the pymavlink address of its GCS link; stopped and
    its sockets closed afterwards."""
    api_remote, api_local, gcs_remote, gcs_local = free_udp_ports(4)
    ports = LinkPorts(api_remote_base=api_remote, api_local_base=api_local,
                      gcs_remote=gcs_remote, gcs_local_base=gcs_local)
    runtime, _ = build_runtime(RunOptions(speed_factor=speed_factor, ports=ports))
    thread = threading.Thread(target=runtime.run, name="sitl run (in process)", daemon=True)
    thread.start()
    try:
        yield runtime, f"udpin:127.0.0.1:{gcs_remote}"
    finally:
        runtime.stop()
        thread.join(timeout=5.0)
        runtime.close()
