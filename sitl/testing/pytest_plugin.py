"""pytest plugin (entry point ``pytest11``): ``sitl_vehicle`` gives each test a live vehicle.

    def test_my_mission(sitl_vehicle):
        fly_my_mission(sitl_vehicle.mavsdk_address)     # or sitl_vehicle.pymavlink_address
        assert sitl_vehicle.truth().altitude_m > 4.0     # the simulator's true state
        assert "Mission finished" in sitl_vehicle.statustexts()

Every test gets a fresh vehicle on free ports, stopped afterwards even when the test fails;
a failing test's report names the vehicle's .tlog and shows what the vehicle said last.
The vehicle offers the ground truth, its STATUSTEXTs so far, fault injection and the clock
(`sitl.testing.harness.Harness`).  Options: ``--sitl-speed-factor X``, ``--sitl-scenario
FILE``, ``--sitl-mission FILE.plan`` (the vehicle starts with that mission, geofence and
rally points loaded), ``--sitl-count N`` (a swarm in one process: vehicle k has system id k+1 and MAVSDK
address ``sitl_vehicle.mavsdk_address_of(k)``), ``--sitl-processes P`` (those vehicles
shared out over P worker processes under one clock), ``--sitl-shared`` (one process for the
session, every vehicle reset between tests: forced disarm, parameters to defaults, reboot to
the start state — no process start per test), ``--sitl-lockstep`` (the vehicle's clock
advances only when the test says: ``step``, ``run_until``, ``run_for``).

The plugin imports nothing heavy and sets nothing in the environment until a test asks for
the fixture.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import pytest

if TYPE_CHECKING:
    from sitl.testing.reset import VehicleReset
    from sitl.testing.vehicle import LiveVehicle

_VEHICLE_KEY = pytest.StashKey["LiveVehicle"]()
REPORT_LINES = 15   # console lines shown in a failing test's report


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("sitl", "sitl simulated vehicle")
    group.addoption("--sitl-speed-factor", type=float, default=5.0,
                    help="speed factor of the sitl_vehicle fixture's vehicle (default 5)")
    group.addoption("--sitl-scenario", default=None,
                    help="scenario TOML for the sitl_vehicle fixture (default: seed X vehicle)")
    group.addoption("--sitl-mission", default=None,
                    help="QGroundControl .plan loaded into the sitl_vehicle fixture's vehicle")
    group.addoption("--sitl-count", type=int, default=1,
                    help="vehicles in the sitl_vehicle fixture's process (default 1)")
    group.addoption("--sitl-processes", type=int, default=1,
                    help="worker processes the --sitl-count vehicles are shared out over "
                         "(sitl run --processes; default 1)")
    group.addoption("--sitl-shared", action="store_true",
                    help="one vehicle for the whole session, reset between tests")
    group.addoption("--sitl-lockstep", action="store_true",
                    help="the vehicle's clock advances only when a test steps it "
                         "(sitl_vehicle.step / run_until / run_for)")


def _start(cfg: pytest.Config, log_dir: Path):
    from sitl.testing.vehicle import live_vehicle

    scenario = cfg.getoption("sitl_scenario")
    args = ["--config", str(Path(scenario).resolve())] if scenario else []
    mission = cfg.getoption("sitl_mission")
    if mission:
        args += ["--mission", str(Path(mission).resolve())]
    if cfg.getoption("sitl_processes") > 1:
        args += ["--processes", str(cfg.getoption("sitl_processes"))]
    return live_vehicle(*args, speed_factor=cfg.getoption("sitl_speed_factor"), log_dir=log_dir,
                        count=cfg.getoption("sitl_count"), instrumented=True,
                        lockstep=cfg.getoption("sitl_lockstep"))


@pytest.fixture(scope="session")
def _sitl_shared_vehicle(request: pytest.FixtureRequest,
                         tmp_path_factory: pytest.TempPathFactory
                         ) -> Iterator[tuple["LiveVehicle", list["VehicleReset"]] | None]:
    if not request.config.getoption("sitl_shared"):
        yield None
        return
    from sitl.testing.reset import VehicleReset

    with _start(request.config, tmp_path_factory.mktemp("sitl")) as vehicle:
        yield vehicle, [VehicleReset(vehicle.command_link(k)) for k in range(vehicle.count)]


@pytest.fixture
def sitl_vehicle(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory,
                 _sitl_shared_vehicle) -> Iterator["LiveVehicle"]:
    """A running PX4-compatible vehicle in its start state: its connection addresses, ground
    truth, STATUSTEXTs, fault injection and clock."""
    if _sitl_shared_vehicle is not None:
        vehicle, resets = _sitl_shared_vehicle
        for reset in resets:
            reset()
        request.node.stash[_VEHICLE_KEY] = vehicle
        yield vehicle
        return
    with _start(request.config, tmp_path_factory.mktemp("sitl")) as vehicle:
        request.node.stash[_VEHICLE_KEY] = vehicle
        yield vehicle


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo) -> Iterator[None]:
    outcome = yield
    report = outcome.get_result()
    vehicle = item.stash.get(_VEHICLE_KEY, None)
    if vehicle is None or not report.failed:
        return
    if vehicle.tlog:
        report.sections.append(("sitl", f"vehicle telemetry log (tlog): {vehicle.tlog}"))
    if vehicle.output is not None:
        said = [f"[t={c.t_s:.3f} s] vehicle {c.sysid}: {f'[{c.tag}] ' if c.tag else ''}"
                f"{c.text}" for c in vehicle.output.console()[-REPORT_LINES:]]
        if said:
            report.sections.append(("sitl", "the vehicle said, last:\n" + "\n".join(said)))
