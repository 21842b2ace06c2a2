"""A study's worker that dies or hangs fails its trial only: the trial runs again once in a fresh worker,
the study goes on, and its outputs are the bytes of a run that nothing disturbed. Real processes: a
worker is killed by SIGKILL while it runs a trial, another stopped by SIGSTOP (it hangs) until the
trial timeout kills it."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Callable

import pytest
from conftest import log_case

ROOT = Path(__file__).resolve().parents[1]
TELEOP = [sys.executable, "-m", "orchestrator.ui.cli"]
OUTPUTS = ("trials.csv", "combinations.csv", "practice.csv")

pytestmark = pytest.mark.slow


def small_study(folder: Path, measured: int = 1) -> Path:
    """The smoke study with one mapping and ``measured`` measured trials per subject (1: 6 trials in all)."""
    text = (ROOT / "scenarios" / "study-smoke.yaml").read_text(encoding="utf-8")
    text = text.replace("mappings: [fb, ff]", "mappings: [fb]").replace("trials: 3", f"trials: {measured}")
    text = text.replace("mapping_order: [fb, ff]", "mapping_order: [fb]").replace("mapping_order: [ff, fb]",
                                                                                    "mapping_order: [fb]")
    text = text.replace('scenario: "{test}', f'scenario: "{ROOT / "scenarios"}/{{test}}')
    path = folder / "small.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def workers_of(pid: int) -> list[int]:
    """The study's worker processes (spawned children; not the resource tracker)."""
    children = [c for task in Path(f"/proc/{pid}/task").iterdir() for c in (task / "children").read_text().split()]
    return [int(c) for c in children
            if "spawn_main" in Path(f"/proc/{c}/cmdline").read_bytes().decode(errors="replace")]


def cpu_ticks(pid: int) -> int:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return int(fields[11]) + int(fields[12])


def a_busy_worker(p: subprocess.Popen, timeout: float = 300) -> int:
    """A worker that is using the CPU (running a trial), found by its CPU time growing."""
    t0, pid = time.monotonic(), p.pid
    while time.monotonic() - t0 < timeout and p.poll() is None:
        try:
            before = {w: cpu_ticks(w) for w in workers_of(pid)}
            time.sleep(1.0)
            for w, ticks in before.items():
                if cpu_ticks(w) - ticks >= 5:           # 50 ms of CPU in the last second: not waiting
                    return w
        except (FileNotFoundError, ProcessLookupError):
            pass
    raise AssertionError("no worker ever ran a trial")


def journal(out: Path) -> list[dict]:
    path = out / "journal.jsonl"
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []


def wait_until(seen: Callable[[], bool], p: subprocess.Popen, timeout: float = 600) -> None:
    t0 = time.monotonic()
    while not seen():
        assert p.poll() is None, "the study ended before"
        assert time.monotonic() - t0 < timeout, "not in the journal in time"
        time.sleep(0.2)


