"""Where a study's trials run: on a process pool (of one worker: serially), or on a Dask cluster.

Each is a ``concurrent.futures.Executor``; the study submits trials as plain data
(``trial.execute_trial`` and a ``TrialSpec``), so the results do not depend on which runs them.
"""
from __future__ import annotations

import concurrent.futures as cf
import logging
import os
import sys
import threading
from collections import deque
from typing import TYPE_CHECKING, Any, Callable

from ...core.errors import TeleopError
from ..isolate import POLL_S, TrialContained, Worker

if TYPE_CHECKING:
    from .model import Study


class StudyRunError(TeleopError):
    """A study stopped while running (a worker failed or ran other FMU builds); what is stored stays."""


TRIAL_TIMEOUT_S = 600.0
"""On a pool, a trial whose component call has not returned (or whose stepping has not moved) for this
long is killed and counts as failed on its worker; ``TELEOP_TRIAL_TIMEOUT_S`` (``teleop study
--trial-timeout``) sets another."""


def seconds_from_environment(name: str, default: float) -> float:
    """A positive, finite number of seconds from the environment variable ``name``; ``default`` otherwise."""
    try:
        value = float(os.environ.get(name, default))
    except ValueError:
        return default
    return value if 0 < value < float("inf") else default


def trial_timeout() -> float:
    return seconds_from_environment("TELEOP_TRIAL_TIMEOUT_S", TRIAL_TIMEOUT_S)


class ContainedPool(cf.Executor):
    """A pool of ``Worker`` processes (``apps.isolate``), one call each at a time: a worker that dies (an
    FMU's segfault) or hangs (no progress for ``timeout`` s) fails only its own call, with a
    ``TrialContained`` that says which component was in which call, and a fresh worker takes its place."""

    def __init__(self, n: int, timeout: float | None) -> None:
        self.n, self.timeout = n, timeout
        self._pending: deque[tuple[cf.Future, Callable[..., Any], tuple[Any, ...]]] = deque()
        self._lock = threading.Lock()
        self._running: dict[Worker, cf.Future] = {}
        self._idle: list[Worker] = []
        self._stopping = False
        self._thread = threading.Thread(target=self._manage, name="contained-pool", daemon=True)
        self._thread.start()

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> cf.Future:
        future: cf.Future = cf.Future()
        with self._lock:
            self._pending.append((future, fn, args))
        return future

    def _manage(self) -> None:
        try:
            self._loop()
        except BaseException as e:  # noqa: BLE001 - a pool that cannot go on fails its trials, never hangs
            with self._lock:
                waiting = [f for f, _, _ in self._pending] + list(self._running.values())
                self._pending.clear()
            for future in waiting:
                if not future.done():
                    future.set_exception(StudyRunError(f"the pool of workers stopped: {type(e).__name__}: {e}"))

    def _loop(self) -> None:
        while not self._stopping:
            self._start_pending()
            if not self._running:
                threading.Event().wait(POLL_S / 4)
                continue
            for worker in list(self._running):
                got = worker.poll(POLL_S / max(len(self._running), 1))
                if got is None:
                    continue
                future = self._running.pop(worker)
                kind, value = got
                if kind == "ok":
                    future.set_result(value)
                else:
                    future.set_exception(value)
                if isinstance(value, TrialContained):
                    worker.stop(grace=0)            # died or killed: a fresh one takes its place
                else:
                    self._idle.append(worker)

    def _start_pending(self) -> None:
        while True:
            with self._lock:
                if not self._pending or len(self._running) >= self.n:
                    return
                future, fn, args = self._pending.popleft()
            if not future.set_running_or_notify_cancel():
                continue
            self._running[self._started(fn, args)] = future

    def _started(self, fn: Callable[..., Any], args: tuple[Any, ...]) -> Worker:
        """An idle worker (a fresh one where the idle one has gone: killed while it waited) given the call."""
        while self._idle:
            worker = self._idle.pop()
            try:
                worker.submit(fn, *args)
                return worker
            except (OSError, ValueError):
                worker.stop(grace=0)
        worker = Worker(timeout=self.timeout, whole_call=True)
        worker.submit(fn, *args)
        return worker

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False, interrupted: bool = False) -> None:
        import signal

        with self._lock:
            if cancel_futures:
                for future, _, _ in self._pending:
                    future.cancel()
                self._pending.clear()
        self._stopping = True
        self._thread.join()
        workers = [*self._running, *self._idle]
        if interrupted:                 # a trial running there ends at its next tick, its devices safe
            for worker in workers:
                worker.signal(signal.SIGTERM)
        for worker in workers:
            worker.stop(grace=10 if interrupted else 5)
        for future in self._running.values():
            future.cancel()
        self._running, self._idle = {}, []


