"""FMU instances a process keeps from one trial to the next, reset instead of freed.

A trial used to load each FMU's library through fmpy (binding every FMI function with ctypes) and instantiate
it (pythonfmu starts the slave), then free it at the end: about 10 ms per FMU, paid again by every trial a
worker runs. An FMU whose ``fmi2Reset`` is known to give the same instance as a fresh one is instead kept here
at the end of its trial that went well, under its unpacked folder, content and instance name; the next trial of
that FMU under that name takes it back, reset (``fmi2Reset``, about 1 ms), and sets it up
(``fmi2SetupExperiment``, its parameters, its initialisation) as any trial does. The reset is made when the
instance is taken, not when it is kept: a process that runs one trial (``teleop run``) never pays it.

The rules it keeps (docs/pythonfmu-teardown.md):

* Nothing that returned fmi2Fatal is kept, reset or freed: the component leaves it to the process's end; an
  instance whose reset returns fmi2Fatal is left too (the pool keeps a reference, so that the callbacks it was
  given stay in memory), one whose reset fails otherwise is freed, and the trial gets a fresh instance.
* What is kept is freed at the process's exit by a Python exit handler, newest first (the reverse of the
  order the instances were made, as a run closes its components), while the interpreter that pythonfmu's
  slaves live in is still whole; an instance that fails to free is left as it is.
* A process forked from one that kept instances does not use or free them: they are its parent's; the child
  keeps the references (the memory the FMUs' loggers point to stays) and makes its own.
"""
from __future__ import annotations

import atexit
import itertools
import os
import threading
from dataclasses import dataclass, field
from typing import Any

FMI_FATAL = 4
KEEP_AT_MOST = 64
"""Instances kept at once; beyond it the oldest is freed (a process going through many FMUs or names)."""


@dataclass
class KeptInstance:
    """An instantiated FMU and what calls it: fmpy's object, the callbacks it was instantiated with (the FMU
    holds a pointer to them), the logger's ``componentEnvironment`` id, and the library handle the component
    calls through."""

    fmu: Any
    callbacks: Any
    env: int
    lib: Any
    made: int = field(default=0)
    """Order of making (the exit frees newest first)."""
    reused: int = field(default=0)
    """Trials that took it back."""


class InstancePool:
    """This process's kept instances, by key (any hashable: ``FmuComponent`` uses unpacked folder, sha256 and
    instance name). Thread-safe: a trial takes an instance out, so two runs at once never share one."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._kept: dict[Any, list[KeptInstance]] = {}
        self._made = itertools.count(1)
        self._inherited: list[KeptInstance] = []
        self.left: list[KeptInstance] = []
        """Instances whose reset returned fmi2Fatal: never called again, not even freed."""
        self.freed_at_exit: list[int] = []
        """The numbers (``KeptInstance.made``) of the instances the exit handler freed, in the order it freed them."""
        self.taken = 0
        """Instances given back to a trial (over the process's life)."""
        self.keeping = True
        """False: components free their instances at the close (each trial on fresh instances, as before the pool;
        the benchmarks compare the two in one run)."""

    def number(self) -> int:
        """A number for a new instance, in the order of making."""
        return next(self._made)

    def take(self, key: Any) -> KeptInstance | None:
        """The newest instance kept under ``key``, reset (fmi2Reset) and now the caller's; None when there is none
        (or none that reset)."""
        while True:
            with self._lock:
                kept = self._kept.get(key)
                if not kept:
                    return None
                instance = kept.pop()
                if not kept:
                    del self._kept[key]
            try:
                instance.fmu.reset()
            except Exception as e:        # fmpy's FMICallException, with the status
                if getattr(e, "status", 0) >= FMI_FATAL:
                    self.left.append(instance)
                else:
                    _free(instance)
                continue
            with self._lock:
                instance.reused += 1
                self.taken += 1
            return instance

    def give(self, key: Any, instance: KeptInstance) -> None:
        """Keep ``instance`` (no fmi2Fatal ever, no failed call in the trial that gives it) for the next trial that
        asks for ``key``."""
        with self._lock:
            self._kept.setdefault(key, []).append(instance)
            all_kept = [(i.made, k, i) for k, items in self._kept.items() for i in items]
            over = sorted(all_kept, key=lambda e: e[0])[:max(0, len(all_kept) - KEEP_AT_MOST)]
            for _, k, i in over:
                self._kept[k].remove(i)
                if not self._kept[k]:
                    del self._kept[k]
        for _, _, i in over:
            _free(i)

    def kept(self) -> int:
        with self._lock:
            return sum(len(items) for items in self._kept.values())

    def free_all(self) -> list[int]:
        """Free every kept instance, newest first; their numbers, in that order (the exit handler)."""
        with self._lock:
            items = sorted((i for items in self._kept.values() for i in items), key=lambda i: -i.made)
            self._kept.clear()
        for instance in items:
            _free(instance)
        return [i.made for i in items]

    def _forget_in_child(self) -> None:
        """After a fork: the parent's instances are not this process's to reset, use or free."""
        self._inherited += [i for items in self._kept.values() for i in items]
        self._kept = {}
        self._lock = threading.Lock()


def _free(instance: KeptInstance) -> None:
    try:
        instance.fmu.freeInstance()
    except Exception:  # freeing must not raise; an instance that cannot be freed is left as it is
        pass


POOL = InstancePool()
"""This process's pool (per process by nature: the instances live in this process's FMU libraries)."""


def _free_at_exit() -> None:
    POOL.freed_at_exit += POOL.free_all()


atexit.register(_free_at_exit)
if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=POOL._forget_in_child)
