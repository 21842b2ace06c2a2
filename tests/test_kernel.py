"""The native stepping kernel against the Python kernel: the same trace bytes, the same summary.

Every case runs one scenario with each kernel in this process and compares trace.csv byte for
byte and summary.json but for wall-clock figures. Without a C compiler at install time the
native kernel is not built: those tests are skipped (saying so), and the fallback is tested with
the extension hidden.
"""
from __future__ import annotations

import ctypes
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT, SCENARIOS, native_hidden
from orchestrator.engine import kernel as K

needs_native = pytest.mark.skipif(not K.native_available(),
                                  reason="the native kernel is not built (no C compiler or Python headers at "
                                         "install time): only the Python kernel runs here")

SHIPPED = [f"{t}-{m}-lisa-{lisa}.yaml" for t in ("position", "velocity") for m in ("fb", "ff") for lisa in ("off", "on")]
WALL_CLOCK = {"loop_seconds", "real_time_factor", "kernel", "profile"}


def run_both(scenario_path: Path, tmp_path: Path, master: str | None = None, allow_code: bool = False,
             **kwargs) -> dict[str, dict]:
    from orchestrator.apps.paper import load_scenario
    from orchestrator.apps.run import run_trial

    out = {}
    for kernel in ("python", "native"):
        folder = tmp_path / kernel
        trial = run_trial(load_scenario(scenario_path, master=master, allow_code=allow_code), folder, plot=False, kernel=kernel, **kwargs)
        summary = json.loads((folder / "summary.json").read_text())
        assert summary["kernel"] == kernel
        out[kernel] = {"trace": (folder / "trace.csv").read_bytes(),
                       "summary": {k: v for k, v in summary.items() if k not in WALL_CLOCK}, "trial": trial}
    return out


def assert_same(runs: dict[str, dict]) -> None:
    assert runs["native"]["trace"] == runs["python"]["trace"]
    assert runs["native"]["summary"] == runs["python"]["summary"]


@pytest.mark.integration
@needs_native
@pytest.mark.parametrize("name", [SHIPPED[0], pytest.param(SHIPPED[1:], marks=pytest.mark.slow)], ids=["first", "rest"])
def test_shipped_scenarios_give_the_same_bytes(tmp_path, name):
    for n in [name] if isinstance(name, str) else name:
        runs = run_both(SCENARIOS / n, tmp_path / n)
        assert_same(runs)
        assert runs["native"]["summary"]["outcome"] == "completed"


@pytest.mark.integration
@needs_native
@pytest.mark.parametrize("name", ["position-fb-lisa-off.yaml", pytest.param("velocity-ff-lisa-on.yaml",
                                                                          marks=pytest.mark.slow)])
def test_jacobi_gives_the_same_bytes(tmp_path, name):
    assert_same(run_both(SCENARIOS / name, tmp_path, master="jacobi"))


@pytest.mark.integration
@needs_native
@pytest.mark.parametrize("master", ["gauss-seidel", "jacobi"])
def test_decimation_gives_the_same_bytes(tmp_path, master):
    path = tmp_path / "decimated.yaml"
    path.write_text(f"extends: {SCENARIOS / 'position-fb-lisa-on.yaml'}\n"
                    "components: {pilot: {every: 2}, task: {every: 5}, lisa: {every: 3}}\n")
    assert_same(run_both(path, tmp_path, master=master))


@pytest.mark.integration
@needs_native
def test_an_adapter_with_list_buffers_takes_its_turn(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(Path(__file__).parent))
    path = tmp_path / "adapter.yaml"
    path.write_text(f"extends: {SCENARIOS / 'position-fb-lisa-on.yaml'}\n"
                    "components: {lisa: {adapter: 'lisa_model_adapter:LisaModelAdapter'}}\n")
    runs = run_both(path, tmp_path, allow_code=True)
    assert_same(runs)
    assert runs["native"]["summary"]["components"]["lisa"]["implementation"] == "adapter:lisa-model"
    assert "advance_us" in runs["native"]["trial"].summary["profile"]["components"]["lisa"]


@pytest.mark.integration
@needs_native
@pytest.mark.parametrize("fmu, param, outcome", [("faulty_robot_fmu.py", "fail_at", "error"),
                                                  ("discarding_robot_fmu.py", "discard_at", "terminated")])
