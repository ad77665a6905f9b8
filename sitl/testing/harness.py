"""What a mission test wants from a live vehicle besides its own client: the ground truth, the
STATUSTEXTs so far, fault injection and the clock.

Every view reads the running `sitl run` process from outside, the way a user's test would:
- ground truth: the `--truth-log` file (exact doubles, every 20 ms of sim time), read as it
  grows; `truth()` waits until the log has caught up with the vehicle's clock;
- STATUSTEXTs: the `-v` console on the vehicle's stdout (every notice with its sim time);
- faults: MAV_CMD_INJECT_FAILURE on a MAVLink link of the harness's own;
- the clock: the control channel (`--control-port`): pause/resume anywhere, step and
  run_until in lockstep (`run_until` also works in real time: it waits).
Vehicle k of a swarm is instance k, MAVLink system id k + 1.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sitl.output.console import ConsoleLine
from sitl.testing.truth import TruthReader, TruthState

if TYPE_CHECKING:
    from sitl.links.control import ControlClient
    from sitl.testing.command_link import CommandLink
    from sitl.testing.output import ProcessOutput

# FAILURE_UNIT and FAILURE_TYPE of MAV_CMD_INJECT_FAILURE, by the names the harness takes
FAILURE_UNITS = {"gyro": 0, "accel": 1, "mag": 2, "baro": 3, "gps": 4, "battery": 100,
                 "motor": 101}
FAILURE_TYPES = {"ok": 0, "off": 1, "stuck": 2, "garbage": 3, "wrong": 4, "slow": 5}
LOCKSTEP_WAIT_STEP_S = 0.1   # wait_for_statustext in lockstep advances the clock this much


class Harness:
    """Mixed into LiveVehicle; the views exist once `attach_views` has run."""

    output: "ProcessOutput | None" = None
    control_port: int | None = None
    command_port: int | None = None
    truth_path: Path | None = None
    truth_period_us: int = 0
    lockstep: bool = False
    _clock: "ControlClient | None" = None
    _truth: TruthReader | None = None
    _links: "dict[int, CommandLink] | None" = None

    def attach_views(self, control_port: int | None = None, command_port: int | None = None,
                     truth_path: Path | None = None, truth_period_us: int = 0,
                     lockstep: bool = False) -> None:
        self.control_port, self.command_port = control_port, command_port
        self.truth_path, self.truth_period_us = truth_path, truth_period_us
        self.lockstep = lockstep
        self._links = {}
        if truth_path is not None:
            self._truth = TruthReader(truth_path)

    def close_views(self) -> None:
        for link in (self._links or {}).values():
            link.close()
        self._links = {}
        if self._clock is not None:
            self._clock.close()
            self._clock = None

    def _need(self, view: Any, what: str) -> Any:
        if view is None:
            raise RuntimeError(f"{what} needs an instrumented vehicle: the sitl_vehicle fixture "
                               "or live_vehicle(instrumented=True)")
        return view

    # ------------------------------------------------------------------------------ clock
    @property
    def clock(self) -> "ControlClient":
        """The control channel's client (see sitl.links.control.ControlClient)."""
        if self._clock is None:
            from sitl.links.control import ControlClient

            self._clock = ControlClient(self._need(self.control_port, "the clock"))
        return self._clock

    @property
    def sim_time_s(self) -> float:
        """The vehicle's simulated time now."""
        return self.clock.status()["t_us"] * 1e-6

    def pause(self) -> float:
        """Stop sim time (links stay alive: commands are answered); returns the sim time."""
        return self._synced(self.clock.pause())

    def resume(self) -> float:
        return self._synced(self.clock.resume())

    def step(self, n: int = 1) -> float:
        """Lockstep: exactly n physics steps; returns the sim time after them."""
        return self._synced(self.clock.step(n))

    def run_until(self, t_s: float, timeout_s: float = 120.0) -> float:
        """Until sim time t_s: in lockstep the clock is advanced there; in real time this
        waits until the vehicle got there.  Returns the sim time."""
        if self.lockstep:
            return self._synced(self.clock.run_until(t_s))
        deadline = time.monotonic() + timeout_s
        while (now := self.sim_time_s) < t_s:
            if time.monotonic() > deadline:
                raise TimeoutError(f"sim time {now:.3f} s has not reached {t_s:.3f} s within "
                                   f"{timeout_s:g} s")
            time.sleep(0.01)
        return self._synced({"t_us": round(now * 1e6)})

    def run_for(self, dt_s: float, timeout_s: float = 120.0) -> float:
        """run_until(now + dt_s)."""
        return self.run_until(self.sim_time_s + dt_s, timeout_s)

    def _synced(self, status: dict) -> float:
        if self.output is not None:
            self.output.sync()   # every console line up to this moment has been read
        return status["t_us"] * 1e-6

    # ------------------------------------------------------------------------ ground truth
    def truth(self, vehicle: int = 0, timeout_s: float = 5.0) -> TruthState:
        """Vehicle k's true state now (the newest truth row, at most one truth period, 20 ms
        of sim time, before the clock's time when called)."""
        reader = self._need(self._truth, "truth()")
        need_us = self.clock.status()["t_us"] - self.truth_period_us
        deadline = time.monotonic() + timeout_s
        while True:   # the log reaches the file within about 0.5 s of wall time
            reader.poll()
            state = reader.latest(vehicle + 1)
            if state is not None and state.t_us >= need_us:
                return state
            if time.monotonic() > deadline:
                raise TimeoutError(f"no truth row of vehicle {vehicle} at t >= "
                                   f"{need_us * 1e-6:.3f} s in {reader.path}")
            time.sleep(0.02)

    # ------------------------------------------------------------------------- STATUSTEXTs
    def console(self) -> list[ConsoleLine]:
        """Everything the vehicle said so far (STATUSTEXTs and mission progress), with sim
        times."""
        output = self._need(self.output, "console()")
        output.sync()
        return output.console()

    def statustexts(self, vehicle: int | None = None) -> list[str]:
        """The texts of every STATUSTEXT so far (of vehicle k, or of all vehicles)."""
        return [c.text for c in self.console()
                if c.is_statustext and (vehicle is None or c.sysid == vehicle + 1)]

    def wait_for_statustext(self, text: str, timeout_s: float = 30.0,
                            vehicle: int | None = None) -> ConsoleLine:
        """The first STATUSTEXT containing text.  Real time: waits up to timeout_s of wall
        time; lockstep: advances the clock, 0.1 s at a time, up to timeout_s of sim time."""
        end = self.sim_time_s + timeout_s if self.lockstep else time.monotonic() + timeout_s
        while True:
            for c in self.console():
                if c.is_statustext and text in c.text and \
                        (vehicle is None or c.sysid == vehicle + 1):
                    return c
            if self.lockstep:
                if self.sim_time_s >= end:
                    break
                self.run_for(LOCKSTEP_WAIT_STEP_S)
            elif time.monotonic() > end:
                break
            else:
                time.sleep(0.05)
        raise TimeoutError(f"no STATUSTEXT containing {text!r} within {timeout_s:g} s; "
                           f"seen: {self.statustexts(vehicle)}")

    # ------------------------------------------------------------------------------ faults
    def command_link(self, vehicle: int = 0) -> "CommandLink":
        """The harness's own MAVLink link to vehicle k (commands, parameter sets)."""
        from sitl.testing.command_link import CommandLink

        port = self._need(self.command_port, "a command link")
        links = self._links if self._links is not None else {}
        self._links = links
        if vehicle not in links:
            links[vehicle] = CommandLink(port + vehicle, vehicle + 1)
        return links[vehicle]

    def inject_failure(self, unit: str, failure: str = "off", instance: int = 0,
                       vehicle: int = 0) -> None:
        """MAV_CMD_INJECT_FAILURE, as MAVSDK's failure plugin sends it (SYS_FAILURE_EN is set
        to 1 first).  unit: motor, gps, gyro, accel, mag, baro, battery; failure: off, ok,
        stuck, garbage, wrong, slow; instance: the motor number in PX4's order (0 = all).
        Raises CommandError if the vehicle refuses it."""
        if unit not in FAILURE_UNITS or failure not in FAILURE_TYPES:
            raise ValueError(f"unit must be one of {sorted(FAILURE_UNITS)} and failure one of "
                             f"{sorted(FAILURE_TYPES)}, got {unit!r}, {failure!r}")
        link = self.command_link(vehicle)
        link.set_param("SYS_FAILURE_EN", 1)
        link.command(link.M.MAV_CMD_INJECT_FAILURE, FAILURE_UNITS[unit], FAILURE_TYPES[failure],
                     instance)

    def fail_motor(self, motor: int, vehicle: int = 0) -> None:
        """Stop motor `motor` (PX4's motor order: quad-X 1 front-right, 2 rear-left,
        3 front-left, 4 rear-right)."""
        self.inject_failure("motor", "off", motor, vehicle)
