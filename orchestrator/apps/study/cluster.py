"""A Dask cluster of real processes on this machine: ``dask scheduler`` and N ``dask worker``s on loopback.

For the study tests and benchmark, and to try ``teleop study --scheduler`` without a cluster:

    with loopback_cluster(2) as address:
        run_study(study, out, scheduler=address)

Each worker is its own process with one thread (a trial is single-threaded
Python). Every process started here is stopped here, by its own pid.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from ...core.errors import TeleopError


class ClusterError(TeleopError):
    """The loopback cluster did not come up."""


def _dask(*args: str) -> list[str]:
    return [sys.executable, "-m", "dask", *args]


@contextmanager
def loopback_cluster(n_workers: int = 2, *, env: dict[str, str] | None = None, nanny: bool = False,
                     timeout: float = 90.0) -> Iterator[str]:
    """Start a scheduler and ``n_workers`` single-thread worker processes on 127.0.0.1; yield its address.
    ``nanny``: each worker under a nanny that starts it again when it dies (as `dask worker` does by default)."""
    from distributed import Client

    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", **(env or {})}
    procs: list[subprocess.Popen] = []
    with tempfile.TemporaryDirectory(prefix="teleop-dask-") as tmp:
        sched_file = Path(tmp) / "scheduler.json"
        logs = [open(Path(tmp) / "scheduler.log", "wb")]
        try:
            procs.append(subprocess.Popen(
                _dask("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                      "--scheduler-file", str(sched_file)), env=env, stdout=logs[0], stderr=subprocess.STDOUT))
            deadline = time.monotonic() + timeout
            address = None
            while address is None:
                if procs[0].poll() is not None or time.monotonic() > deadline:
                    raise ClusterError(f"the Dask scheduler did not start: {_tail(Path(tmp) / 'scheduler.log')}")
                time.sleep(0.1)
                try:      # the scheduler writes its file in place: it may exist and still be empty or partial
                    address = json.loads(sched_file.read_text())["address"]
                except (FileNotFoundError, json.JSONDecodeError, KeyError):
                    address = None
            for i in range(n_workers):
                logs.append(open(Path(tmp) / f"worker-{i}.log", "wb"))
                procs.append(subprocess.Popen(
                    _dask("worker", address, "--nthreads", "1", "--nanny" if nanny else "--no-nanny",
                          "--name", f"teleop-{i}",
                          "--local-directory", str(Path(tmp) / f"worker-{i}"), "--no-dashboard"),
                    env=env, stdout=logs[-1], stderr=subprocess.STDOUT))
            with Client(address, timeout="30s") as client:
                while len(client.scheduler_info(n_workers=-1)["workers"]) < n_workers:
                    dead = [p for p in procs[1:] if p.poll() is not None]
                    if dead or time.monotonic() > deadline:
                        raise ClusterError("the Dask workers did not come up: " +
                                           "; ".join(_tail(Path(tmp) / f"worker-{i}.log") for i in range(n_workers)))
                    time.sleep(0.2)
            yield address
        finally:
            for p in reversed(procs):
                if p.poll() is None:
                    p.send_signal(signal.SIGTERM)
            for p in reversed(procs):
                try:
                    p.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
            for f in logs:
                f.close()


def _tail(path: Path, n: int = 600) -> str:
    try:
        return path.read_text(errors="replace")[-n:].strip()
    except OSError:
        return "(no log)"
