"""Server threads that cannot die: a supervisor restarts one that ended without being asked
to, within RESTART_WITHIN_S, and says so (stderr, and through `say` a STATUSTEXT on every
vehicle's port).  State that must survive a restart (sockets, counters, pending replies)
lives in the server object, never in the thread, so nothing else is lost.

The test hook `kill(name)` raises KilledOnPurpose inside a running thread, wherever it is (as a
bug would); `sitl run` offers it on the clock control port when SITL_TEST_HOOKS=1.
"""

from __future__ import annotations

import ctypes
import os
import sys
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field

RESTART_WITHIN_S = 1.0       # promised: a dead thread runs again within this
WATCH_PERIOD_S = 0.1         # the watchdog's backstop check (a dying thread wakes it at once)
CRASH_LOOP_GAP_S = 0.5       # a thread that dies again this soon is restarted after this gap
TEST_HOOKS_ENV = "SITL_TEST_HOOKS"


def test_hooks_enabled() -> bool:
    """Are the break-it-on-purpose hooks on (SITL_TEST_HOOKS=1 in the environment)?"""
    return os.environ.get(TEST_HOOKS_ENV) == "1"


class KilledOnPurpose(BaseException):
    """Raised inside a supervised thread by `Supervisor.kill` (a test hook); a BaseException,
    like SystemExit, so that no `except Exception` on the way can keep the thread alive."""


def _stderr(text: str) -> None:
    print(f"sitl: {text}", file=sys.stderr, flush=True)


@dataclass
class _Job:
    name: str
    body: Callable[[], None]
    stop: threading.Event
    thread: threading.Thread | None = None
    restarts: int = 0
    started_s: float = 0.0
    error: str = ""
    traced: bool = False
    restart_times_s: list[float] = field(default_factory=list)


class Supervisor:
    """Runs `body()` of each spawned job on its own daemon thread, and again on a fresh thread
    when it ends (returns or raises) while its `stop` event is not set."""

    def __init__(self, say: Callable[[str], None] | None = None) -> None:
        self._say = say
        self._jobs: dict[str, _Job] = {}
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._closed = threading.Event()
        self._watchdog: threading.Thread | None = None

    def spawn(self, name: str, body: Callable[[], None], stop: threading.Event) -> None:
        """Start body on thread `sitl-<name>`; it is restarted until stop is set."""
        job = _Job(name, body, stop)
        with self._lock:
            self._jobs[name] = job
            self._start(job)
            if self._watchdog is None:
                self._watchdog = threading.Thread(target=self._watch, name="sitl-supervisor",
                                                  daemon=True)
                self._watchdog.start()

    def _start(self, job: _Job) -> None:
        job.started_s = time.monotonic()
        job.thread = threading.Thread(target=self._run, args=(job,), name=f"sitl-{job.name}",
                                      daemon=True)
        job.thread.start()

    def _run(self, job: _Job) -> None:
        try:
            job.body()
            job.error = "it returned"
        except BaseException as exc:  # noqa: BLE001 - whatever ended it, it runs again
            job.error = (f"{type(exc).__name__}: {exc}" if str(exc) else
                         type(exc).__name__)[:120]
            if not job.traced and not isinstance(exc, KilledOnPurpose):
                job.traced = True   # the first time in full; the restarts say how often since
                _stderr(f"thread {job.name} died:")
                traceback.print_exception(exc, file=sys.stderr)
        finally:
            self._wake.set()

    def _watch(self) -> None:
        while not self._closed.is_set():
            self._wake.wait(WATCH_PERIOD_S)
            self._wake.clear()
            with self._lock:
                jobs = list(self._jobs.values())
            for job in jobs:
                if job.thread is not None and not job.thread.is_alive() and \
                        not job.stop.is_set() and not self._closed.is_set():
                    self._restart(job)

    def _restart(self, job: _Job) -> None:
        now = time.monotonic()
        if job.restart_times_s and now - job.restart_times_s[-1] < CRASH_LOOP_GAP_S:
            self._closed.wait(CRASH_LOOP_GAP_S - (now - job.restart_times_s[-1]))
            if self._closed.is_set() or job.stop.is_set():
                return
        with self._lock:
            job.restarts += 1
            job.restart_times_s = [*job.restart_times_s[-9:], time.monotonic()]
            self._start(job)
        text = f"Thread {job.name} restarted ({job.error})"
        _stderr(f"{text}; restart {job.restarts}")
        if self._say is not None:
            self._say(text)   # (a STATUSTEXT carries its first 50 characters)

    # --------------------------------------------------------------------------- reads
    def restarts(self, name: str) -> int:
        return self._jobs[name].restarts

    def names(self) -> list[str]:
        return list(self._jobs)

    def alive(self, name: str) -> bool:
        thread = self._jobs[name].thread
        return thread is not None and thread.is_alive()

    # ------------------------------------------------------------------------ test hook
    def kill(self, name: str) -> bool:
        """Raise KilledOnPurpose inside job `name`'s thread (at its next Python instruction,
        e.g. when a blocking select or recv returns); False if there is no such thread."""
        job = self._jobs.get(name)
        thread = job.thread if job is not None else None
        if thread is None or thread.ident is None or not thread.is_alive():
            return False
        if thread is threading.current_thread():
            raise KilledOnPurpose(f"{name} killed on purpose")
        done = ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(thread.ident),
                                                          ctypes.py_object(KilledOnPurpose))
        return done == 1

    def close(self) -> None:
        """Restart nothing from now on (the jobs' owners stop their threads)."""
        self._closed.set()
        self._wake.set()