def test_a_failing_fmu_ends_the_run_alike(tmp_path, fmu, param, outcome):
    """A doStep that raises is an error; one that returns False (pythonfmu: fmi2Discard, and fmi2Terminated
    true) ends the simulation: the component's own check decides, for both kernels alike."""
    from fmus.build import build_slave_fmu

    built = build_slave_fmu(Path(__file__).parent / "data" / fmu, tmp_path / "Robot.fmu")
    path = tmp_path / "faulty.yaml"
    path.write_text(f"extends: {SCENARIOS / 'position-fb-lisa-off.yaml'}\n"
                    f"components:\n  robot: {{fmu: {built}, parameters: {{{param}: 1.5}}}}\n")
    runs = run_both(path, tmp_path)
    assert_same(runs)
    summary = runs["native"]["summary"]
    assert summary["outcome"] == outcome
    if outcome == "error":
        error = summary["error"]
        assert error["component"] == "robot" and error["call"] == "fmi2DoStep" and error["time"] == pytest.approx(1.5)
    else:
        assert summary["stopped_by"] == "robot" and summary["sim_time"] == pytest.approx(1.5)


class _StopAt:
    """An observer that stays Python (no native_plan): the kernel calls it at every observation tick."""

    def __init__(self, at: float) -> None:
        self.at, self.seen = at, 0

    def start(self, execution) -> None:
        pass

    def observe(self, tick: int, time: float):
        self.seen += 1
        return "timeout" if time >= self.at else None

    def finish(self, outcome, tick, time) -> None:
        pass


@pytest.mark.integration
@needs_native
@pytest.mark.parametrize("first", [False, True], ids=["last", "first"])
def test_python_observers_see_every_observation_tick_in_their_place(tmp_path, first):
    from orchestrator.apps.paper import load_scenario
    from orchestrator.apps.run import run_trial

    observers = {k: _StopAt(2.0) for k in ("python", "native")}
    traces = {}
    for kernel, obs in observers.items():
        if first:      # before the recorder (where a Ctrl-C stop may stand)
            trial = _run_with_first_observer(load_scenario(SCENARIOS / SHIPPED[0]), tmp_path / kernel, kernel, obs)
        else:
            trial = run_trial(load_scenario(SCENARIOS / SHIPPED[0]), tmp_path / kernel, plot=False, kernel=kernel,
                              observers=[obs])
        assert trial.summary["outcome"] == "timeout" and trial.summary["steps"] == 2000
        assert trial.summary["stopped_by"] is None
        traces[kernel] = (tmp_path / kernel / "trace.csv").read_bytes()
    assert traces["native"] == traces["python"]
    assert observers["native"].seen == observers["python"].seen == 401


def _run_with_first_observer(scenario, out: Path, kernel: str, first):
    """A trial with ``first`` ahead of the recorder in the execution's observers."""
    from orchestrator.apps.run import TrialResult
    from orchestrator.engine.assemble import prepare_components
    from orchestrator.engine.algorithm import FixedStepAlgorithm
    from orchestrator.engine.execution import Execution
    from orchestrator.engine.observers import Recorder, StopConditions
    from orchestrator.formats.results import write_trace

    s = scenario.structure
    components = prepare_components(scenario)
    recorder, stops = Recorder(s.record), StopConditions(s.stop)
    execution = Execution(s, components, [first, recorder, stops], kernel=kernel,
                          algorithm=FixedStepAlgorithm(s, components))
    recorder.prepare(execution)
    result = execution.run()
    out.mkdir(parents=True)
    write_trace(out / "trace.csv", recorder)
    assert result.extra["kernel"] == kernel
    return TrialResult({"outcome": result.outcome, "steps": result.steps, "stopped_by": None}, recorder, result, out,
                       components)


@pytest.mark.integration
@needs_native
def test_a_full_record_buffer_is_emptied_and_the_run_goes_on(tmp_path, monkeypatch):
    from orchestrator.engine.execution import Execution

    original = Execution.__init__

    def small_buffer(self, *args, **kwargs):
        original(self, *args, **kwargs)
        self.record_capacity = 7
    monkeypatch.setattr(Execution, "__init__", small_buffer)
    assert_same(run_both(SCENARIOS / SHIPPED[0], tmp_path))


@pytest.mark.integration
@needs_native
def test_both_kernels_time_every_component(tmp_path):
    runs = run_both(SCENARIOS / SHIPPED[0], tmp_path)
    for kernel in ("python", "native"):
        profile = runs[kernel]["trial"].summary["profile"]
        assert set(profile["components"]) == {"pilot", "human", "lisa", "forceplate", "robot", "mapping", "task"}
        robot = profile["components"]["robot"]
        assert 300 < robot["calls_sampled"] < 560   # one step in 20 of 8490, at random
        assert {"set_us", "do_step_us", "get_us"} <= set(robot)
    assert "kernel_seconds" in runs["native"]["trial"].summary["profile"]
    assert_same(runs)


