"""Real-time runs: a pacer holding macro steps to the wall clock, lateness statistics, Ctrl-C.

A run is real time when the scenario says ``realtime: true`` (``teleop run
--realtime``) or any component has ``realtime = True`` (a hardware adapter).
``live_setup`` then gives the master a ``RealtimePacer`` and adds the task
display feed and the Ctrl-C stop to the observers. The pacer and the
observers sit between macro steps, never inside one.

Pacing: step ``k`` may begin at ``t0 + k * step`` (CLOCK_MONOTONIC, integer
nanoseconds). The pacer sleeps until ``spin`` before that deadline and spins
on ``time.perf_counter_ns`` for the rest: a sleep alone wakes 10-60 us late
(more under load), a spin alone would take a whole core from the device
emulators on a 2-core machine. The timer slack of the thread is set to 1 ns
(Linux ``prctl``) so that the sleep ends close to when it was asked. A step
that starts late is not skipped: the following steps run back to back until
the loop has caught up, so simulation time and wall time stay locked.

Lateness of step ``k`` is the time it began minus its deadline. The summary
gets ``lateness_p50_ms``, ``lateness_p99_ms``, ``lateness_max_ms`` and
``late_steps`` (steps late by more than one step).
"""
from __future__ import annotations

import ctypes
import signal
import sys
import threading
import time
from array import array
from typing import TYPE_CHECKING, Any, Sequence

if TYPE_CHECKING:
    from .component import Component
    from .master import Master, Observer, Pacer
    from .structure import SystemStructure

DEFAULT_SPIN_US = 150.0
"""Spin this long before each deadline; above the sleep's wake-up latency on an idle machine."""

MASTER_PRIORITY = 20
DEVICE_PRIORITY = 30
"""SCHED_FIFO priorities: the device emulators (the world's clock) above the master."""

INTERRUPTED = "interrupted"
"""Outcome of a run ended by Ctrl-C."""

_PR_SET_TIMERSLACK = 29


