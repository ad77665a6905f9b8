"""Mutation testing of the pure-logic modules with mutmut: do the fast tests notice a bug?

    make mutants                                   # every module, one after the other
    .venv/bin/python tests/benchmarks/mutants.py mixer geofence    # some of them

Each module is mutated on its own, in a scratch copy of the project under .mutants/<module>/
(the working tree is never touched), and only its fast tests run (MODULES below: no live
vehicle, so a mutant takes a fraction of a second).  mutmut runs with one worker process
(--max-children 1): the machine is shared.

numba: the mutants of a module with numba kernels run with NUMBA_DISABLE_JIT=1, where @njit is
the identity, so the kernels run as the plain Python they are written in.  mutmut leaves
decorated functions alone, so the copy of such a module has its @njit lines taken out; with
the JIT off that copy is the same program.  A module without kernels keeps the JIT: the
kernels its tests call (the physics of a flight) are not mutated, and run compiled.

The table: mutants, killed, survived ("no tests" counted as survived: nothing ran them),
timeout (counted as detected), kill rate = (killed + timeout) / mutants.  Every surviving
mutant is listed with its diff, marked with the reason when EQUIVALENT says it cannot be
killed (docs/testing.md, "Mutation testing").  Exit status 1 when a module is below 80 % or a
survivor is not explained.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCRATCH = ROOT / ".mutants"
MUTMUT = Path(sys.executable).with_name("mutmut")
BAR = 0.80
NJIT_LINE = re.compile(r"^\s*@njit\b.*\n", re.MULTILINE)


@dataclass(frozen=True)
class Module:
    """One module (or a pair that is one piece of logic) and the fast tests that cover it."""

    sources: tuple[str, ...]
    tests: tuple[str, ...]


MODULES: dict[str, Module] = {
    "mixer": Module(("sitl/autopilot/mixer.py",),
                    ("tests/test_control_mixer.py", "tests/test_layouts.py")),
    "layout": Module(("sitl/physics/layout.py",), ("tests/test_layouts.py",)),
    "mission protocol": Module(("sitl/links/mavlink/services/missions.py",),
                               ("tests/test_mission_protocol.py",)),
    "mission executor": Module(("sitl/autopilot/mission_executor.py", "sitl/autopilot/mission.py"),
                               ("tests/test_mission_logic.py", "tests/test_mission_ticks.py")),
    "parameters": Module(("sitl/autopilot/parameters.py",),
                         ("tests/test_parameters.py", "tests/test_failsafe_decisions.py")),
    "input guard": Module(("sitl/engine/limits.py", "sitl/config/untrusted.py"),
                          ("tests/test_channel_parsing.py", "tests/test_limits.py",
                           "tests/test_untrusted.py")),
    "geofence": Module(("sitl/autopilot/geofence.py",),
                       ("tests/test_geofence.py", "tests/test_failsafes.py::"
                        "test_fence_geometry_inclusion_exclusion_and_bad_items")),
    "failsafe decisions": Module(("sitl/autopilot/failsafe_decision.py",
                                  "sitl/autopilot/failsafe_checks.py"),
                                 ("tests/test_failsafe_decisions.py",
                                  "tests/test_failsafe_checks.py")),
    "clock control": Module(("sitl/engine/clock_control.py",),
                            ("tests/test_clock_control.py", "tests/test_channel_parsing.py")),
}

# mutants that no test can kill, by mutmut's name, with the reason (docs/testing.md lists them)
EQUIVALENT: dict[str, str] = {
    "sitl.autopilot.mixer.x__thrust_shift__mutmut_3":
        "-1e300 written -1e+300: the same number",
    "sitl.autopilot.mixer.x__thrust_shift__mutmut_5":
        "1e300 written 1e+300: the same number",
    "sitl.autopilot.mixer.x__thrust_shift__mutmut_7":
        "b0 > 1e-12 or >= 1e-12: b0 is never 1e-12 (22624 (rad/s)^2/N here)",
    "sitl.autopilot.mixer.x__thrust_shift__mutmut_8":
        "b0 > 1 + 1e-12: every rotor's b0 is far above 1 (rad/s)^2/N",
    "sitl.autopilot.mixer.x__thrust_shift__mutmut_23":
        "the branch of a rotor that gives no thrust: no layout has one",
    "sitl.autopilot.mixer.x__thrust_shift__mutmut_24":
        "the branch of a rotor that gives no thrust: no layout has one",
    "sitl.autopilot.mixer.x__thrust_shift__mutmut_25":
        "the branch of a rotor that gives no thrust: no layout has one",
    "sitl.autopilot.mixer.x__thrust_shift__mutmut_26":
        "the branch of a rotor that gives no thrust: no layout has one",
    "sitl.autopilot.mixer.x__thrust_shift__mutmut_27":
        "the branch of a rotor that gives no thrust: no layout has one",
    "sitl.autopilot.mixer.x__yaw_fraction__mutmut_7":
        "sy > 1 instead of > 0: differs for a yaw below 1.4e-6 N m, by < 1 (rad/s)^2",
    "sitl.autopilot.mixer.x__yaw_fraction__mutmut_39":
        "no yaw asked: differs only for a rotor exactly on idle, same speeds",
    "sitl.autopilot.mixer.x__yaw_fraction__mutmut_40":
        "no yaw asked: differs only for a rotor exactly on max, same speeds",
    "sitl.autopilot.mixer.x__yaw_fraction__mutmut_42":
        "-2 for -1: callers only test < 0 or take max(0, .)",
    "sitl.autopilot.mixer.x__yaw_fraction__mutmut_45":
        "a_lo < a_hi for <=: differs only when they are exactly equal",
    "sitl.autopilot.mixer.x__yaw_fraction__mutmut_47":
        "-2 for -1: callers only test < 0 or take max(0, .)",
    "sitl.autopilot.mixer.x_mix__mutmut_45":
        "alpha <= 0: alpha exactly 0 leads back to the same speeds (sat_rp aside)",
    "sitl.autopilot.mixer.x_mix__mutmut_60":
        "lam's first value is never read (a dead store)",
    "sitl.autopilot.mixer.x_mix__mutmut_61":
        "lam's first value is never read (a dead store)",
    "sitl.autopilot.mixer.x_mix__mutmut_62":
        "k_lo >= k_hi: differs only for exactly one feasible thrust",
    "sitl.autopilot.mixer.x_mix__mutmut_65":
        "bisection on [0, 2]: the root is below 1, found to 2^-29 instead of 2^-30",
    "sitl.autopilot.mixer.x_mix__mutmut_67":
        "31 bisection steps instead of 30: the same root, a bit finer",
    "sitl.autopilot.mixer.x_mix__mutmut_74":
        "s - mid rp: a permutation of s + mid rp on symmetric quads, same fit",
    "sitl.autopilot.mixer.x_mix__mutmut_87":
        "k_lo < k_hi: differs only for exactly one feasible thrust",
    "sitl.autopilot.mixer.x_mix__mutmut_106":
        "the fallback after bisection: the bisection's end is feasible",
    "sitl.autopilot.mixer.x_mix__mutmut_107":
        "the fallback after bisection: unreachable",
    "sitl.autopilot.mixer.x_mix__mutmut_108":
        "the fallback after bisection: unreachable",
    "sitl.autopilot.geofence.xǁPolygonǁcontains__mutmut_14":
        "<= on the crossing: only a point exactly on an edge changes (either way, as documented)",
    "sitl.autopilot.geofence.xǁFenceǁcontains__mutmut_1":
        "None for False: both falsy, the result is always a bool",
    "sitl.autopilot.geofence.x_build_fence__mutmut_21":
        "a group of 2 for a count below 1: refused all the same (count >= 3)",
    "sitl.autopilot.geofence.x_build_fence__mutmut_34":
        "vertices converted even when refused: unused, and _ne never raises",
    "sitl.autopilot.failsafe_checks.xǁCrashCheckǁ__init____mutmut_1":
        "None for False: the value is only ever read as a truth value",
    "sitl.autopilot.failsafe_checks.xǁCrashCheckǁ__init____mutmut_5":
        "the first fast sample replaces it unread (the window starts at -inf)",
    "sitl.autopilot.failsafe_checks.xǁCrashCheckǁ__init____mutmut_6":
        "the first fast sample replaces it unread (the window starts at -inf)",
    "sitl.autopilot.failsafe_checks.xǁCrashCheckǁ__init____mutmut_9":
        "None for False: the value is only ever read as a truth value",
    "sitl.autopilot.failsafe_checks.xǁCrashCheckǁattitude__mutmut_11":
        "None for False: the value is only ever read as a truth value",
    "sitl.autopilot.failsafe_checks.xǁGcsLinkCheckǁ__init____mutmut_1":
        "decide() runs only after a heartbeat, which sets it",
    "sitl.autopilot.failsafe_checks.xǁGcsLinkCheckǁ__init____mutmut_2":
        "decide() runs only after a heartbeat, which sets it",
    "sitl.autopilot.failsafe_checks.xǁGcsLinkCheckǁ__init____mutmut_5":
        "None for False: the value is only ever read as a truth value",
    "sitl.autopilot.failsafe_checks.xǁGcsLinkCheckǁdecide__mutmut_22":
        "None for False: the value is only ever read as a truth value",
    "sitl.autopilot.failsafe_checks.xǁBatteryCheckǁdecide__mutmut_16":
        ">= inside 'level != self.level': the same as >",
    "sitl.autopilot.failsafe_checks.xǁPositionCheckǁ__init____mutmut_3":
        "None for False: the value is only ever read as a truth value",
    "sitl.autopilot.failsafe_checks.xǁPositionCheckǁdecide__mutmut_8":
        "None for False: the value is only ever read as a truth value",
    "sitl.autopilot.failsafe_checks.xǁPositionCheckǁdecide__mutmut_24":
        "None for False: the value is only ever read as a truth value",
    "sitl.autopilot.failsafe_checks.xǁGeofenceCheckǁ__init____mutmut_1":
        "None for an empty Fence: only read as a truth value",
    "sitl.autopilot.failsafe_checks.xǁGeofenceCheckǁ__init____mutmut_2":
        "None for False: the value is only ever read as a truth value",
    "sitl.autopilot.failsafe_checks.xǁGeofenceCheckǁ__init____mutmut_4":
        "never read: a breach sets it to None first",
    "sitl.autopilot.failsafe_checks.xǁGeofenceCheckǁset_fence__mutmut_2":
        "None for False: the value is only ever read as a truth value",
    "sitl.autopilot.failsafe_checks.xǁGeofenceCheckǁdecide__mutmut_45":
        "None for False: the value is only ever read as a truth value",
    "sitl.engine.limits.x__limit_tilt__mutmut_7":
        "t <= 1e-9 for <: differs only at exactly 1e-9",
    "sitl.engine.limits.x__limit_tilt__mutmut_24":
        "w / tw: sw keeps its sign (only the sign is read)",
    "sitl.engine.limits.x__limit_tilt__mutmut_46":
        "- sz * sz: the swing's z is 0",
    "sitl.engine.limits.x__limit_tilt__mutmut_52":
        "< for <= at the limit: the rebuilt attitude is the same",
    "sitl.engine.limits.x__limit_tilt__mutmut_54":
        "/ (+-1) for * (+-1): the same",
    "sitl.engine.limits.x__limit_tilt__mutmut_58":
        "2 for 1: the axis is normalised next",
    "sitl.engine.limits.x__limit_tilt__mutmut_62":
        "-2 for -1: the axis is normalised next",
    "sitl.engine.limits.x__limit_tilt__mutmut_77":
        "a term of the twist's x or y (both 0) or of the swing's z (0): multiplied by zero",
    "sitl.engine.limits.x__limit_tilt__mutmut_78":
        "a term of the twist's x or y (both 0) or of the swing's z (0): multiplied by zero",
    "sitl.engine.limits.x__limit_tilt__mutmut_79":
        "a term of the twist's x or y (both 0) or of the swing's z (0): multiplied by zero",
    "sitl.engine.limits.x__limit_tilt__mutmut_84":
        "a term of the twist's x or y (both 0) or of the swing's z (0): multiplied by zero",
    "sitl.engine.limits.x__limit_tilt__mutmut_91":
        "a term of the twist's x or y (both 0) or of the swing's z (0): multiplied by zero",
    "sitl.engine.limits.x__limit_tilt__mutmut_98":
        "a term of the twist's x or y (both 0) or of the swing's z (0): multiplied by zero",
    "sitl.engine.limits.x__limit_tilt__mutmut_99":
        "a term of the twist's x or y (both 0) or of the swing's z (0): multiplied by zero",
    "sitl.engine.limits.x__limit_tilt__mutmut_100":
        "a term of the twist's x or y (both 0) or of the swing's z (0): multiplied by zero",
    "sitl.engine.limits.x__limit_tilt__mutmut_104":
        "a term of the twist's x or y (both 0) or of the swing's z (0): multiplied by zero",
    "sitl.config.untrusted.x__depth__mutmut_12":
        "strings cut to 'XXXX' for '': the next pass drops every character but a bracket",
    "sitl.config.untrusted.x__depth__mutmut_19":
        "'XX[{XX' for '[{': only brackets are left to test, the X's never match one",
    "sitl.config.untrusted.x_decode__mutmut_9":
        "'UTF-8' for 'utf-8': the same codec (codec names ignore case)",
    "sitl.config.untrusted.x_decode__mutmut_17":
        ">= on the bracket count: the depth is never above the count, the scan decides alike",
    "sitl.engine.clock_control.xǁClockControlǁ__init____mutmut_9":
        "Pacer(None, .): the pacer only tests for FREE_RUN, and paces only in real time",
    "sitl.engine.clock_control.xǁClockControlǁ__init____mutmut_15":
        "_parked's first value: pause() sets it to False before it waits (its only reader)",
    "sitl.engine.clock_control.xǁClockControlǁ__init____mutmut_16":
        "_parked's first value: pause() sets it to False before it waits (its only reader)",
    "sitl.engine.clock_control.xǁClockControlǁ__init____mutmut_25":
        "_seg_sim_us is read only in an open segment, and opening one sets it",
    "sitl.engine.clock_control.xǁClockControlǁallowance__mutmut_2":
        "_parked: pause() sets it False, idle() True, before either waits; this store can "
        "only move a pause's return to the next idle (10 ms), at the same sim time",
    "sitl.engine.clock_control.xǁClockControlǁallowance__mutmut_3":
        "_parked: pause() sets it False, idle() True, before either waits; this store can "
        "only move a pause's return to the next idle (10 ms), at the same sim time",
    "sitl.engine.clock_control.xǁClockControlǁallowance__mutmut_4":
        "_parked: pause() sets it False, idle() True, before either waits; this store can "
        "only move a pause's return to the next idle (10 ms), at the same sim time",
    "sitl.engine.clock_control.xǁClockControlǁallowance__mutmut_5":
        "_parked: pause() sets it False, idle() True, before either waits; this store can "
        "only move a pause's return to the next idle (10 ms), at the same sim time",
    "sitl.engine.clock_control.xǁClockControlǁpause__mutmut_4":
        "None for False: the value is only ever read as a truth value",
    "sitl.engine.clock_control.xǁClockControlǁset_mode__mutmut_17":
        "Pacer(None, .): the pacer only tests for FREE_RUN, and paces only in real time",
    "sitl.engine.clock_control.xǁClockControlǁallow_steps__mutmut_3":
        "None for False: the value is only ever read as a truth value",
    "sitl.engine.clock_control.xǁClockControlǁwait_steps__mutmut_6":
        "left < 0 for <= 0: at exactly 0, wait(0) returns at once and the loop tests again "
        "with a later clock: the same False",
    "sitl.engine.clock_control.xǁClockControlǁhandle__mutmut_1":
        "a default timeout of 61 s for 60 s: only a request that takes a minute of wall "
        "time tells them apart",
    "sitl.links.mavlink.services.missions.x_item_from_msg__mutmut_35":
        "mission_type's default: every MISSION_ITEM(_INT) of the v2 dialect has the field",
    "sitl.links.mavlink.services.missions.x_item_from_msg__mutmut_38":
        "mission_type's default: every MISSION_ITEM(_INT) of the v2 dialect has the field",
    "sitl.links.mavlink.services.missions.x_item_from_msg__mutmut_41":
        "mission_type's default: every MISSION_ITEM(_INT) of the v2 dialect has the field",
    "sitl.links.mavlink.services.missions.x__deg_e7__mutmut_12":
        "< INT32_MAX for <=: at exactly INT32_MAX the fallback is INT32_MAX, the same number",
    "sitl.links.mavlink.services.missions.xǁMissionServiceǁhandle__mutmut_12":
        "mission_type's default 1: of the MISSION_* messages handled only MISSION_SET_CURRENT "
        "has no such field, and its branch does not read the type (1 passes the check as 0)",
    "sitl.links.mavlink.services.missions.xǁMissionServiceǁ__init____mutmut_5":
        "'' for None: done is only compared (==) with a tuple, unequal either way",
    "sitl.links.mavlink.services.missions.xǁMissionServiceǁ_count__mutmut_1":
        "'' for None: done is only compared (==) with a tuple, unequal either way",
    "sitl.links.mavlink.services.missions.xǁMissionServiceǁ_count__mutmut_33":
        "last_request's first value: _begin's first request sets it at once",
    "sitl.links.mavlink.services.missions.xǁMissionServiceǁ_end__mutmut_3":
        "None for False: the value is only ever read as a truth value",
    "sitl.links.mavlink.services.missions.xǁMissionServiceǁon_tick__mutmut_5":
        ">= for > on a wall-time interval: differs only at exactly 5 s of time.monotonic()",
    "sitl.links.mavlink.services.missions.xǁMissionServiceǁon_tick__mutmut_13":
        ">= for > on a wall-time interval: differs only at exactly 250 ms of time.monotonic()",
    "sitl.links.mavlink.services.missions.xǁMissionServiceǁon_events__mutmut_8":
        "None for the link context: mission_current() does not read it",
    "sitl.autopilot.mission_executor.xǁMissionExecutorǁ__init____mutmut_10":
        "_item_arrived_at_s's first value: the start of every item (tick) sets it to None "
        "before _run_position_item reads it",
    "sitl.autopilot.mission_executor.xǁMissionExecutorǁ__init____mutmut_11":
        "'' for None: _unlim_reached is only compared (!=) with an int seq, unequal either way",
    "sitl.autopilot.mission_executor.xǁMissionExecutorǁ__init____mutmut_12":
        "None for False: the value is only ever read as a truth value (flying_from_ground's "
        "'or' returns its bool operand)",
    "sitl.autopilot.mission_executor.xǁMissionExecutorǁ__init____mutmut_15":
        "_land_phase's first value: landing() reads it only for a started NAV_LAND item, whose "
        "start (_start_landing_item, the same tick) sets it",
    "sitl.autopilot.mission_executor.xǁMissionExecutorǁ__init____mutmut_16":
        "_land_phase's first value: landing() reads it only for a started NAV_LAND item, whose "
        "start (_start_landing_item, the same tick) sets it",
    "sitl.autopilot.mission_executor.xǁMissionExecutorǁ_advance__mutmut_7":
        "'' for None: _unlim_reached is only compared (!=) with an int seq, unequal either way",
    "sitl.autopilot.mission_executor.xǁMissionExecutorǁ_run_instant_item__mutmut_31":
        "a DO_JUMP count below 0 (for ever) decremented stays below 0, so never 0: it jumps "
        "for ever alike",
    "sitl.autopilot.mission_executor.xǁMissionExecutorǁ_run_instant_item__mutmut_34":
        "left >= 0 for > 0: left is never 0 there (left != 0 just before)",
    "sitl.autopilot.mission_executor.xǁMissionExecutorǁ_run_instant_item__mutmut_40":
        "'' for None: _unlim_reached is only compared (!=) with an int seq, unequal either way",
    "sitl.autopilot.mission_executor.xǁMissionExecutorǁ_run_item__mutmut_14":
        "True for False on an item that takes time: the loop runs the same started item again "
        "(start False), which changes nothing, up to MAX_INSTANT_ITEMS times",
    "sitl.autopilot.mission_executor.xǁMissionExecutorǁ_run_position_item__mutmut_35":
        "'or' in an assert that narrows types: neither is None there (the item's start set the "
        "line, the autopilot sets est before any tick); with either None both versions raise",
    "sitl.autopilot.mission_executor.xǁMissionExecutorǁ_run_position_item__mutmut_71":
        "True for False on an item that takes time: the loop runs the same started item again "
        "(start False), which changes nothing, up to MAX_INSTANT_ITEMS times",
    "sitl.autopilot.mission_executor.xǁMissionExecutorǁ_run_position_item__mutmut_81":
        "param1 >= 0 for > 0: a hold of 0 is a wait of 0.0 either way",
    "sitl.autopilot.mission_executor.xǁMissionExecutorǁ_run_position_item__mutmut_89":
        "True for False on an item that takes time: the loop runs the same started item again "
        "(start False), which changes nothing, up to MAX_INSTANT_ITEMS times",
    "sitl.autopilot.mission_executor.xǁMissionExecutorǁ_run_position_item__mutmut_92":
        "True for False on an item that takes time: the loop runs the same started item again "
        "(start False), which changes nothing, up to MAX_INSTANT_ITEMS times",
    "sitl.autopilot.mission_executor.xǁMissionExecutorǁcurrent_item__mutmut_9":
        "seq <= len(items): _item_started is set only to a seq below len(items), and every "
        "change of seq or of the items clears it",
    "sitl.autopilot.mission_executor.xǁMissionExecutorǁset_current__mutmut_8":
        "'' for None: _unlim_reached is only compared (!=) with an int seq, unequal either way",
    "sitl.autopilot.mission_executor.xǁMissionExecutorǁset_items__mutmut_12":
        "'' for None: _unlim_reached is only compared (!=) with an int seq, unequal either way",
    "sitl.autopilot.mission_executor.xǁMissionExecutorǁstart__mutmut_6":
        "'' for None: _unlim_reached is only compared (!=) with an int seq, unequal either way",
    "sitl.autopilot.mission_executor.xǁMissionExecutorǁstart__mutmut_17":
        "None for np.zeros(3): LineTrajectory takes no velocity as zero",
    "sitl.autopilot.mission_executor.xǁMissionExecutorǁtick__mutmut_13":
        "None for False: the value is only ever read as a truth value (flying_from_ground's "
        "'or' returns its bool operand)",
    "sitl.autopilot.mission.x_validate_item__mutmut_16":
        "the range checks skipped for other items: only at x = y = 0, which passes them",
    "sitl.autopilot.mission.x_validate_item__mutmut_17":
        "the range checks skipped for other items: only at x = y = 0, which passes them",
}


def _config(module: Module) -> str:
    """The [tool.mutmut] table of one module's run."""
    def toml_list(items: tuple[str, ...] | list[str]) -> str:
        return "[" + ", ".join(f'"{x}"' for x in items) + "]"

    args = ["-p", "no:cacheprovider", "-n", "0", "-q", "--hypothesis-seed=0"]
    return ("\n[tool.mutmut]\n"
            'source_paths = ["sitl"]\n'
            f"only_mutate = {toml_list(module.sources)}\n"
            'also_copy = ["configs", "examples", "gcs_scripts"]\n'
            f"pytest_add_cli_args = {toml_list(args)}\n"
            f"pytest_add_cli_args_test_selection = {toml_list(module.tests)}\n"
            "use_git_change_detection = false\n")