def trial_result(future: cf.Future) -> Any:
    """A submitted trial's record; ``TrialContained`` too when Dask gave the trial up because the workers that
    ran it died (``KilledWorker``: an FMU's segfault, run on every worker Dask tried), so that a Dask study
    contains such a trial as a pool does (runner: once more, then an error row) rather than stop."""
    try:
        return future.result()
    except Exception as e:
        killed = getattr(sys.modules.get("distributed.scheduler"), "KilledWorker", None)
        if killed is None or not isinstance(e, killed):
            raise
        # The worker's process is gone, and with it which component was in which call: a breadcrumb there (as
        # a pool's workers keep, apps.isolate.track) would cost every Dask trial the native kernel's fast path
        # (about 1.4 times the time) for the rare trial that crashes. Dask's own retries (its scheduler's
        # allowed-failures) each ran the trial in a fresh worker process already.
        raise TrialContained(f"the Dask workers that ran the trial died while it ran, and Dask gave it up "
                             f"(KilledWorker: {e}); which component was stepping died with them; nothing of the "
                             "trial was written; mend: see the workers' logs (the nanny's line says the signal), "
                             "or run the study on this machine (--workers) to have the component named",
                             "dask worker died") from None


def contained_record(spec: Any, error: TrialContained) -> dict[str, Any]:
    """The record of a trial whose worker died or hung twice: outcome ``error`` with the reason, the
    scenario as it would have run; never stored, so a resumed study runs that trial again."""
    import tempfile
    from pathlib import Path

    from ..paper import load_scenario
    from .trial import code_digest, materialise

    with tempfile.TemporaryDirectory(prefix="teleop-trial-") as tmp:
        resolved = load_scenario(materialise(spec, Path(tmp))).resolved()
    resolved["file"] = spec.scenario_rel
    summary = {"outcome": "error", "seed": spec.seed, "completion_time": None, "max_tilt_deg": None,
               "max_normalized_lisa_force": None, "resolved_scenario": resolved, "fmus": {},
               "error": {"component": None, "call": None, "time": None, "message": str(error)}}
    return {"key": spec.key, "spec_sha256": spec.digest, "code_sha256": code_digest(), "summary": summary,
            "trace_metrics": {"cop_saturated_share": None, "slow_cop_reversal_rate": None},
            "contained": error.reason}


CLUSTER_TIMEOUT_S = 60.0
"""A Dask cluster without a scheduler or without any worker for this long ends the study (StudyRunError);
``TELEOP_CLUSTER_TIMEOUT_S`` sets another."""


def cluster_timeout() -> float:
    return seconds_from_environment("TELEOP_CLUSTER_TIMEOUT_S", CLUSTER_TIMEOUT_S)


def dask_health(client: Any) -> str | None:
    """What is wrong with a Dask cluster (no scheduler, no workers), or None when trials can run."""
    if client.status not in ("running", "connecting"):
        return f"the client lost the scheduler (client status {client.status!r})"
    try:
        workers = client.scheduler_info(n_workers=-1)["workers"] if client.status == "running" else {}
    except Exception as e:  # noqa: BLE001 - any failure to ask is a lost scheduler
        return f"the scheduler does not answer ({type(e).__name__}: {e})"
    return None if workers else "the cluster has no workers"


