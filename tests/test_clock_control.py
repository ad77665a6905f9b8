"""ClockControl: lockstep targets are absolute (requests from other threads never overshoot);
its one protocol (handle) against a simulation loop driven as `sitl run` drives it."""

from __future__ import annotations

import threading
import time

import pytest

from sitl.config.untrusted import Refused
from sitl.engine.clock import ClockKind
from sitl.engine.clock_control import (
    UNLIMITED, ClockControl, ClockRequest, parse_request,
)


def test_run_until_after_pending_steps_does_not_add_them_again():
    clock = ClockControl(ClockKind.LOCKSTEP, physics_dt_us=1000)
    clock.start(0, 0)
    assert clock.step(10) == 10                 # not yet stepped by the simulation
    assert clock.run_until(5_000) == 10         # already covered: the target stays
    assert clock.run_until(20_000) == 20        # 20 steps from t = 0, not 10 + 20
    clock.advanced(7_000, 7)                    # the simulation is on its way
    assert clock.allowance() == 13
    assert clock.run_until(25_000) == 25
    assert clock.allowance() == 18


def test_requests_that_need_lockstep_are_refused_otherwise():
    clock = ClockControl(ClockKind.REAL_TIME, physics_dt_us=1000)
    for request in ({"op": "step", "n": 1}, {"op": "run_until", "t_s": 1.0}):
        reply = clock.handle(request)
        assert not reply["ok"] and "lockstep" in reply["error"]
    with pytest.raises(ValueError):
        clock.run_until(1000)


# ------------------------------------------------------- the one protocol, with a simulation
class Loop:
    """The simulation thread's side of the clock, as `sitl run`'s runtime drives it: ask the
    allowance, idle when it is 0, take at most CHUNK physics steps (1 ms each), report."""

    CHUNK = 10

    def __init__(self, clock: ClockControl) -> None:
        self.clock = clock
        self.steps = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        clock = self.clock
        clock.start(0, 0)
        while not self._stop.is_set():
            n = clock.allowance()
            if n == 0:
                clock.idle()
                continue
            self.steps += self.CHUNK if n == UNLIMITED else min(self.CHUNK, n)
            clock.advanced(self.steps * 1000, self.steps)

    def __enter__(self) -> "Loop":
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self.clock.resume()
        self._thread.join(timeout=5.0)


def _ok(clock: ClockControl, request: dict) -> dict:
    reply = clock.handle(request, timeout_s=10.0)
    assert reply["ok"], reply
    return reply


def test_lockstep_steps_and_runs_until_exactly_and_the_status_says_where_it_stands():
    clock = ClockControl(ClockKind.LOCKSTEP, physics_dt_us=1000)
    with Loop(clock) as loop:
        time.sleep(0.05)
        assert loop.steps == 0                                  # lockstep: nothing unasked
        reply = _ok(clock, {"op": "step", "n": 10})
        assert (reply["t_us"], reply["physics_steps"]) == (10_000, 10)
        assert reply["mode"] == "lockstep" and reply["paused"] is False
        reply = _ok(clock, {"op": "run_until", "t_s": 0.0255})  # 15.5 steps: up to 26
        assert (reply["t_us"], reply["physics_steps"]) == (26_000, 26)
        reply = _ok(clock, {"op": "run_until", "t_us": 20_000})  # already past: no step
        assert reply["physics_steps"] == 26
        assert _ok(clock, {"op": "step", "n": 0})["physics_steps"] == 26
        time.sleep(0.05)
        assert loop.steps == 26 and clock.reached(26) and not clock.reached(27)
        assert clock.allow_steps(30) == 30 and clock.wait_steps(30, 5.0)
        assert clock.allow_steps(5) == 30                       # absolute: never back
        assert not clock.wait_steps(31, 0.05)                   # not allowed: times out
        reply = clock.handle({"op": "step", "n": 1}, timeout_s=10.0)
        assert reply["ok"] and reply["physics_steps"] == 31


