"""A trial that an FMU crashes in ``teleop run``'s own process (no --isolate): before the process ends by
the signal, one line on stderr says which component was in which call at what simulation time, in the
words --isolate uses. Real processes, real signals: the Crash test FMU (tests/fmus/c/crash.c) writes
through a null pointer in fmi2DoStep; an adapter around it calls os.abort() in its advance."""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import built_test_fmu, first_line, log_case, native_hidden
from test_isolate import ENV, TELEOP, scenario, teleop

from orchestrator.engine import calls
from orchestrator.engine.kernel import crash, native_available

needs_native = pytest.mark.skipif(not native_available(), reason="the native extension is not built here "
                                  "(no C compiler at install): it is what writes the line")
KERNELS = [pytest.param("native", marks=needs_native), "python"]
LINE = re.compile(r"^teleop run: died \(signal (\w+)\) (.*?)(?: at t = ([-0-9.]+) s)?; mend: .*--isolate.*$",
                  re.MULTILINE)


@pytest.fixture()
def crash_fmu(tmp_path: Path) -> Path:
    return built_test_fmu("Crash", tmp_path / "fmus")


def died(r: subprocess.CompletedProcess, signum: int) -> tuple[str, str, str]:
    """(signal name, where, time) of the one crash line; the process ended by ``signum``."""
    line = next((line for line in r.stderr.splitlines() if "died (signal" in line), first_line(r.stderr))
    log_case(f"an FMU that {'segfaults' if signum == signal.SIGSEGV else 'aborts'} in teleop run's own process",
             r.args, -signum, r.returncode, line)
    assert r.returncode == -signum, (r.returncode, r.stderr)
    found = LINE.findall(r.stderr)
    assert len(found) == 1, r.stderr
    assert "Traceback" not in r.stderr and "Fatal Python error" not in r.stderr, r.stderr
    return found[0]


@pytest.mark.integration
@pytest.mark.parametrize("kernel", KERNELS)
def test_a_segfault_names_component_call_and_time_in_the_words_of_isolate(tmp_path: Path, crash_fmu: Path,
                                                                          kernel: str) -> None:
    path = scenario(tmp_path, crash_fmu, crash_at=0.5)
    out = tmp_path / "out"
    name, where, when = died(teleop("run", str(path), "--kernel", kernel, "--out", str(out), cwd=tmp_path),
                             signal.SIGSEGV)
    assert name == "SIGSEGV" and when == "0.500", (name, when)
    assert where.startswith("in component 'bad', its ") and "fmi2DoStep" in where, where
    assert not out.exists(), "the folder made for the trial is left empty: it is removed"
    isolated = teleop("run", str(path), "--kernel", kernel, "--isolate", "--out", str(out), cwd=tmp_path)
    assert isolated.returncode == 1
    assert f"died (signal SIGSEGV) {where} at t = 0.500 s;" in isolated.stderr, (where, isolated.stderr)


ABORTING = """
import os

from orchestrator.engine.fmu_component import FmuComponent


class Aborting(FmuComponent):
    '''The Crash FMU, whose advance aborts the process from t = 0.3 s (a failed assertion in C code).'''

    def __init__(self, name):
        super().__init__(name, {fmu!r})

    def bind(self, inputs, outputs):
        super().bind(inputs, outputs)
        advance = self.advance

        def aborting(time, step):
            if time >= 0.3 - 1e-9:
                os.abort()
            advance(time, step)
        self.advance = aborting
"""