def make_executor(workers: int | None, scheduler: str | None) -> tuple[cf.Executor, Callable[[], int], str]:
    if scheduler is not None:
        try:
            from distributed import Client
        except ImportError as e:  # pragma: no cover - a dependency, but say what to do if it is gone
            raise TeleopError(f"--scheduler needs dask.distributed ({e}): pip install 'dask[distributed]'") from e
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as e:
            raise StudyRunError(f"cannot reach the Dask scheduler at {scheduler}: {e}; start one with "
                                "`dask scheduler` and workers with `dask worker ADDRESS --nthreads 1`") from e
        threads = client.nthreads()
        if any(n > 1 for n in threads.values()):
            print("teleop study: note: a trial is single-threaded Python; workers with more than one thread "
                  "run trials side by side under one GIL (start them with --nthreads 1)", file=sys.stderr)
        executor = client.get_executor(pure=False)
        executor._teleop_client = client  # type: ignore[attr-defined]
        # distributed logs a lost scheduler with tracebacks, again and again while it reconnects; the
        # study says it once itself (runner._Watch: the cluster's health, the timeout, how to resume).
        # tornado's application logger prints a closed connection's traceback when the study is interrupted.
        for name in ["distributed", "tornado.application",
                     *(n for n in logging.root.manager.loggerDict if n.startswith("distributed."))]:
            logging.getLogger(name).setLevel(logging.CRITICAL)     # dask's config sets some children's levels
        known = [max(2 * sum(threads.values()), 2)]

        def capacity() -> int:
            try:
                known[0] = max(2 * sum(client.nthreads().values()), 2)
            except Exception:  # noqa: BLE001 - the scheduler is gone: the health watch ends the study
                pass
            return known[0]

        return executor, capacity, f"dask {scheduler}"
    n = workers or os.cpu_count() or 1
    if n == 1:
        # One worker process, not this one: an FMU that crashes or hangs fails its trial only, as on a pool
        # (run here, it would end the study). The same trials in the same order, the same bytes. The cost: one
        # worker's start per study, and each trial about 1.4 times its time here, since the breadcrumb that
        # names the component (apps.isolate.track) wraps the component calls and so the native kernel's fast
        # path is not taken, as on any pool.
        return ContainedPool(1, trial_timeout()), lambda: 1, "serial"
    # spawn: workers start clean, as Dask's do; nothing of this process's state reaches a trial.
    # The workers ignore a terminal's Ctrl-C (it reaches the whole process group) except while a trial
    # runs, which then ends cleanly; the study stops them with SIGTERM (shutdown(interrupted=True)).
    # A worker that dies or hangs fails its own trial only (ContainedPool), and leaves with the study.
    return ContainedPool(n, trial_timeout()), lambda: 2 * n, f"pool of {n}"


def health(executor: cf.Executor) -> str | None:
    """Why the executor cannot run trials any more (a Dask cluster gone), or None."""
    client = getattr(executor, "_teleop_client", None)
    return None if client is None else dask_health(client)


def shutdown(executor: cf.Executor, interrupted: bool = False) -> None:
    """Stop without waiting; what has not run is cancelled (it is not stored, so a rerun does it).

    ``interrupted``: a pool's workers get SIGTERM, so a trial running there ends at its next
    observation tick (its devices safe) and the worker leaves; a Dask worker finishes the trial it
    runs (a task cannot be stopped from the client) and its result is not stored.
    """
    client = getattr(executor, "_teleop_client", None)
    if isinstance(executor, ContainedPool):
        executor.shutdown(wait=False, cancel_futures=True, interrupted=interrupted)
    elif client is None:
        processes = list(getattr(executor, "_processes", {}).values()) if interrupted else []
        executor.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            if process.is_alive():
                process.terminate()
        for process in processes:
            process.join(10)
            if process.is_alive():
                # A worker still alive after the grace (seen: a study that printed its interruption and
                # then never exited, its pool's manager thread waiting on that worker at interpreter
                # exit) is killed: its trial is not stored anyway, and the command must end.
                process.kill()
                process.join(5)
    else:
        executor.shutdown(wait=False)       # ClientExecutor: cancels what is still pending
        try:
            client.close(timeout=10)
        except Exception:  # noqa: BLE001 - a lost scheduler: nothing left to close
            pass


class _NoBar:
    def update(self, n: int) -> None: ...
    def set_postfix(self, **kw: Any) -> None: ...
    def close(self) -> None: ...


def progress_bar(study: "Study", done: int, failures: int, show: bool) -> Any:
    if not show:
        return _NoBar()
    from tqdm import tqdm

    bar = tqdm(total=study.total_trials, initial=done, desc=f"study {study.name}", unit="trial",
               smoothing=0.05, file=sys.stderr, dynamic_ncols=True)
    bar.set_postfix(failed=failures)
    return bar