def has_kernels(module: Module) -> bool:
    """Does a source of the module have numba kernels (@njit)?  Only then do its tests run
    with the JIT off; otherwise the kernels it calls stay compiled (the flights of the mission
    tests run six times faster so)."""
    return any(NJIT_LINE.search((ROOT / src).read_text()) for src in module.sources)


def prepare(name: str, module: Module) -> Path:
    """A fresh scratch copy of the project for one module's run."""
    work = SCRATCH / name.replace(" ", "_")
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", ".hypothesis", ".pytest_cache")
    for part in ("sitl", "tests", "configs", "examples", "gcs_scripts"):
        shutil.copytree(ROOT / part, work / part, ignore=ignore)
    (work / "pyproject.toml").write_text((ROOT / "pyproject.toml").read_text() + _config(module))
    for src in module.sources:
        path = work / src
        path.write_text(NJIT_LINE.sub("", path.read_text()))
    return work


@dataclass
class Result:
    name: str
    status: dict[str, str]          # mutant -> mutmut's status
    seconds: float
    log: Path

    def count(self, *states: str) -> int:
        return sum(1 for s in self.status.values() if s in states)

    @property
    def survivors(self) -> list[str]:
        return sorted(m for m, s in self.status.items() if s in ("survived", "no tests"))

    @property
    def rate(self) -> float:
        n = len(self.status)
        return (self.count("killed", "timeout", "segfault", "caught by type check") / n
                if n else 0.0)


