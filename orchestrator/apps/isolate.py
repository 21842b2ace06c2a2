"""A trial in a process of its own: an FMU that crashes or hangs ends that process, not the command.

``Worker`` is one spawned process that runs calls sent to it (``teleop run --isolate`` uses one for
its trial, a study's ``executors.ContainedPool`` several). Its call record (``engine.calls``: which
component is in which call, at what simulation time) is in memory shared with the parent: the
kernels note the stepping loop's calls, ``track`` the others (set-up, initialisation, terminate).
When the process dies (SIGSEGV, SIGABRT, ``exit`` inside an FMU) the parent reads the record and
says which component was being called; when a call does not return within the given wall time the
parent kills the process and says which call hung. Neither changes what a trial computes: the
calls are the same calls in the same order.

The worker leaves when its parent does (it watches the parent's pid), so no FMU outlives a killed
command; ``teleop run``'s worker is in a process group of its own, so a terminal's Ctrl-C reaches
the parent only, which passes one signal on per signal it gets.
"""
from __future__ import annotations

import multiprocessing
import os
import pickle
import signal
import threading
import time
from typing import Any, Callable

from ..core.errors import TeleopError
from ..engine.calls import ACTIVE, CALL, CALLS, LOOP_CALLS, CallRecord, current, note_into, where

POLL_S = 0.2
"""How often a parent looks at its worker (its answer, its life, its call record)."""
ORPHAN_POLL_S = 1.0
"""How often a worker checks that its parent is still there."""


class TrialContained(TeleopError):
    """A trial whose process died or hung; the message says which component was in which call."""

    exit_code = 1

    def __init__(self, message: str, reason: str) -> None:
        super().__init__(message)
        self.reason = reason
        """``signal SIGSEGV``, ``exit code 3`` or ``timeout``: what ended the process."""


def _noted(record: CallRecord, k: int, call: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    """``fn`` writing the call record around its call (``engine.calls``)."""
    view, code = record.view, float(CALLS.index(call))

    def called(*args: Any, **kwargs: Any) -> Any:
        view[0], view[1], view[4] = k, code, 1.0
        try:
            return fn(*args, **kwargs)
        finally:
            view[4] = 0.0
            view[2] += 1.0
    return called


_CONN: Any = None
"""In a worker: the pipe to its parent (``_serve``); None elsewhere."""


def track(components: dict[str, Any]) -> None:
    """Where a call record is kept (a worker's, or ``engine.kernel.crash.crash_report``'s in the command's own
    process): name these components in it (and to the parent) and make every call into them outside the
    stepping loop note itself (the kernels note the loop's calls themselves, at a few stores per call).
    Elsewhere nothing: the trial is not touched."""
    record = current()
    if record is None:
        return
    record.name_components(list(components))
    if _CONN is not None:
        _CONN.send(("components", list(components)))
    for k, comp in enumerate(components.values()):
        for call in CALLS[1:]:
            if call not in LOOP_CALLS and callable(getattr(comp, call, None)):
                setattr(comp, call, _noted(record, k, call, getattr(comp, call)))


# --- the worker's side ---------------------------------------------------------------------------
def _serve(conn: Any, shared: Any, parent: int, own_group: bool) -> None:
    """A worker's life: run the calls its parent sends, answer each, leave on None, EOF or an orphaning."""
    global _CONN
    if own_group:
        os.setpgrp()                 # a terminal's Ctrl-C reaches the parent, which passes it on once
        signal.signal(signal.SIGINT, signal.default_int_handler)    # even where the parent's was ignored
    else:
        signal.signal(signal.SIGINT, signal.SIG_IGN)    # a pool's: the study stops it with SIGTERM
    threading.Thread(target=_leave_with, args=(parent,), daemon=True, name="leave-with-parent").start()
    _CONN = conn
    note_into(CallRecord(shared))
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError, KeyboardInterrupt):
            return
        if job is None:
            return
        fn, args, kwargs = job
        try:
            answer: tuple[Any, ...] = ("ok", fn(*args, **kwargs))
        except BaseException as e:  # noqa: BLE001 - every failure goes back to the parent, which reports it
            answer = ("raise", _portable(e))
        try:
            conn.send(answer)
        except Exception as e:  # noqa: BLE001 - a result that does not pickle is a bug, said as one
            conn.send(("raise", RuntimeError(f"the trial's result could not be sent back: {type(e).__name__}: {e}")))


