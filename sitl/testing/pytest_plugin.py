"""pytest plugin (entry point ``pytest11``): ``sitl_vehicle`` gives each test a live vehicle.

    def test_my_mission(sitl_vehicle):
        fly_my_mission(sitl_vehicle.mavsdk_address)     # or sitl_vehicle.pymavlink_address

Every test gets a fresh vehicle on free ports, stopped afterwards even when the test fails;
a failing test's report names the vehicle's .tlog.  Options: ``--sitl-speed-factor X``,
``--sitl-scenario FILE``, ``--sitl-count N`` (a swarm in one process: vehicle k has system id
k+1 and MAVSDK address ``sitl_vehicle.mavsdk_address_of(k)``), ``--sitl-shared`` (one process
for the session, every vehicle reset between tests: forced disarm, parameters to defaults,
reboot to the start state — no process start per test).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from sitl.testing.reset import VehicleReset
from sitl.testing.vehicle import LiveVehicle, free_udp_port_blocks, free_udp_ports, live_vehicle

_TLOG_KEY = pytest.StashKey[str]()


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("sitl", "sitl simulated vehicle")
    group.addoption("--sitl-speed-factor", type=float, default=5.0,
                    help="speed factor of the sitl_vehicle fixture's vehicle (default 5)")
    group.addoption("--sitl-scenario", default=None,
                    help="scenario TOML for the sitl_vehicle fixture (default: seed X vehicle)")
    group.addoption("--sitl-count", type=int, default=1,
                    help="vehicles in the sitl_vehicle fixture's process (default 1)")
    group.addoption("--sitl-shared", action="store_true",
                    help="one vehicle for the whole session, reset between tests")


def _start(cfg: pytest.Config, log_dir: Path, *extra: str):
    scenario = cfg.getoption("sitl_scenario")
    args = (["--config", str(Path(scenario).resolve())] if scenario else []) + list(extra)
    return live_vehicle(*args, speed_factor=cfg.getoption("sitl_speed_factor"), log_dir=log_dir,
                        count=cfg.getoption("sitl_count"))


@pytest.fixture(scope="session")
def _sitl_shared_vehicle(request: pytest.FixtureRequest,
                         tmp_path_factory: pytest.TempPathFactory
                         ) -> Iterator[tuple[LiveVehicle, list[VehicleReset]] | None]:
    if not request.config.getoption("sitl_shared"):
        yield None
        return
    count = request.config.getoption("sitl_count")
    # vehicle k's private reset link is on control_port + k
    control_port = free_udp_ports(1)[0] if count == 1 else free_udp_port_blocks(1, count)[0]
    with _start(request.config, tmp_path_factory.mktemp("sitl"),
                "--link", f"udpin:127.0.0.1:{control_port}") as vehicle:
        resets = [VehicleReset(control_port + k, k + 1) for k in range(count)]
        try:
            yield vehicle, resets
        finally:
            for reset in resets:
                reset.close()


@pytest.fixture
def sitl_vehicle(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory,
                 _sitl_shared_vehicle) -> Iterator[LiveVehicle]:
    """A running PX4-compatible vehicle in its start state, and its connection addresses."""
    if _sitl_shared_vehicle is not None:
        vehicle, resets = _sitl_shared_vehicle
        for reset in resets:
            reset()
        request.node.stash[_TLOG_KEY] = str(vehicle.tlog)
        yield vehicle
        return
    with _start(request.config, tmp_path_factory.mktemp("sitl")) as vehicle:
        request.node.stash[_TLOG_KEY] = str(vehicle.tlog)
        yield vehicle


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo) -> Iterator[None]:
    outcome = yield
    report = outcome.get_result()
    tlog = item.stash.get(_TLOG_KEY, None)
    if tlog and report.failed:
        report.sections.append(("sitl", f"vehicle telemetry log (tlog): {tlog}"))