def run(name: str, module: Module) -> Result:
    """mutmut over one module, one worker; its results as mutmut reports them."""
    work = prepare(name, module)
    env = dict(os.environ, MAVLINK20="1", PYTHONHASHSEED="0")
    if has_kernels(module):
        env["NUMBA_DISABLE_JIT"] = "1"
    log = work / "mutmut.log"
    t0 = time.monotonic()
    with log.open("w") as out:
        subprocess.run([str(MUTMUT), "run", "--max-children", "1"], cwd=work, env=env,
                       stdout=out, stderr=subprocess.STDOUT, check=False)
    seconds = time.monotonic() - t0
    if "Failed to run clean test" in log.read_text(errors="replace"):
        print(f"    the tests fail without any mutant: see {log}", flush=True)
    listing = subprocess.run([str(MUTMUT), "results", "--all", "true"], cwd=work, env=env,
                             capture_output=True, text=True, check=False).stdout
    status = {}
    for line in listing.splitlines():
        key, sep, state = line.strip().rpartition(": ")
        if sep:
            status[key] = state
    return Result(name, status, seconds, log)


def diff_of(work: Path, mutant: str) -> str:
    """The changed lines of a mutant (mutmut show), '-'/'+' lines only."""
    text = subprocess.run([str(MUTMUT), "show", mutant], cwd=work, capture_output=True,
                          text=True, check=False).stdout
    lines = [ln for ln in text.splitlines()
             if ln[:1] in "+-" and not ln.startswith(("+++", "---"))]
    return "\n".join("        " + ln.strip() for ln in lines)


