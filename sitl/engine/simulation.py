"""The Simulation: owns the clock (integer microseconds) and runs the rate groups of N vehicles.

Per control tick (every ``control_div`` physics steps; ``step(n)`` may stop inside a period):
    sensors.sample -> estimator.update -> autopilot.update (each vehicle) -> control.update (all)
    -> physics.step x ctrl_div
Everything is driven by sim time, so a free-run is bit-for-bit repeatable for a given seed.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from sitl.autopilot import control
from sitl.autopilot.autopilot import Autopilot
from sitl.autopilot.estimator import TruthEstimator
from sitl.autopilot.notices import Outbox
from sitl.autopilot.gains import GAIN_PARAMS, gains_row
from sitl.autopilot.parameters import Parameters
from sitl.autopilot.setpoint import C_DIM, O_DIM, O_THRUST_N, SP_DIM, empty_setpoints
from sitl.autopilot.steady import SteadySet
from sitl.config.schema import HomeConfig, SensorNoiseConfig
from sitl.physics.bodies import Integrator, RigidBodies
from sitl.physics.model import VehicleModel
from sitl.physics.state import P_GRAVITY, POS_E, POS_N, STATE_DIM, VEL
from sitl.sensors.battery import Battery
from sitl.sensors.faults import FailureType
from sitl.sensors.geo import ned_to_geodetic
from sitl.sensors.suite import SensorSuite, differentiate
from sitl.engine.snapshot import VehicleSnapshot

# A callback run once per physics step (for per-step logs); it receives the simulation.
StepHook = Callable[["Simulation"], None]
_new_tuple = tuple.__new__   # a NamedTuple of all its fields without its generated __new__


@dataclass(frozen=True)
class InitialState:
    pos_ned_m: Sequence[float] = (0.0, 0.0, 0.0)
    vel_ned_mps: Sequence[float] = (0.0, 0.0, 0.0)
    euler_rad: Sequence[float] = (0.0, 0.0, 0.0)
    omega_frd_radps: Sequence[float] = (0.0, 0.0, 0.0)
    armed_in_air: bool = False


class Simulation:
    """N vehicles, their sensors, estimators, autopilots and controllers, on one clock."""

    def __init__(self, models: Sequence[VehicleModel], params: Sequence[Parameters],
                 initial: Sequence[InitialState], *, integrator: Integrator = Integrator.RK4,
                 physics_dt_us: int = 1000, control_div: int = 4, ground: bool = True,
                 noise: SensorNoiseConfig = SensorNoiseConfig(), home: HomeConfig = HomeConfig(),
                 seed: int = 0,
                 origin_ne_m: Sequence[Sequence[float]] | None = None) -> None:
        n = len(models)
        if not (len(params) == len(initial) == n):
            raise ValueError("models, params and initial states must have the same length")
        if physics_dt_us <= 0 or control_div < 1:
            raise ValueError("physics_dt_us must be > 0 and control_div >= 1")
        self.n = n
        self.t_us = 0
        self.physics_dt_us = physics_dt_us
        self.control_div = control_div
        self.control_dt_us = physics_dt_us * control_div   # (fixed: both are)
        self.bodies = RigidBodies(models, integrator)
        self.models = tuple(models)
        self.params = list(params)
        for i, ini in enumerate(initial):
            self.bodies.set_state(i, ini.pos_ned_m, ini.vel_ned_mps, ini.euler_rad,
                                  ini.omega_frd_radps)
        self.initial = tuple(initial)
        # each vehicle's local NED frame (its estimate, setpoints, home) is the world frame
        # shifted by its origin, like a PX4 instance whose EKF origin is its own spawn point
        self.origin_ne_m = np.zeros((n, 2)) if origin_ne_m is None else \
            np.array(origin_ne_m, dtype=float).reshape(n, 2)
        self._shifted = bool(self.origin_ne_m.any())
        ground_d = np.array([max(0.0, float(ini.pos_ned_m[2])) for ini in initial])
        if ground:
            self.bodies.ground_d_m[:] = ground_d
        self.home = home
        self.sensors = SensorSuite(n, noise, home, seed)
        self.estimator = TruthEstimator(n, noise, seed, STATE_DIM)
        self.outboxes = [Outbox() for _ in range(n)]   # survive a reboot (reset_vehicle)
        # hovering vehicles whose ticks repeat are skipped (sitl.autopilot.steady)
        self.steady = SteadySet(n, SP_DIM)
        self.autopilots = [self._new_autopilot(i) for i in range(n)]
        r = self.bodies.rotor_speed_radps.shape[1]
        self.setpoints = empty_setpoints(n)
        self.gains = np.stack([gains_row(p) for p in params])
        self.mix = np.zeros((n, r, 4))
        for i, m in enumerate(models):
            self.mix[i, : m.n_rotors] = m.mix
        self.n_rotors = np.array([m.n_rotors for m in models], dtype=np.int64)
        self.speed_min = np.array([m.idle_speed_radps for m in models])
        self.speed_max = np.array([m.max_speed_radps for m in models])
        self.thrust_max = np.array([m.max_thrust_n for m in models])
        self.ctrl_mem = np.zeros((n, C_DIM))
        self.ctrl_out = np.full((n, O_DIM), np.nan)
        self._armed = np.zeros(n, dtype=np.bool_)   # each vehicle's, after its last tick
        for i, p in enumerate(params):
            p.subscribe(self._param_listener(i))
        self.battery = Battery(np.array([m.battery_cells for m in models]),
                               np.array([m.battery_capacity_mah for m in models]),
                               np.array([m.battery_resistance_ohm for m in models]))
        for i, ap in enumerate(self.autopilots):  # failsafes read the battery and GPS fix
            ap.failsafe.bind(self.battery, self.sensors, i)
        self._cm = np.array([m.cm for m in models])
        self._home_geo: dict[int, tuple] = {}
        self._prev_vel = self.bodies.state[:, VEL].copy()
        self._accel_ned = np.zeros((n, 3))
        # physics steps already done in the current control period (0: at a boundary); read
        # once or twice a period by the engine, so a plain attribute (read-only by convention)
        self.phase = 0
        self.physics_steps = 0
        self.rotor_health = np.ones((n, r))
        self._faulty = False
        self._frame_key: tuple[int, int] | None = None
        self._frame: tuple = ()
        self._frame_gen = 0            # bumped when state changes without time passing

    def _new_autopilot(self, i: int) -> Autopilot:
        ini = self.initial[i]
        ground_d = max(0.0, float(ini.pos_ned_m[2]))
        h = self.home
        on, oe = (float(v) for v in self.origin_ne_m[i])
        origin = (h.latitude, h.longitude, h.altitude) if not (on or oe) else \
            ned_to_geodetic(on, oe, 0.0, h.latitude, h.longitude, h.altitude)
        ap = Autopilot(self.params[i], self.models[i], ground_d,
                       home_ned_m=(ini.pos_ned_m[0] - on, ini.pos_ned_m[1] - oe, ground_d),
                       origin=origin, outbox=self.outboxes[i])
        if ini.armed_in_air:
            ap.start_in_air()
        ap.steady = self.steady.slot(i, ap.state)
        return ap

    def reset_vehicle(self, i: int) -> None:
        """Put vehicle i back in its start state (a reboot); parameters are kept."""
        ini = self.initial[i]
        self.bodies.set_state(i, ini.pos_ned_m, ini.vel_ned_mps, ini.euler_rad,
                              ini.omega_frd_radps)
        self.bodies.rotor_speed_radps[i] = 0.0
        self.ctrl_mem[i] = 0.0
        self.ctrl_out[i] = np.nan
        self.battery.consumed_mah[i] = 0.0
        old = self.autopilots[i].steady
        if old is not None:
            old.drop()
        self._prev_vel[i] = self.bodies.state[i, VEL]
        self._accel_ned[i] = 0.0
        self.autopilots[i] = self._new_autopilot(i)
        self.clear_faults(i)
        self.autopilots[i].failsafe.bind(self.battery, self.sensors, i)
        self._frame_gen += 1

    def clear_faults(self, i: int) -> None:
        """Heal every injected failure of vehicle i (motors, sensors, battery)."""
        self.rotor_health[i] = 1.0
        self._faulty = bool((self.rotor_health != 1.0).any())
        self.battery.soc_fault[i] = np.nan
        for name in self.sensors.FAULT_ARRAYS:
            self.sensors.set_fault(name, i, FailureType.OK)

    def _param_listener(self, i: int) -> Callable[[str, float], None]:
        def on_change(name: str, _value: float) -> None:
            steady = self.autopilots[i].steady   # (any parameter may change the next tick)
            if steady is not None:
                steady.drop()
            if name in GAIN_PARAMS:
                self.gains[i] = gains_row(self.params[i])
        return on_change

    @property
    def t_s(self) -> float:
        return self.t_us * 1e-6

    @property
    def truth(self) -> np.ndarray:
        """The true state (N, STATE_DIM); read-only by convention."""
        return self.bodies.state

    def step(self, n: int = 1, step_hook: StepHook | None = None) -> None:
        """Advance exactly n physics steps; the control phase runs at each period boundary."""
        dt_s = self.physics_dt_us * 1e-6
        while n > 0:
            if self.phase == 0:
                self._control_phase()
            k = min(n, self.control_div - self.phase)
            if step_hook is None:
                self.bodies.step(dt_s, k)
                self.t_us += k * self.physics_dt_us
                self.physics_steps += k
            else:
                for _ in range(k):
                    self.bodies.step(dt_s, 1)
                    self.t_us += self.physics_dt_us
                    self.physics_steps += 1
                    step_hook(self)
            n -= k
            self.phase += k
            if self.phase == self.control_div:
                self.phase = 0
                differentiate(self.bodies.state[:, VEL], self._prev_vel,
                              self.control_dt_us * 1e-6, self._accel_ned)

    def _control_phase(self) -> None:
        dt_ctrl_s = self.control_dt_us * 1e-6
        truth = self.bodies.state
        self.sensors.sample(self.t_us, truth, self._accel_ned, self.bodies.params[:, P_GRAVITY])
        self.estimator.update(self.t_us, dt_ctrl_s, truth, self.sensors)
        est = self.estimator.estimate
        if self._shifted:
            est[:, POS_N:POS_E + 1] -= self.origin_ne_m
        self.steady.t_s = self.t_us * 1e-6   # (as Autopilot.update computes it)
        steady_tick = self.steady.count > 0   # (decided before the updates, which change it)
        if steady_tick:
            self._update_autopilots_steady(dt_ctrl_s, est)
        else:
            # (per vehicle: rows by iteration, last thrusts as floats in one go; same values)
            for ap, est_i, sp_i, thrust_n in zip(self.autopilots, est, self.setpoints,
                                                 self.ctrl_out[:, O_THRUST_N].tolist()):
                ap.update(self.t_us, dt_ctrl_s, est_i, thrust_n, sp_i)
        control.update(est, self.setpoints, self.gains, self.bodies.params, self.mix,
                       self.n_rotors, self.speed_min, self.speed_max, self.thrust_max,
                       self.ctrl_mem, dt_ctrl_s, self.bodies.rotor_speed_radps, self.ctrl_out)
        if self._faulty:  # a failed or degraded motor spins at a fraction of its command
            self.bodies.rotor_speed_radps *= self.rotor_health
        if not steady_tick:
            self._armed = np.fromiter([ap.state.armed for ap in self.autopilots], np.bool_,
                                      self.n)
        self.battery.update(dt_ctrl_s, self.bodies.rotor_speed_radps, self._cm, self._armed)

    def _update_autopilots_steady(self, dt_ctrl_s: float, est: np.ndarray) -> None:
        """The autopilots' tick when some vehicles are steady: theirs repeat their setpoint
        rows (written at once; their clock, estimate row and armed flag stand, see
        sitl.autopilot.steady); the others tick in full."""
        t_us, aps, sps, steady = self.t_us, self.autopilots, self.setpoints, self.steady
        quiet = steady.quiet(steady.t_s, est)
        repeat = np.flatnonzero(quiet)
        sps[repeat] = steady.rows[repeat]
        thrusts, armed = self.ctrl_out[:, O_THRUST_N], self._armed
        for k in np.flatnonzero(~quiet).tolist():
            ap = aps[k]
            ap.update(t_us, dt_ctrl_s, est[k], float(thrusts[k]), sps[k])
            armed[k] = ap.state.armed

    def set_rotor_health(self, i: int, rotor: int, factor: float) -> None:
        """Fault injection: rotor (0-based) of vehicle i spins at factor x its command
        (0 = motor off, 1 = healthy)."""
        if not 0 <= rotor < int(self.n_rotors[i]):
            raise ValueError(f"vehicle {i} has rotors 0..{int(self.n_rotors[i]) - 1}")
        if not 0.0 <= factor <= 1.0:
            raise ValueError("rotor health factor must be within 0..1")
        self.rotor_health[i, rotor] = factor
        self._faulty = bool((self.rotor_health != 1.0).any())

    def _telemetry_frame(self) -> tuple:
        """Copies of every per-vehicle array telemetry reads, made once per sim time for all
        vehicles (one C-level copy instead of a dozen small ones per vehicle)."""
        key = (self.t_us, self._frame_gen)
        if self._frame_key != key:
            s, b, bd = self.sensors, self.battery, self.bodies
            self._frame = (
                self.estimator.estimate.copy(), bd.state.copy(), s.accel_frd_mps2.copy(),
                s.gyro_frd_radps.copy(), s.mag_frd_gauss.copy(), s.baro_pressure_pa.tolist(),
                s.baro_alt_m.tolist(), s.gps_lat_deg.tolist(), s.gps_lon_deg.tolist(),
                s.gps_alt_m.tolist(), s.gps_vel_ned_mps.copy(), s.gps_fix_type.tolist(),
                s.gps_satellites.tolist(), s.gps_eph_m.tolist(), bd.rotor_speed_radps.copy(),
                self.setpoints.copy(), self.ctrl_out.copy(), b.voltage_v.tolist(),
                b.current_a.tolist(), b.consumed_mah.tolist(), b.remaining.tolist())
            self._frame_key = key
        return self._frame

    def snapshot(self, i: int) -> VehicleSnapshot:
        """An immutable picture of vehicle i now (for telemetry)."""
        ap = self.autopilots[i]
        home_ned = ap.home_ned_m
        key = tuple(home_ned.tolist())   # floats: numpy scalars would make home_alt_m one
        home = self._home_geo.get(i)
        if home is None or home[0] != key:  # the geodetic home only changes with home itself
            home_copy = home_ned.copy()
            home_copy.flags.writeable = False   # shared by the snapshots until home changes
            home = self._home_geo[i] = (key, ned_to_geodetic(*key, *ap.origin), home_copy)
        lat, lon, alt = home[1]
        m = self.models[i]
        (est, truth, accel, gyro, mag, baro_p, baro_alt, gps_lat, gps_lon, gps_alt, gps_vel,
         fix, sats, eph, rotors, sps, outs, volt, amps, used, remaining) = self._telemetry_frame()
        # tuple.__new__ with every field (as NamedTuple._make does): the generated __new__'s
        # call of 39 arguments costs more than the rest of the tuple's making
        return _new_tuple(VehicleSnapshot, (
            i, self.t_us, est[i], truth[i], accel[i], gyro[i], mag[i], baro_p[i], baro_alt[i],
            gps_lat[i], gps_lon[i], gps_alt[i], gps_vel[i], fix[i], sats[i], eph[i],
            rotors[i, : m.n_rotors], m.max_speed_radps, sps[i], outs[i], ap.armed, ap.mode,
            ap.landed_state, ap.can_arm, home[2], lat, lon, alt, volt[i], amps[i],
            used[i], remaining[i], m.battery_cells,
            m.max_thrust_n, ap.mission_seq, len(ap.plan.items[0]), int(ap.mission_state),
            ap.in_failsafe, ap.crashed))