def wait_for_event(out: Path, event: str, count: int, p: subprocess.Popen, timeout: float = 600) -> None:
    wait_until(lambda: sum(e["event"] == event for e in journal(out)) >= count, p, timeout)


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="finds the workers through /proc (Linux)")
def test_a_killed_and_a_hung_worker_leave_the_study_as_an_undisturbed_one(tmp_path: Path) -> None:
    study = small_study(tmp_path, measured=4)     # trials enough that some are still to run for the second blow
    clean = subprocess.run([*TELEOP, "study", str(study), "--workers", "2", "--out", str(tmp_path / "clean"),
                            "--quiet"], capture_output=True, text=True, timeout=1200)
    assert clean.returncode == 0, clean.stderr

    out = tmp_path / "hurt"
    p = subprocess.Popen([*TELEOP, "study", str(study), "--workers", "2", "--out", str(out), "--quiet",
                          "--trial-timeout", "8"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        os.kill(a_busy_worker(p), signal.SIGKILL)          # a worker that dies in a trial
        wait_for_event(out, "contained", 1, p)
        # Its retry must be done before a worker is stopped: stopped in that same trial, the trial would
        # fail twice and be an error row, which is not what an undisturbed study has.
        killed = next(e["key"] for e in journal(out) if e["event"] == "contained")
        wait_until(lambda: any(e["event"] == "finished" and e["key"] == killed for e in journal(out)), p)
        os.kill(a_busy_worker(p), signal.SIGSTOP)          # one that hangs, in another trial
        _, err = p.communicate(timeout=1200)
    finally:
        if p.poll() is None:
            p.kill()
    contained = [e for e in journal(out) if e["event"] == "contained"]
    reasons = sorted(e["reason"] for e in contained)
    same = [name for name in OUTPUTS if (out / name).read_bytes() == (tmp_path / "clean" / name).read_bytes()]
    log_case("a pool study: one worker SIGKILLed in a trial, one SIGSTOPped (hangs)", p.args,
             "exit 0; contained: signal SIGKILL, timeout; outputs byte-identical to a clean run",
             f"exit {p.returncode}; contained: {', '.join(reasons)}; identical: {', '.join(same) or 'none'}",
             err.strip().splitlines()[-1] if err.strip() else "")
    assert p.returncode == 0, err
    assert "Traceback" not in err
    assert reasons == ["signal SIGKILL", "timeout"], contained
    assert all(e["key"] for e in contained)
    for name in OUTPUTS:
        assert (out / name).read_bytes() == (tmp_path / "clean" / name).read_bytes(), name
    assert sorted(p.name for p in (out / "trials").iterdir()) == sorted(p.name for p in
                                                                       (tmp_path / "clean" / "trials").iterdir())


def stop_every_worker(p: subprocess.Popen, stopped: set[int]) -> None:
    """SIGSTOP each worker of the study ``p`` as soon as it appears (a spawned worker takes far longer than a
    poll to import teleop): every trial then hangs, whatever the machine's speed."""
    while p.poll() is None:
        try:
            for w in workers_of(p.pid):
                if w not in stopped:
                    os.kill(w, signal.SIGSTOP)
                    stopped.add(w)
        except (FileNotFoundError, ProcessLookupError):
            pass
        time.sleep(0.02)


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="finds the workers through /proc (Linux)")
def test_a_trial_that_fails_twice_is_in_the_outputs_as_an_error_and_a_resume_runs_it_again(tmp_path: Path) -> None:
    """Every worker is stopped as it starts: each trial is killed by the trial timeout, retried in a fresh
    worker, killed again, and is an error row that is not stored; a run without the stops resumes them all."""
    study, out = small_study(tmp_path), tmp_path / "out"
    p = subprocess.Popen([*TELEOP, "study", str(study), "--workers", "2", "--out", str(out), "--quiet",
                          "--trial-timeout", "3"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    stopped: set[int] = set()
    stopper = threading.Thread(target=stop_every_worker, args=(p, stopped), daemon=True)
    stopper.start()
    try:
        _, err = p.communicate(timeout=1200)
    finally:
        if p.poll() is None:
            p.kill()
    stopper.join()
    r = subprocess.CompletedProcess(p.args, p.returncode, "", err)
    summary = (out / "trials.csv").read_text().splitlines() if (out / "trials.csv").exists() else []
    log_case("a pool study whose every worker hangs: each trial timed out twice", p.args,
             "exit 0; 6 error rows, none stored", f"exit {p.returncode}; {len(summary) - 1} rows, "
             f"{sum(',error,' in f',{r},' for r in summary[1:])} error", r.stderr.strip().splitlines()[-1]
             if r.stderr.strip() else "")
    assert len(stopped) >= 12, f"only {len(stopped)} workers were stopped"
    assert r.returncode == 0, r.stderr
    lines = (out / "trials.csv").read_text().splitlines()
    header, rows = lines[0].split(","), [line.split(",") for line in lines[1:]]
    assert len(rows) == 6 and {row[header.index("outcome")] for row in rows} == {"error"}
    assert not list((out / "trials").iterdir()), "a contained trial is never stored"
    contained = [e for e in journal(out) if e["event"] == "contained"]
    assert sorted(e["key"] for e in contained) == sorted(2 * [row[0] for row in rows])
    assert {e["reason"] for e in contained} == {"timeout"}
    again = subprocess.run([*TELEOP, "study", str(study), "--workers", "2", "--out", str(out), "--quiet"],
                           capture_output=True, text=True, timeout=1200)
    assert again.returncode == 0, again.stderr
    assert "6 run, 0 reused" in again.stdout + again.stderr, again.stdout
    assert len(list((out / "trials").iterdir())) == 6


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="finds the workers through /proc (Linux)")
def test_a_pool_s_workers_end_with_a_study_killed_outright(tmp_path: Path) -> None:
    """They outlived a SIGKILLed study by 60 s or more; SIGKILL runs no clean-up, so each worker watches its
    parent and ends when it is gone."""
    p = subprocess.Popen([*TELEOP, "study", str(small_study(tmp_path)), "--workers", "2", "--out",
                          str(tmp_path / "out"), "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    workers = [a_busy_worker(p)]
    workers = sorted(set(workers + workers_of(p.pid)))
    p.kill()
    p.wait()
    t0 = time.monotonic()

    def alive() -> list[int]:
        return [w for w in workers if Path(f"/proc/{w}").exists()
                and Path(f"/proc/{w}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"]
    while alive() and time.monotonic() - t0 < 30:
        time.sleep(0.2)
    left = alive()
    log_case("a pool study SIGKILLed (the command only): its workers", [*p.args, "# SIGKILL"],
             "every worker gone within 30 s", f"{len(workers) - len(left)} of {len(workers)} gone after "
             f"{time.monotonic() - t0:.1f} s", "")
    for w in left:
        os.kill(w, signal.SIGKILL)
    assert not left, f"{left} still running 30 s after the study was killed"
