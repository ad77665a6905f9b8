"""ClockControl's lockstep targets are absolute: requests from other threads never overshoot."""

from __future__ import annotations

import pytest

from sitl.engine.clock import ClockKind
from sitl.engine.clock_control import ClockControl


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