@pytest.mark.integration
@pytest.mark.parametrize("kernel", KERNELS)
def test_an_abort_in_an_adapters_advance_is_named(tmp_path: Path, crash_fmu: Path, kernel: str) -> None:
    (tmp_path / "aborting.py").write_text(ABORTING.format(fmu=str(crash_fmu)), encoding="utf-8")
    path = tmp_path / "abort.yaml"
    path.write_text(f"""name: abort
step: 0.01
stop_time: 1.0
components:
  fine: {{fmu: {crash_fmu}}}
  bad: {{adapter: "aborting:Aborting"}}
connections:
  - fine.y -> bad.u
record: [bad.y]
""", encoding="utf-8")
    env = {**ENV, "PYTHONPATH": os.pathsep.join([str(tmp_path), *sys.path])}
    r = subprocess.run([*TELEOP, "run", str(path), "--allow-code", "--kernel", kernel, "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, cwd=tmp_path, env=env, timeout=300)
    name, where, when = died(r, signal.SIGABRT)
    assert (name, when) == ("SIGABRT", "0.300")
    assert where == "in component 'bad', its advance (fmi2SetReal, fmi2DoStep, fmi2GetReal)", where


@pytest.mark.integration
@needs_native
def test_python_faulthandler_still_runs_after_the_line(tmp_path: Path, crash_fmu: Path) -> None:
    path = scenario(tmp_path, crash_fmu, crash_at=0.2)
    r = subprocess.run([*TELEOP, "run", str(path), "--out", str(tmp_path / "o")], capture_output=True, text=True,
                       cwd=tmp_path, env={**ENV, "PYTHONFAULTHANDLER": "1"}, timeout=300)
    assert r.returncode == -signal.SIGSEGV, r.stderr
    ours, theirs = r.stderr.find("teleop run: died (signal SIGSEGV)"), r.stderr.find("Fatal Python error")
    assert 0 <= ours < theirs, r.stderr


@pytest.mark.integration
def test_a_run_that_does_not_crash_writes_the_bytes_of_an_unwatched_one(tmp_path: Path, crash_fmu: Path) -> None:
    """The noting changes nothing a trial computes: ``teleop run`` (watched) against ``run_trial`` (not)."""
    from orchestrator.apps.paper import load_scenario
    from orchestrator.apps.run import run_trial

    path = scenario(tmp_path, crash_fmu)
    for kernel in ("native", "python") if native_available() else ("python",):
        r = teleop("run", str(path), "--kernel", kernel, "--no-plot", "--out", str(tmp_path / kernel), cwd=tmp_path)
        assert r.returncode == 0, r.stderr
        assert calls.current() is None
        run_trial(load_scenario(path), tmp_path / f"{kernel}-unwatched", plot=False, kernel=kernel)
        assert (tmp_path / kernel / "trace.csv").read_bytes() == \
            (tmp_path / f"{kernel}-unwatched" / "trace.csv").read_bytes()


def test_without_the_extension_nothing_is_noted(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(crash, "_native", None)
    with crash.crash_report("teleop run: died") as record:
        assert record is None and calls.current() is None


@needs_native
def test_the_record_is_noted_only_while_watched() -> None:
    with crash.crash_report("teleop run: died") as record:
        assert record is not None and calls.current() is record
        record.name_components(["a", "b"])
        record.view[0], record.view[1], record.view[3], record.view[4] = 1, calls.CALLS.index("do_step"), 0.25, 1
        assert calls.where(record.view, record.names) == ("in component 'b', its do_step (fmi2DoStep)",
                                                          " at t = 0.250 s")
    assert calls.current() is None


@pytest.mark.integration
def test_without_the_extension_a_crash_ends_the_run_as_before(tmp_path: Path, crash_fmu: Path) -> None:
    """A fresh process where importing the extension fails, as on a machine without a C compiler: no line
    (no handler to write it), no traceback, the process ends by the signal."""
    hide = native_hidden(tmp_path)
    env = {**ENV, "PYTHONPATH": os.pathsep.join([str(hide), *sys.path])}
    path = scenario(tmp_path, crash_fmu, crash_at=0.5)
    r = subprocess.run([*TELEOP, "run", str(path), "--out", str(tmp_path / "o")], capture_output=True, text=True,
                       cwd=tmp_path, env=env, timeout=300)
    assert r.returncode == -signal.SIGSEGV, r.stderr
    assert "teleop run: died" not in r.stderr and "Traceback" not in r.stderr, r.stderr
