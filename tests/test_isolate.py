"""A trial that crashes or hangs is contained: ``teleop run --isolate`` (and ``--trial-timeout``) with
the Crash test FMU of tests/fmus/c/crash.c, a real segfault and a real endless doStep, in real processes."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import built_test_fmu, first_line, log_case

TELEOP = [sys.executable, "-m", "orchestrator.ui.cli"]
ENV = {**os.environ, "TELEOP_TRACEBACK": ""}


def scenario(folder: Path, fmu: Path, stop_time: float = 1.0, **bad: float) -> Path:
    """Two Crash FMUs in a chain; ``bad`` gets ``bad``'s parameters (crash_at, hang_at)."""
    parameters = ", ".join(f"{k}: {v}" for k, v in bad.items())
    path = folder / f"crash-{len(list(folder.glob('*.yaml')))}.yaml"
    path.write_text(f"""name: crash
step: 0.01
stop_time: {stop_time}
record_every: 1
components:
  fine: {{fmu: {fmu}}}
  bad: {{fmu: {fmu}, parameters: {{{parameters}}}}}
connections:
  - fine.y -> bad.u
record: [bad.y]
""", encoding="utf-8")
    return path


def teleop(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([*TELEOP, *args], capture_output=True, text=True, cwd=cwd, env=ENV, timeout=timeout)


@pytest.fixture()
def crash_fmu(tmp_path: Path) -> Path:
    return built_test_fmu("Crash", tmp_path / "fmus")


def test_a_segfault_in_do_step_is_reported_with_its_component_call_and_time(tmp_path: Path, crash_fmu: Path) -> None:
    path = scenario(tmp_path, crash_fmu, crash_at=0.5)
    out = tmp_path / "out"
    r = teleop("run", str(path), "--isolate", "--out", str(out), cwd=tmp_path)
    log_case("an FMU that segfaults in doStep, run --isolate", r.args, 1, r.returncode, first_line(r.stderr))
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr
    assert "died (signal SIGSEGV)" in r.stderr and "component 'bad'" in r.stderr, r.stderr
    assert "fmi2DoStep" in r.stderr and "t = 0.500 s" in r.stderr, r.stderr
    assert not out.exists(), "a trial that died leaves no folder"


def test_without_a_crash_the_isolated_trial_writes_the_same_bytes(tmp_path: Path, crash_fmu: Path) -> None:
    path = scenario(tmp_path, crash_fmu)
    here = teleop("run", str(path), "--out", str(tmp_path / "here"), "--no-plot", cwd=tmp_path)
    there = teleop("run", str(path), "--isolate", "--out", str(tmp_path / "there"), "--no-plot", cwd=tmp_path)
    assert here.returncode == there.returncode == 0, (here.stderr, there.stderr)
    assert (tmp_path / "here" / "trace.csv").read_bytes() == (tmp_path / "there" / "trace.csv").read_bytes()
    assert json.loads((tmp_path / "there" / "summary.json").read_text())["steps"] == 100


def test_a_hung_do_step_ends_at_the_trial_timeout(tmp_path: Path, crash_fmu: Path) -> None:
    path = scenario(tmp_path, crash_fmu, hang_at=0.3)
    t0 = time.monotonic()
    r = teleop("run", str(path), "--trial-timeout", "2", "--out", str(tmp_path / "out"), cwd=tmp_path)
    log_case("an FMU that never returns from doStep, run --trial-timeout 2", r.args, 1, r.returncode,
             f"{first_line(r.stderr)} [after {time.monotonic() - t0:.0f} s]")
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr
    assert "no answer in component 'bad'" in r.stderr and "t = 0.300 s" in r.stderr, r.stderr
    assert "for 2 s (the trial timeout)" in r.stderr
    assert time.monotonic() - t0 < 200, "the hang was cut, not waited out"


def wait_for(path: Path, timeout: float = 120) -> None:
    t0 = time.monotonic()
    while not path.exists():
        assert time.monotonic() - t0 < timeout, f"{path} never appeared"
        time.sleep(0.1)


def test_two_interrupts_end_a_trial_stuck_in_an_fmu(tmp_path: Path, crash_fmu: Path) -> None:
    path = scenario(tmp_path, crash_fmu, hang_at=0.3)
    out = tmp_path / "out"
    p = subprocess.Popen([*TELEOP, "run", str(path), "--isolate", "--out", str(out)], cwd=tmp_path, env=ENV,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for(out)                      # made just before the trial's process starts
    time.sleep(10)                     # its 30 steps before the hang take a fraction of a second
    p.send_signal(signal.SIGINT)
    time.sleep(3)
    assert p.poll() is None, "the FMU never returns: one interrupt cannot end the trial"
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    log_case("two Ctrl-C into a run stuck in an FMU's doStep", [*p.args, "# SIGINT, 3 s, SIGINT"], 130, p.returncode,
             first_line(err))
    assert p.returncode == 130, err
    assert "twice" in err and "Traceback" not in err, err


def test_one_interrupt_ends_an_isolated_trial_with_its_trace(tmp_path: Path, crash_fmu: Path) -> None:
    path = scenario(tmp_path, crash_fmu, stop_time=1e6)
    out = tmp_path / "out"
    p = subprocess.Popen([*TELEOP, "run", str(path), "--isolate", "--no-plot", "--out", str(out)], cwd=tmp_path,
                         env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for(out)
    time.sleep(8)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    log_case("one Ctrl-C into an isolated run", [*p.args, "# SIGINT after 8 s"], 130, p.returncode, first_line(err))
    assert p.returncode == 130, err
    assert json.loads((out / "summary.json").read_text())["outcome"] == "interrupted"
    assert (out / "trace.csv").stat().st_size > 0


@pytest.mark.parametrize("value", ["0", "-1", "inf", "nan", "soon"])
def test_a_trial_timeout_that_is_no_wall_time_is_refused(tmp_path: Path, value: str) -> None:
    r = teleop("run", "anything.yaml", "--trial-timeout", value, cwd=tmp_path, timeout=60)
    log_case(f"run --trial-timeout {value}", r.args, 2, r.returncode, first_line(r.stderr))
    assert r.returncode == 2 and "--trial-timeout" in r.stderr, r.stderr


def wide(crash_fmu: Path, folder: Path, outputs: int = 100_000) -> Path:
    """A scenario of one FMU with ``outputs`` more outputs: the Crash FMU's y declared again under as many names
    (aliases, valueReference 1), all recorded (the scenario records nothing, so every output is)."""
    import re
    import sys as _sys

    _sys.path.insert(0, str(Path(__file__).parent / "fmus"))
    import testfmus

    def edit(name: str, data: bytes) -> bytes:
        if name != "modelDescription.xml":
            return data
        text = data.decode()
        first = len(re.findall("<ScalarVariable ", text)) + 1
        extra = "".join(f'    <ScalarVariable name="w{i}" valueReference="1" causality="output" variability='
                        f'"continuous" initial="calculated"><Real/></ScalarVariable>\n' for i in range(outputs))
        known = "".join(f'      <Unknown index="{first + i}" dependencies="1"/>\n' for i in range(outputs))
        text = text.replace("  </ModelVariables>", extra + "  </ModelVariables>")
        return text.replace("    </Outputs>", known + "    </Outputs>").replace(
            "    </InitialUnknowns>", known + "    </InitialUnknowns>").encode()

    fmu = testfmus.edited_zip(crash_fmu, folder / "Wide.fmu", edit)
    path = folder / "wide.yaml"
    path.write_text(f"name: wide\nstep: 0.01\nstop_time: 0.1\ncomponents:\n  w: {{fmu: {fmu}}}\n", encoding="utf-8")
    return path


def test_an_fmu_of_100000_outputs_is_set_up_and_run_and_a_sigterm_in_its_setup_ends_it(tmp_path: Path,
                                                                                      crash_fmu: Path) -> None:
    """Setup was quadratic in an FMU's outputs: with 100000, no first step in 300 s (nor in 600), and a SIGTERM
    during that setup waited for it. Now linear: the run ends well inside the timeout, and so does a SIGTERM."""
    path = wide(crash_fmu, tmp_path)
    t0 = time.monotonic()
    try:
        r = teleop("run", str(path), "--no-plot", "--out", str(tmp_path / "out"), cwd=tmp_path, timeout=240)
    except subprocess.TimeoutExpired:
        r = subprocess.CompletedProcess([*TELEOP, "run", str(path)], "no answer", "", "no answer in 240 s")
    log_case("an FMU of 100000 outputs, all recorded: teleop run", r.args, 0, r.returncode,
             f"{first_line(r.stdout + r.stderr)} [after {time.monotonic() - t0:.0f} s]")
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["steps"] == 10
    header = (tmp_path / "out" / "trace.csv").read_text().split("\n", 1)[0]
    assert header.count(",") == 100_001, "time, w.y and the 100000 aliases"
    p = subprocess.Popen([*TELEOP, "run", str(path), "--no-plot", "--out", str(tmp_path / "term")], cwd=tmp_path,
                         env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(3)                      # loading the 24 MB model description: inside the setup
    t0 = time.monotonic()
    p.send_signal(signal.SIGTERM)
    try:
        _, err = p.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        p.kill()
        _, err = p.communicate()
    log_case("SIGTERM during the setup of that FMU of 100000 outputs", [*p.args, "# SIGTERM after 3 s"], 130, p.returncode,
             f"{first_line(err)} [after {time.monotonic() - t0:.0f} s]")
    assert p.returncode == 130, err
    assert "Traceback" not in err