class _CountingPacer:
    def __init__(self) -> None:
        self.calls: list = []

    def start(self, step: float) -> None:
        self.calls.append(("start", step))

    def wait(self, tick: int) -> None:
        self.calls.append(tick)

    def stop(self) -> None:
        self.calls.append("stop")


@pytest.mark.integration
@needs_native
def test_the_pacer_waits_before_every_step(tmp_path):
    from orchestrator.apps.paper import load_scenario
    from orchestrator.apps.run import run_trial

    pacers = {k: _CountingPacer() for k in ("python", "native")}
    for kernel, pacer in pacers.items():
        run_trial(load_scenario(SCENARIOS / SHIPPED[0], overrides=["task.hold=0.5"]), tmp_path / kernel, plot=False,
                  pacer=pacer, kernel=kernel)
    assert pacers["native"].calls == pacers["python"].calls
    assert pacers["native"].calls[1:4] == [0, 1, 2]
    assert (tmp_path / "native" / "trace.csv").read_bytes() == (tmp_path / "python" / "trace.csv").read_bytes()


# --- statuses: the kernel reports, the component's check decides -------------------------------------------
_SET = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t,
                        ctypes.POINTER(ctypes.c_double))
_STEP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)


def _fake_fmu(status_at: dict[int, int]):
    """A Component whose 'FMI functions' are ctypes callbacks: y = number of steps; doStep returns the status
    given for its call number (else fmi2OK)."""
    from orchestrator.core.component import PortSpec
    from orchestrator.engine.fast_path import NativeHandle
    from orchestrator.engine.fmu_component import FmuComponent

    class Fake(FmuComponent):
        def __init__(self) -> None:     # no FMU file: only what the step needs
            self.name, self.ports = "fake", {"y": PortSpec("y", "output", "Real")}
            self.n, self.checked = 0, []
            self._time = ctypes.c_double(0.0)

        def setup(self, start_time, step_size): self.h = step_size
        def set_parameters(self, values): pass
        def enter_initialization(self): pass
        def exit_initialization(self): pass
        def get_values(self, names): return [float(self.n)]
        def set_values(self, names, values): pass
        def terminate(self): pass
        def close(self): pass
        def reader(self, names): return lambda: [float(self.n)]
        def push_inputs(self): pass
        def do_step(self, time, step_size): pass
        def pull_outputs(self): self._cb[1](None, self.vr_out, 1, self.buf_out)
        def native_reads(self, names): return None

        def bind(self, inputs, outputs):
            self.vr_out = (ctypes.c_uint * 1)(0)
            self.buf_out = (ctypes.c_double * 1)()
            self.outputs = memoryview(self.buf_out).cast("B").cast("d")
            self.inputs = []

            def step(c, t, h, flag):
                self.n += 1
                return status_at.get(self.n, 0)

            def get(c, vrs, n, values):
                values[0] = float(self.n)
                return 0
            self._cb = (_STEP(step), _SET(get))

        def _status(self, status, call):
            self.checked.append((self.n, status, call))
            if status >= 2:
                from orchestrator.core.component import ComponentError
                raise ComponentError(self.name, call, self._time.value, f"status {status}")

        def advance(self, time, step_size):   # the Python kernel's turn: the same callbacks, the same check
            self._time.value = time
            status = self._cb[0](None, time, step_size, 1)
            if status:
                self._status(status, "fmi2DoStep")
            self._cb[1](None, self.vr_out, 1, self.buf_out)

        def native_handle(self):
            addr = lambda f: ctypes.cast(f, ctypes.c_void_p).value
            return NativeHandle(0, addr(self._cb[0]), addr(self._cb[1]), 0, (ctypes.c_uint * 0)(), (ctypes.c_double * 0)(),
                                self.vr_out, self.buf_out, self._time, self.h, False, self._status)

    return Fake()