def report(results: list[Result]) -> bool:
    """Print the table and the survivors; True when every module meets the bar and every
    survivor is explained."""
    print()
    print("| module | mutants | killed | survived | timeout | kill rate | seconds |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    ok = True
    for r in results:
        n = len(r.status)
        print(f"| {r.name} | {n} | {r.count('killed', 'caught by type check')} | "
              f"{r.count('survived', 'no tests')} | {r.count('timeout', 'segfault')} | "
              f"{100 * r.rate:.1f} % | {r.seconds:.0f} |")
        ok &= n > 0 and r.rate >= BAR
    for r in results:
        if not r.survivors:
            continue
        print(f"\nsurvivors of {r.name}:")
        work = r.log.parent
        for m in r.survivors:
            why = EQUIVALENT.get(m)
            ok &= why is not None
            tag = f"equivalent: {why}" if why else "NOT EXPLAINED"
            print(f"    {m} ({r.status[m]}; {tag})")
            print(diff_of(work, m))
    return ok


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("modules", nargs="*", help=f"some of: {', '.join(MODULES)}")
    names = parser.parse_args(argv).modules or list(MODULES)
    unknown = [n for n in names if n not in MODULES]
    if unknown:
        parser.error(f"unknown module(s) {unknown}; choose from {list(MODULES)}")
    t0 = time.monotonic()
    results = []
    for name in names:
        print(f"mutants: {name} ...", flush=True)
        results.append(run(name, MODULES[name]))
        r = results[-1]
        print(f"    {len(r.status)} mutants, {100 * r.rate:.1f} % killed, {r.seconds:.0f} s "
              f"(log {r.log.relative_to(ROOT)})", flush=True)
    ok = report(results)
    print(f"\ntotal {time.monotonic() - t0:.0f} s")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