def test_pause_stops_sim_time_until_resume_and_refuses_steps_meanwhile():
    clock = ClockControl(ClockKind.FREE_RUN, physics_dt_us=1000)
    with Loop(clock) as loop:
        clock.wait_steps(100, 5.0)
        reply = _ok(clock, {"op": "pause"})
        assert reply["paused"] is True and clock.allowance() == 0
        stood = reply["physics_steps"]
        assert stood == loop.steps                              # parked: the chunk was done
        time.sleep(0.1)
        assert loop.steps == stood and _ok(clock, {"op": "status"})["t_us"] == stood * 1000
        assert _ok(clock, {"op": "pause"})["paused"] is True    # twice: still paused
        clock.set_mode(ClockKind.LOCKSTEP)
        refused = clock.handle({"op": "step", "n": 5})
        assert not refused["ok"] and refused["error"] == "the clock is paused; resume it first"
        assert clock.allow_steps(stood + 5) == stood + 5        # a world's clock may
        assert clock.handle({"op": "resume"})["paused"] is False
        assert clock.wait_steps(stood + 5, 5.0)
        _ok(clock, {"op": "resume"})                            # twice: harmless
        time.sleep(0.05)
        assert loop.steps == stood + 5                          # and no further: lockstep
        _ok(clock, {"op": "mode", "mode": "free-run"})
        assert clock.allowance() == UNLIMITED
        assert clock.wait_steps(stood + 200, 5.0)


def test_real_time_is_paced_at_the_speed_factor_and_the_achieved_factor_is_per_mode():
    # (speed factors a loaded machine keeps up with: the pacer can only slow the loop down,
    # never speed it up, so the upper bounds are tight and the lower ones are generous)
    clock = ClockControl(ClockKind.REAL_TIME, speed_factor=4.0, physics_dt_us=1000)
    with Loop(clock):
        time.sleep(0.5)
        status = _ok(clock, {"op": "status"})
        assert 0.45 <= status["run_wall_s"] <= 1.0
        assert 2.0 <= status["achieved_speed_factor"] <= 4.1, status
        assert status["speed_factor"] == 4.0 and status["mode"] == "real-time"
        reply = _ok(clock, {"op": "mode", "mode": "real-time", "speed_factor": 1.5})
        assert reply["speed_factor"] == 1.5 and reply["run_wall_s"] < 0.1   # counted anew
        time.sleep(0.4)
        status = _ok(clock, {"op": "status"})
        assert 0.75 <= status["achieved_speed_factor"] <= 1.55, status
        _ok(clock, {"op": "pause"})
        wall = _ok(clock, {"op": "status"})["run_wall_s"]
        time.sleep(0.2)
        paused = _ok(clock, {"op": "status"})
        assert paused["run_wall_s"] == wall                     # paused time is not run time
        _ok(clock, {"op": "resume"})
        time.sleep(0.2)
        assert _ok(clock, {"op": "status"})["run_wall_s"] > wall + 0.1


def test_mode_changes_and_their_refusals():
    clock = ClockControl(ClockKind.FREE_RUN, physics_dt_us=1000)
    assert clock.status()["achieved_speed_factor"] == 0.0       # nothing run yet
    with Loop(clock) as loop:
        clock.wait_steps(50, 5.0)
        _ok(clock, {"op": "mode", "mode": "lockstep"})
        time.sleep(0.05)
        held = loop.steps
        assert clock.allowance() == 0                           # lockstep from where it is
        time.sleep(0.05)
        assert loop.steps == held
        assert _ok(clock, {"op": "step", "n": 3})["physics_steps"] == held + 3
        with pytest.raises(ValueError, match="speed factor must be > 0"):
            clock.set_mode(ClockKind.REAL_TIME, 0.0)
        assert clock.status()["mode"] == "lockstep"             # refused: nothing changed
        with pytest.raises(ValueError, match="step count must be >= 0"):
            clock.step(-1)
        reply = clock.handle({"op": "step", "n": -1})
        assert not reply["ok"] and "n" in reply["error"]
        reply = clock.handle({"op": "step", "n": 10**6}, timeout_s=0.0)
        assert not reply["ok"] and "did not reach step" in reply["error"]