def _portable(e: BaseException) -> BaseException:
    """``e`` when it survives pickling, else a TeleopError (or KeyboardInterrupt) with its message."""
    try:
        pickle.loads(pickle.dumps(e))
        return e
    except Exception:  # noqa: BLE001 - an exception whose __init__ takes other arguments than its args
        if isinstance(e, KeyboardInterrupt):
            return KeyboardInterrupt(str(e))
        copy = TeleopError(str(e))
        copy.exit_code = getattr(e, "exit_code", 2 if isinstance(e, TeleopError) else 3)  # type: ignore[attr-defined]
        return copy


def _leave_with(parent: int) -> None:
    """A worker whose parent is gone (killed) ends at once: no FMU outlives the command."""
    while True:
        time.sleep(ORPHAN_POLL_S)
        if os.getppid() != parent:
            os.kill(os.getpid(), signal.SIGKILL)


# --- the parent's side ---------------------------------------------------------------------------
class Worker:
    """One spawned process that runs calls; ``poll`` says when a call ended, the process died, or a
    component call has not returned for ``timeout`` seconds (None: no limit)."""

    def __init__(self, *, own_group: bool = False, timeout: float | None = None, whole_call: bool = False) -> None:
        ctx = multiprocessing.get_context("spawn")
        self.timeout = timeout
        self.whole_call = whole_call
        """Time the whole call (a study's trial: loading and metrics are quick, its FMUs built before), not
        only the trial's component phase (``teleop run``: FMU builds before, results and plot after)."""
        self.shared = ctx.RawArray("d", 5)
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_serve, args=(child, self.shared, os.getpid(), own_group),
                                   name="teleop-trial", daemon=True)    # ended with the command
        self.process.start()
        child.close()
        self.components: list[str] = []
        self.busy = False
        self._seen: tuple[float, ...] = ()
        self._since = 0.0

    def submit(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> None:
        """Send a call (OSError: the process is gone)."""
        self.components, self.busy = [], True
        self._seen, self._since = (), time.monotonic()
        for slot in range(len(self.shared)):
            self.shared[slot] = 0.0
        self.conn.send((fn, args, kwargs))

    def poll(self, wait: float = POLL_S) -> tuple[str, Any] | None:
        """``("ok", value)``, ``("raise", exception)`` (the call's own, or a ``TrialContained``), or None
        while the call runs."""
        try:
            while self.conn.poll(wait):
                kind, value = self.conn.recv()
                if kind == "components":
                    self.components = value
                    wait = 0
                    continue
                self.busy = False
                return kind, value
        except (EOFError, OSError):
            pass
        if not self.process.is_alive() or self.conn.closed:
            self.process.join(5)
            self.busy = False
            return "raise", self._died()
        if self.timeout is not None and self._hung():
            self.kill()
            self.busy = False
            return "raise", self._hang()
        return None

    def _hung(self) -> bool:
        seen = tuple(self.shared[:])
        now = time.monotonic()
        if seen != self._seen:
            self._seen, self._since = seen, now
        # Timed: a call under way, or the stepping loop between two steps (observers, the recorder); not the
        # time before the first call (FMU builds) nor after the last (results, plot.png written).
        timed = self.whole_call or seen[ACTIVE] != 0 or CALLS[int(seen[CALL])] in LOOP_CALLS
        return timed and self.timeout is not None and now - self._since >= self.timeout

    def _where(self) -> tuple[str, str]:
        """(in whose call, at what time) from the call record."""
        return where(self.shared, self.components)

    def _died(self) -> TrialContained:
        code = self.process.exitcode
        reason = f"signal {signal.Signals(-code).name}" if code is not None and code < 0 else f"exit code {code}"
        where, when = self._where()
        mend = ("that component's code crashed: run it alone, or ask whoever made it" if self.shared[CALL] else
                "nothing of a component ran: see whether something else ended the process (the system's "
                "memory, a kill), then run the trial again")
        return TrialContained(f"the trial's process died ({reason}) {where}{when}; nothing of the trial was "
                              f"written; mend: {mend}", reason)

    def _hang(self) -> TrialContained:
        where, when = self._where()
        who = "that component hangs" if self.shared[CALL] else "the trial hangs"
        return TrialContained(f"no answer {where}{when} for {self.timeout:g} s (the trial timeout): its process "
                              f"was killed; nothing of the trial was written; mend: {who}; give a longer "
                              "--trial-timeout if it is only slow", "timeout")

    def signal(self, signum: int) -> None:
        if self.process.is_alive() and self.process.pid is not None:
            os.kill(self.process.pid, signum)

    def kill(self) -> None:
        if self.process.is_alive():
            self.process.kill()
        self.process.join(10)

    def stop(self, grace: float = 5.0) -> None:
        """Ask the process to leave; kill it after ``grace`` seconds."""
        if self.process.is_alive():
            try:
                self.conn.send(None)
            except (OSError, ValueError):
                pass
            self.process.join(grace)
        self.kill()
        self.conn.close()


class _Signals:
    """In the parent while its worker runs: a SIGINT or SIGTERM is counted and passed on, never raised."""

    def __init__(self) -> None:
        self.worker: Worker | None = None
        self.count, self.name = 0, ""
        self.previous: dict[int, Any] = {}

    def _handler(self, signum: int, frame: Any) -> None:
        self.count += 1
        self.name = signal.Signals(signum).name
        if self.count == 1 and self.worker is not None:
            self.worker.signal(signum)

    def __enter__(self) -> "_Signals":
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self.previous[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc: Any) -> None:
        for sig, previous in self.previous.items():
            signal.signal(sig, previous)


class Contained:
    """Calls run one after another in a worker process (one for them all, replaced after one died or hung), as
    ``run_isolated`` runs its one: while in the block, the first Ctrl-C (SIGTERM) is passed to the worker,
    whose trial then ends 'interrupted' as in the command's own process, and a second kills the worker (a
    trial stuck in an FMU cannot end by itself)."""

    def __init__(self, timeout: float | None = None) -> None:
        self.timeout = timeout
        self.signals = _Signals()
        self.worker: Worker | None = None

    def __enter__(self) -> "Contained":
        self.signals.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        try:
            self.signals.__exit__(*exc)
        finally:
            if self.worker is not None:
                self.worker.stop()

    def call(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """``fn(*args, **kwargs)`` in the worker: its value, its exception, or ``TrialContained`` when the
        worker died or a component call hung for ``timeout`` seconds (the next call gets a fresh worker)."""
        from ..engine.interrupt import Interrupted

        signals = self.signals
        if self.worker is None:
            signals.worker = self.worker = Worker(own_group=True, timeout=self.timeout)
        if signals.count:                # a signal while the worker started, or between calls: nothing ran
            raise Interrupted(f"interrupted ({signals.name}) before the trial started; nothing was written")
        worker = self.worker
        worker.submit(fn, *args, **kwargs)
        while True:
            if signals.count > 1:
                self._drop()
                raise Interrupted(f"interrupted ({signals.name}) twice: the trial did not end at the first, "
                                  "so its process was killed; nothing of the trial was written")
            got = worker.poll()
            if got is None:
                continue
            kind, value = got
            if kind == "ok":
                return value
            if isinstance(value, TrialContained):
                self._drop()
                if signals.count:
                    raise Interrupted(f"interrupted ({signals.name}); the trial's process ended ({value.reason}) "
                                      "before it could say so; nothing of the trial was written") from None
            raise value

    def _drop(self) -> None:
        if self.worker is not None:
            self.worker.stop()
        self.worker = self.signals.worker = None


def run_isolated(fn: Callable[..., Any], *args: Any, timeout: float | None = None, **kwargs: Any) -> Any:
    """``fn(*args, **kwargs)`` in a worker of its own (``Contained``): its value, its exception, or
    ``TrialContained`` when the worker died or a component call hung for ``timeout`` seconds."""
    with Contained(timeout) as contained:
        return contained.call(fn, *args, **kwargs)