@needs_native
@pytest.mark.parametrize("status, outcome", [(1, "timeout"), (2, "error"), (3, "error")])
def test_a_status_is_decided_by_the_components_check_in_both_kernels(status, outcome):
    from orchestrator.core.structure import ComponentSpec, SystemStructure
    from orchestrator.engine.algorithm import FixedStepAlgorithm
    from orchestrator.engine.execution import Execution
    from orchestrator.engine.observers import Recorder

    results = {}
    for kernel in ("python", "native"):
        fake = _fake_fmu({7: status})
        s = SystemStructure("fake", {"fake": ComponentSpec("fake", "fmu", "test")}, [], ["fake"], step=0.1, stop_time=1.0,
                            record=[("fake", "y")], record_every=2)
        recorder = Recorder(s.record)
        execution = Execution(s, {"fake": fake}, [recorder], kernel=kernel,
                              algorithm=FixedStepAlgorithm(s, {"fake": fake}))
        recorder.prepare(execution)
        result = execution.run()
        results[kernel] = (result.outcome, result.steps, recorder.times, list(recorder.values), fake.checked)
        assert result.outcome == outcome and fake.checked == [(7, status, "fmi2DoStep")]
        if status == 1:
            assert result.steps == 10 and fake.n == 10     # a Warning goes on
        else:
            assert result.steps == 6 and result.error.call == "fmi2DoStep"
    assert results["native"] == results["python"]


# --- without the extension --------------------------------------------------------------------------------
def test_without_the_extension_the_python_kernel_is_the_default(monkeypatch):
    monkeypatch.setattr(K, "_native", None)
    assert K.default_kernel() == "python" and K.resolve_kernel(None) == "python"
    with pytest.raises(K.KernelError, match="not built"):
        K.resolve_kernel("native")


@pytest.mark.integration
def test_a_run_with_the_extension_hidden_runs_the_python_kernel(tmp_path):
    """A fresh process where importing the extension fails, as on a machine without a C compiler."""
    hide = native_hidden(tmp_path)
    env = {**os.environ, "PYTHONPATH": f"{hide}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    out = tmp_path / "run"
    cli = [sys.executable, "-m", "orchestrator.ui.cli", "run", str(SCENARIOS / SHIPPED[0]), "--out", str(out),
           "--no-plot", "--set", "task.hold=0.5"]
    done = subprocess.run(cli, env=env, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert json.loads((out / "summary.json").read_text())["kernel"] == "python"
    refused = subprocess.run([*cli[:-2], "--kernel", "native", "--out", str(tmp_path / "refused")], env=env, cwd=ROOT,
                             capture_output=True, text=True, timeout=300)
    assert refused.returncode == 2 and "not built" in refused.stderr


@pytest.mark.integration
def test_teleop_run_profile_prints_the_table_and_summary_keeps_it(tmp_path):
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "orchestrator.ui.cli", "run", str(SCENARIOS / SHIPPED[0]), "--out",
                           str(out), "--no-plot", "--set", "task.hold=0.5", "--profile"], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[1].split()[:4] == ["component", "set", "us", "doStep"]
    assert {line.split()[0] for line in lines[2:9]} == {"pilot", "human", "lisa", "forceplate", "robot", "mapping",
                                                         "task"}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["kernel"] == K.default_kernel()
    assert summary["profile"]["every"] == K.PROFILE_EVERY and summary["profile"]["loop_cpu_seconds"] > 0


@pytest.mark.integration
@pytest.mark.parametrize("kernel", [pytest.param("native", marks=needs_native), "python"])
def test_ctrl_c_ends_a_paced_run_as_interrupted_with_either_kernel(tmp_path, kernel, built_fmus):
    """The Ctrl-C observer is called at every observation tick from C as from Python."""
    import signal
    import time

    # The signal must land while the run steps: after loading and initialising (a few seconds, more on a loaded
    # machine), before the paced run's 8.5 s end. A signal that came during start-up (exit 130, no summary) is
    # tried again later; that is the start-up's behaviour, not what this test is about.
    for attempt, wait in enumerate((4.0, 7.0, 10.0)):
        out = tmp_path / f"run{attempt}"
        run = subprocess.Popen([sys.executable, "-m", "orchestrator.ui.cli", "run", str(SCENARIOS / SHIPPED[0]),
                                "--out", str(out), "--no-plot", "--realtime", "--no-display", "--display-feed", "none",
                                "--kernel", kernel], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
        time.sleep(wait)
        run.send_signal(signal.SIGINT)
        _, err = run.communicate(timeout=60)
        done = json.loads((out / "summary.json").read_text()) if (out / "summary.json").exists() else None
        if run.returncode == 130 and (done is None or done["steps"] == 0):
            continue
        break
    assert run.returncode == 130, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "interrupted" and summary["kernel"] == kernel
    assert 0 < summary["steps"] < 8490