def test_refusals_name_the_request_and_run_time_adds_up_over_pauses():
    clock = ClockControl(ClockKind.REAL_TIME, speed_factor=2.0, physics_dt_us=1000)
    for call, name in ((lambda: clock.step(1), "step"), (lambda: clock.run_until(5), "run_until"),
                       (lambda: clock.allow_steps(5), "allow_steps")):
        with pytest.raises(ValueError) as err:
            call()
        assert str(err.value) == (f"{name} needs lockstep mode (sitl run --lockstep, or the "
                                  'request {"op": "mode", "mode": "lockstep"})')
    with pytest.raises(ValueError) as err:
        clock.step(-1)
    assert str(err.value) == "step count must be >= 0"
    with pytest.raises(ValueError) as err:
        clock.set_mode(ClockKind.REAL_TIME, -1.0)
    assert str(err.value) == "speed factor must be > 0"
    clock.set_mode(ClockKind.REAL_TIME, 0.5)                    # slower than real time: fine
    assert clock.status()["speed_factor"] == 0.5
    clock.set_mode(ClockKind.REAL_TIME, 2.0)
    with Loop(clock) as loop:
        time.sleep(0.3)
        clock.pause()
        first = clock.status()
        clock.resume()
        time.sleep(0.3)
        clock.pause()
        both = clock.status()
        # wall and sim time of both runs, not of the last one only
        assert both["run_wall_s"] >= first["run_wall_s"] + 0.25
        assert both["t_us"] == loop.steps * 1000
        assert 1.0 <= both["achieved_speed_factor"] <= 2.05, both
        clock.resume()
    assert clock.wait_steps(0, 0.0)                             # already there: no wait
    start = time.monotonic()
    assert not clock.wait_steps(10 ** 9, 0.3)
    assert 0.3 <= time.monotonic() - start < 2.0                # waited the whole timeout


# -------------------------------------------------- a clock before and between simulations
def test_a_new_clock_stands_at_zero_in_real_time_at_1x_with_1_ms_steps():
    clock = ClockControl(ClockKind.REAL_TIME)
    status = clock.status()
    assert (status["t_us"], status["physics_steps"]) == (0, 0)
    assert status["speed_factor"] == 1.0 and status["achieved_speed_factor"] == 0.0
    assert ClockControl(ClockKind.FREE_RUN, physics_steps=7).status()["physics_steps"] == 7
    lockstep = ClockControl(ClockKind.LOCKSTEP)
    lockstep.start(0, 0)
    assert lockstep.run_until(10_000_000) == 10_000             # 10 s of 1 ms steps


def test_no_sim_time_run_means_an_achieved_factor_of_zero_also_after_a_mode_change():
    clock = ClockControl(ClockKind.LOCKSTEP)
    clock.start(0, 0)
    assert clock.status()["achieved_speed_factor"] == 0.0       # running, but not one step
    clock.step(5)
    clock.advanced(5_000, 5)
    assert clock.status()["achieved_speed_factor"] > 0.0
    clock.set_mode(ClockKind.LOCKSTEP)
    assert clock.status()["achieved_speed_factor"] == 0.0       # counted anew: nothing yet


def test_lockstep_asked_again_starts_from_where_the_simulation_stands():
    clock = ClockControl(ClockKind.LOCKSTEP)
    clock.start(0, 0)
    assert clock.step(100) == 100 and clock.allowance() == 100
    clock.advanced(30_000, 30)
    reply = clock.handle({"op": "mode", "mode": "lockstep"})
    assert reply["ok"] and reply["physics_steps"] == 30
    assert clock.allowance() == 0                               # the 70 steps left are dropped


