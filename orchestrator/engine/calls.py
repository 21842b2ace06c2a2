"""Which component is in which call: a record of five doubles that the stepping loop keeps up to date,
for whoever must say so after the process died or hung.

The record is ``[component, call, done, time, active]``: the component's index in ``names``, the
call's index in ``CALLS``, a count of the calls returned (progress, for a watchdog), the simulation
time of the macro step under way, and 1.0 while the call is under way. The kernels write it
themselves, so that the 1 kHz loop pays a few stores per call and nothing more: the native kernel
before and after each FMI call and ``advance`` it makes (``Kernel.note_into``), the Python kernel's
compiled macro step once per step and once per component (``FixedStepAlgorithm.compile``); the
calls outside the loop (set-up, initialisation, terminate) are noted by ``apps.isolate.track``.

Two readers:

* ``teleop run --isolate``'s parent reads the record from shared memory when its trial's process
  died or stopped answering (``apps.isolate.Worker``);
* a trial run in the command's own process arms ``kernel.crash.crash_report``: the native extension's handler
  of SIGSEGV, SIGBUS, SIGFPE, SIGILL and SIGABRT writes one line from the record with write(2)
  (nothing else is safe in a handler), in the words of ``where``, then ends the process by the same
  signal (Python's ``faulthandler``, when enabled, still runs after it: the handler restores the
  handler it found before it raises the signal again). Without the native extension (no C
  compiler at install) there is no handler: nothing is noted and a crash ends the process as
  before, with Python's faulthandler traceback; ``teleop run --isolate`` names the component there.

One record per process (``current``): the signal handler it serves is one per process too.
"""
from __future__ import annotations

from array import array
from typing import Any, Callable, Sequence

CALLS = ("", "setup", "set_parameters", "set_values", "get_values", "enter_initialization",
         "exit_initialization", "bind", "push_inputs", "do_step", "pull_outputs", "advance", "terminate", "close")
"""The component calls the record names (index 0: no call under way yet)."""
FMI_CALLS = {"setup": "fmi2Instantiate, fmi2SetupExperiment", "set_parameters": "fmi2Set*",
             "set_values": "fmi2Set*", "get_values": "fmi2Get*", "enter_initialization": "fmi2EnterInitializationMode",
             "exit_initialization": "fmi2ExitInitializationMode", "push_inputs": "fmi2SetReal",
             "do_step": "fmi2DoStep", "pull_outputs": "fmi2GetReal", "advance": "fmi2SetReal, fmi2DoStep, fmi2GetReal",
             "terminate": "fmi2Terminate", "close": "fmi2FreeInstance"}
STEP_CALLS = ("do_step", "advance")
LOOP_CALLS = ("push_inputs", "do_step", "pull_outputs", "advance")
COMPONENT, CALL, DONE, TIME, ACTIVE = range(5)
FATAL_SIGNALS = ("SIGSEGV", "SIGBUS", "SIGFPE", "SIGILL", "SIGABRT")
"""What ``crash_report`` reports (the signals an FMU's code can die of)."""


class CallRecord:
    """The record (``buffer``: five doubles, writable, of any buffer type: an ``array``, shared memory)
    and the names its component indices stand for."""

    def __init__(self, buffer: Any = None) -> None:
        self.buffer = buffer if buffer is not None else array("d", bytes(8 * 5))
        self.view = memoryview(self.buffer).cast("B").cast("d")
        """What the Python kernel's macro step writes through (item stores are the cheapest writes)."""
        self.names: list[str] = []
        self.announce: Callable[[tuple[str, ...]], None] | None = None
        """Told the names (the native crash handler keeps a copy: it cannot ask Python)."""

    def clear(self) -> None:
        for slot in range(5):
            self.view[slot] = 0.0

    def index(self, name: str) -> int:
        """A component's index in the record (-1 when it is none of the noted ones)."""
        return self.names.index(name) if name in self.names else -1

    def name_components(self, names: Sequence[str]) -> None:
        """The components of the trial about to run, in the order of their indices."""
        self.names = list(names)
        self.clear()
        if self.announce is not None:
            self.announce(tuple(self.names))


_current: CallRecord | None = None


def current() -> CallRecord | None:
    """This process's record, or None when nobody reads one (nothing is noted then)."""
    return _current


def note_into(record: CallRecord | None) -> None:
    """Make ``record`` this process's (None: stop noting)."""
    global _current
    _current = record


def where(record: Sequence[float], names: Sequence[str]) -> tuple[str, str]:
    """(in whose call, at what time), in words: ``in component 'bad', its do_step (fmi2DoStep)``, `` at t =
    0.500 s``. The native handler writes the same words (``_native.c``, ``crash_line``)."""
    k, what, t = int(record[COMPONENT]), CALLS[int(record[CALL])], record[TIME]
    if not names or not what:
        return "before any component was called (while the scenario was loaded or its FMUs built)", ""
    name = names[k] if 0 <= k < len(names) else f"#{k}"
    when = f" at t = {t:.3f} s" if t or what in STEP_CALLS else ""
    if record[ACTIVE]:
        fmi = f" ({FMI_CALLS[what]})" if what in FMI_CALLS else ""
        return f"in component '{name}', its {what}{fmi}", when
    return f"between component calls (the last: '{name}', its {what}, returned)", when