def set_timer_slack(ns: int = 1) -> bool:
    """Make sleeps of this thread end within ``ns`` of their time (Linux); False where it cannot."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        return ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_TIMERSLACK, ns, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def raise_priority(fifo_priority: int) -> str:
    """Give the calling thread real-time scheduling (SCHED_FIFO at ``fifo_priority``) where it is allowed,
    else a lower nice value; returns what it got. 0 (or $TELEOP_RT_PRIORITY=0) leaves it as it is.

    On a shared 2-core machine a loop at normal priority is preempted for milliseconds by any busy
    process; at SCHED_FIFO it is not. The loop sleeps most of each millisecond, and Linux keeps 5 % of
    every core for normal tasks (sched_rt_runtime_us), so nothing else is starved."""
    import os

    fifo_priority = int(os.environ.get("TELEOP_RT_PRIORITY", fifo_priority))
    if fifo_priority <= 0:
        return "default"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(fifo_priority))
        return f"SCHED_FIFO {fifo_priority}"
    except (OSError, AttributeError):
        pass
    try:
        os.nice(-5)
        return "nice -5"
    except OSError:
        return "default"


def normal_priority() -> None:
    """Back to SCHED_OTHER after a real-time loop (no-op where it was never raised)."""
    import os

    try:
        if os.sched_getscheduler(0) != os.SCHED_OTHER:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (OSError, AttributeError):
        pass


def lateness_summary(lateness_ns: Sequence[int], step_ns: int) -> dict[str, Any]:
    """The lateness figures of a run: percentiles and maximum in ms, steps late by more than one step."""
    n = len(lateness_ns)
    if n == 0:
        return {"lateness_p50_ms": None, "lateness_p99_ms": None, "lateness_max_ms": None, "late_steps": 0,
                "late_fraction": None}
    ordered = sorted(lateness_ns)

    def rank(q: float) -> float:   # nearest rank, so p99 is a lateness that really happened
        return ordered[min(n - 1, max(0, int(-(-q * n // 1)) - 1))] / 1e6

    late = sum(1 for v in lateness_ns if v > step_ns)
    return {"lateness_p50_ms": rank(0.50), "lateness_p99_ms": rank(0.99), "lateness_max_ms": ordered[-1] / 1e6,
            "late_steps": late, "late_fraction": late / n}


class RealtimePacer:
    """Holds macro step ``k`` until ``t0 + k * step`` and records how late each step began."""

    def __init__(self, spin_us: float = DEFAULT_SPIN_US, fifo_priority: int = MASTER_PRIORITY) -> None:
        self.spin_ns = int(spin_us * 1000)
        self.fifo_priority = fifo_priority
        self.scheduler = "default"
        self.step_ns = 0
        self.t0 = 0
        self.lateness = array("q")
        self.wall_start_unix: float | None = None
        self.wall_end_unix: float | None = None
        self.timer_slack_set = False

    def start(self, step: float) -> None:
        self.step_ns = int(round(step * 1e9))
        self.lateness = array("q")
        self.timer_slack_set = set_timer_slack(1)
        self.scheduler = raise_priority(self.fifo_priority)
        self.wall_start_unix = time.time()
        self.t0 = time.perf_counter_ns()

    def wait(self, tick: int) -> None:
        deadline = self.t0 + tick * self.step_ns
        now = time.perf_counter_ns()
        ahead = deadline - now - self.spin_ns
        if ahead > 0:
            time.sleep(ahead * 1e-9)
            now = time.perf_counter_ns()
        while now < deadline:
            now = time.perf_counter_ns()
        self.lateness.append(now - deadline)

    def stop(self) -> None:
        self.wall_end_unix = time.time()
        normal_priority()

    def summary(self) -> dict[str, Any]:
        """What the run summary says about real time (merged into summary.json)."""
        out = {"realtime": True, **lateness_summary(self.lateness, self.step_ns),
               "wall_start_unix": self.wall_start_unix, "wall_end_unix": self.wall_end_unix,
               "timer_slack_1ns": self.timer_slack_set, "pacer_spin_us": self.spin_ns / 1000,
               "scheduler": self.scheduler}
        return out


class InterruptStop:
    """Ctrl-C ends a run at the next observation tick (outcome 'interrupted'): the normal end of a run,
    so the trace is written and every device is closed into its safe state. A second Ctrl-C raises."""

    def __init__(self) -> None:
        self.requested = False
        self._previous: Any = None
        self._installed = False

    def _handler(self, signum: int, frame: Any) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def start(self, master: "Master") -> None:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handler)
            self._installed = True

    def observe(self, tick: int, time: float) -> str | None:
        return INTERRUPTED if self.requested else None

    def finish(self, outcome: str, tick: int, time: float) -> None:
        if self._installed:
            signal.signal(signal.SIGINT, self._previous)
            self._installed = False


def is_realtime(structure: "SystemStructure", components: dict[str, "Component"]) -> bool:
    return bool(structure.realtime) or any(c.realtime for c in components.values())


def live_setup(structure: "SystemStructure", components: dict[str, "Component"], pacer: "Pacer | None",
               observers: Sequence["Observer"]) -> tuple["Pacer | None", list["Observer"]]:
    """For a real-time run: a RealtimePacer unless one is given; the task display feed and the Ctrl-C stop
    unless the caller brought its own. Anything else runs as fast as it can, as given."""
    observers = list(observers)
    if not is_realtime(structure, components):
        return pacer, observers
    from .display import DisplayFeed

    if pacer is None:
        pacer = RealtimePacer()
    if not any(isinstance(o, InterruptStop) for o in observers):
        observers.append(InterruptStop())
    if not any(isinstance(o, DisplayFeed) for o in observers):
        observers.append(DisplayFeed())
    return pacer, observers