def test_sim_time_of_every_run_counts_in_the_achieved_factor_while_running():
    clock = ClockControl(ClockKind.LOCKSTEP, physics_dt_us=1000)
    with Loop(clock):
        _ok(clock, {"op": "step", "n": 10})
        _ok(clock, {"op": "pause"})
        _ok(clock, {"op": "resume"})
        _ok(clock, {"op": "step", "n": 10})
        status = clock.status()                                 # running: a segment is open
        sim_s = status["achieved_speed_factor"] * status["run_wall_s"]
        assert sim_s == pytest.approx(0.020, rel=1e-9)          # both runs, not the last one
        _ok(clock, {"op": "pause"})                             # both segments closed now
        status = clock.status()
        sim_s = status["achieved_speed_factor"] * status["run_wall_s"]
        assert sim_s == pytest.approx(0.020, rel=1e-9)


def test_the_simulation_thread_idles_a_little_even_when_nobody_wakes_it():
    # (while paused or out of lockstep steps the runtime keeps answering commands between
    # idles: an idle that waited to be woken would stall them)
    clock = ClockControl(ClockKind.LOCKSTEP)
    clock.start(0, 0)
    for _ in range(3):
        clock.idle()
    assert clock.allowance() == 0


def test_a_pause_with_no_simulation_to_park_returns_after_its_timeout_and_holds():
    clock = ClockControl(ClockKind.FREE_RUN)
    clock.start(0, 0)
    clock.pause()                                               # nobody idles: waits 1 s
    assert clock.status()["paused"] is True and clock.allowance() == 0


def test_a_pause_waits_for_the_chunk_in_flight_and_reports_its_end():
    clock = ClockControl(ClockKind.FREE_RUN)
    clock.start(0, 0)
    assert clock.allowance() == UNLIMITED                       # a chunk starts

    def finish_the_chunk() -> None:
        while not clock.status()["paused"]:                     # the pause has begun
            time.sleep(0.001)
        time.sleep(0.05)                                        # the chunk takes a while
        clock.advanced(10_000, 10)
        while clock.allowance() == 0:
            clock.idle()
            if clock.status()["paused"] is False:
                return

    sim = threading.Thread(target=finish_the_chunk, daemon=True)
    sim.start()
    reply = clock.handle({"op": "pause"})
    assert reply["paused"] is True and reply["t_us"] == 10_000   # the chunk's end
    clock.resume()
    sim.join(timeout=5.0)


# ------------------------------------------------------------------- the request parser
def _refused(obj) -> str:
    with pytest.raises(Refused) as err:
        parse_request(obj)
    return str(err.value)


def test_requests_parse_with_their_defaults_and_exact_values():
    assert parse_request({"op": "step"}) == ClockRequest("step", n=1)
    assert parse_request({"op": "step", "n": 0}) == ClockRequest("step", n=0)
    assert parse_request({"op": "run_until", "t_s": 1.0}) == ClockRequest("run_until",
                                                                          t_us=1_000_000)
    assert parse_request({"op": "run_until", "t_us": 0}) == ClockRequest("run_until", t_us=0)
    assert parse_request({"op": "mode", "mode": "free-run"}) == \
        ClockRequest("mode", mode=ClockKind.FREE_RUN)
    assert parse_request({"op": "status", "id": 3}) == ClockRequest("status")


def test_every_request_refusal_says_what_is_wrong_word_for_word():
    assert _refused([1]) == "a request must be a JSON object, got a list of 1"
    assert _refused({"op": "pause", "n": 1}) == "a request has no key 'n' (keys: op, id)"
    assert _refused({"op": "jump"}) == \
        "unknown op 'jump'; ops: status, pause, resume, step, run_until, mode"
    for both_or_none in ({"op": "run_until"}, {"op": "run_until", "t_s": 1.0, "t_us": 5}):
        assert _refused(both_or_none) == \
            "run_until needs t_s (number) or t_us (integer), one of them"
    assert _refused({"op": "run_until", "t_s": -1}) == \
        "t_s must be a finite number >= 0 and <= 9.0072e+09 s, got -1"
    assert _refused({"op": "mode", "mode": "warp"}) == \
        "mode must be one of free-run, real-time, lockstep; got 'warp'"
    assert _refused({"op": "mode", "mode": "x" * 17}) == \
        f"mode must be a string of at most 16 characters, got '{'x' * 17}'"
