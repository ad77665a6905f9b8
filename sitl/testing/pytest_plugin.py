"""pytest plugin (entry point ``pytest11``): ``sitl_vehicle`` gives each test a live vehicle.

    def test_my_mission(sitl_vehicle):
        fly_my_mission(sitl_vehicle.mavsdk_address)     # or sitl_vehicle.pymavlink_address

Every test gets a fresh vehicle on free ports, stopped afterwards even when the test fails;
a failing test's report names the vehicle's .tlog.  Options: ``--sitl-speed-factor X``,
``--sitl-scenario FILE``.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from sitl.testing.vehicle import LiveVehicle, live_vehicle

_TLOG_KEY = pytest.StashKey[str]()


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("sitl", "sitl simulated vehicle")
    group.addoption("--sitl-speed-factor", type=float, default=5.0,
                    help="speed factor of the sitl_vehicle fixture's vehicle (default 5)")
    group.addoption("--sitl-scenario", default=None,
                    help="scenario TOML for the sitl_vehicle fixture (default: seed X vehicle)")


@pytest.fixture
def sitl_vehicle(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
                 ) -> Iterator[LiveVehicle]:
    """A running PX4-compatible vehicle (fresh per test) and its connection addresses."""
    cfg = request.config
    log_dir = tmp_path_factory.mktemp("sitl")
    scenario = cfg.getoption("sitl_scenario")
    extra = ["--config", str(Path(scenario).resolve())] if scenario else []
    with live_vehicle(*extra, speed_factor=cfg.getoption("sitl_speed_factor"),
                      log_dir=log_dir) as vehicle:
        request.node.stash[_TLOG_KEY] = str(vehicle.tlog)
        yield vehicle


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo) -> Iterator[None]:
    outcome = yield
    report = outcome.get_result()
    tlog = item.stash.get(_TLOG_KEY, None)
    if tlog and report.failed:
        report.sections.append(("sitl", f"vehicle telemetry log (tlog): {tlog}"))
