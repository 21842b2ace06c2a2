"""A worker keeps what it loaded (each FMU's checked model description, the FMUs' source digests, and the FMU
instances themselves, kept at the end of a trial instead of freed and reset when the next trial takes them:
``engine.instance_pool``) from trial to trial: a trial's record and trace are the same whether the worker ran no
trial before it or many, and whichever trials those were.

In process, on the test FMUs: a reused instance is the very same instance, and a parameter the trial before set
is back at its start value; an FMU that ended its run is reused and ends the next one the same way; an instance
that returned fmi2Fatal is neither reused nor freed; an FMU made elsewhere (C) is never kept; an instance whose
reset fails is not given (freed, or after fmi2Fatal left alone). As a process: what is kept is freed at exit,
newest first, and the process exits 0; a forked child does not take its parent's.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from engine_kit import STEP, built_fmu, kernel, make_execution  # noqa: F401
from orchestrator.core.structure import ComponentSpec, SystemStructure
from orchestrator.engine.fmu_component import FmuComponent
from orchestrator.engine.instance_pool import POOL, InstancePool, KeptInstance
from orchestrator.engine.observers import Recorder

ROOT = Path(__file__).resolve().parents[1]

WORKER = r'''
import dataclasses, hashlib, json, sys, tempfile
from pathlib import Path
from orchestrator.apps.paper import load_scenario
from orchestrator.apps.run import run_trial
from orchestrator.apps.study.model import load_study
from orchestrator.apps.study.trial import execute_trial, materialise
from orchestrator.engine.instance_pool import POOL, InstancePool, KeptInstance

sequence, out = sys.argv[1].split(","), Path(sys.argv[2])
study = load_study("scenarios/study-paper.yaml")
short = lambda spec: dataclasses.replace(spec, text=spec.text + "stop_time: 0.6\n")
first, other = study.combinations[0], study.combinations[-1]
named = {"A": short(study.practice_specs(first)[0]), "B": short(study.practice_specs(other)[0])}
others = [short(s) for s in study.practice_specs(other)]
got = []
for k, label in enumerate(sequence):
    if label == "O":                      # other subjects, combinations and seeds, only run
        execute_trial(others[sum(1 for x in sequence[:k] if x == "O") % len(others)])
        continue
    record = execute_trial(named[label])
    with tempfile.TemporaryDirectory() as tmp:
        run_trial(load_scenario(materialise(named[label], Path(tmp))), out / str(k), plot=False)
    summary = record["summary"]
    for timing in ("loop_seconds", "real_time_factor", "profile"):
        summary.pop(timing, None)
    got.append({"summary": summary, "trace_metrics": record["trace_metrics"],
                "trace": hashlib.sha256((out / str(k) / "trace.csv").read_bytes()).hexdigest()})
print(json.dumps({"trials": got, "taken": POOL.taken}, sort_keys=True))
'''


def worker(sequence: str, out: Path) -> dict:
    proc = subprocess.run([sys.executable, "-c", WORKER, sequence, str(out)], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.splitlines()[-1])


def test_a_trial_is_the_same_after_many_in_the_same_worker(tmp_path: Path) -> None:
    fresh, after_many = worker("A", tmp_path / "fresh"), worker("O," * 16 + "A", tmp_path / "after")
    summary = fresh["trials"][0]["summary"]
    assert summary["outcome"] == "timeout" and summary["steps"] == 600
    assert fresh["taken"] == 7                  # the record's trial, then the trace's on the same instances
    assert after_many["trials"] == fresh["trials"] and after_many["taken"] == 7 * 17


def test_trials_a_b_a_in_one_worker_give_a_twice_and_b_as_a_fresh_worker_does(tmp_path: Path) -> None:
    a, b = worker("A", tmp_path / "a")["trials"][0], worker("B", tmp_path / "b")["trials"][0]
    assert a["trace"] != b["trace"]
    aba = worker("A,B,A", tmp_path / "aba")
    assert aba["trials"] == [a, b, a]
    assert aba["taken"] == 7 * 5                # every trial but the first ran on the instances of the one before


# --- in process, on the test FMUs ----------------------------------------------------------------------------
TYPES_INPUTS = {"u": 0.0, "n": 0, "flag": False, "text": "x", "mode": 1}
"""Constants for the inputs a test leaves open (those the FMU has)."""


def run(component: FmuComponent, columns: list[str], kernel: str, steps: int = 4,
        parameters: dict[str, Any] | None = None, inputs: dict[str, Any] | None = None) -> tuple[Any, Recorder]:
    n = component.name
    inputs = {**{k: v for k, v in TYPES_INPUTS.items() if k in component.ports}, **(inputs or {})}
    s = SystemStructure("reuse", {n: ComponentSpec(n, "fmu", n, parameters=parameters or {}, inputs=inputs)},
                        [], [n], step=STEP, stop_time=steps * STEP, record_every=1)
    recorder = Recorder([(n, c) for c in columns])
    execution = make_execution(s, {n: component}, [recorder], kernel=kernel)
    recorder.prepare(execution)
    return execution.run(), recorder


def test_a_reused_instance_is_the_same_one_with_the_parameters_the_trial_before_set_back_at_their_start(kernel):
    path = built_fmu("Types")
    first = FmuComponent(f"gain-{kernel}", path)
    assert first.resets_as_new
    result, rec = run(first, ["y", "count"], kernel, parameters={"gain": 5.0, "offset": 1}, inputs={"u": 1.0})
    assert result.outcome == "timeout" and rec.column(f"{first.name}.y")[1:] == [5.125, 5.25, 5.375, 5.5]
    kept, taken = POOL.kept(), POOL.taken
    second = FmuComponent(first.name, path)
    result, rec = run(second, ["y", "count"], kernel, inputs={"u": 1.0})
    assert POOL.taken == taken + 1 and second._c.value == first._c.value     # the very same instance
    assert result.outcome == "timeout"
    assert rec.column(f"{second.name}.y")[1:] == [2.125, 2.25, 2.375, 2.5]    # gain back at 2.0
    assert rec.column(f"{second.name}.count") == [10, 11, 12, 13, 14]          # offset back at 10, steps from 0
    assert POOL.kept() == kept


def test_an_fmu_that_ended_its_run_is_reused_and_ends_the_next_one_the_same_way(kernel):
    path = built_fmu("Terminator")
    runs, taken = [], POOL.taken
    for _ in range(3):
        c = FmuComponent(f"ends-{kernel}", path)
        result, rec = run(c, ["y", "steps", "terminated"], kernel, steps=8, inputs={"u": 0.25})
        runs.append((result.outcome, result.stopped_by, result.end_time, rec.times,
                     [rec.column(f"{c.name}.{v}") for v in ("y", "steps", "terminated")], dict(c.fmi_message_counts)))
    assert runs[0][:3] == ("terminated", c.name, 0.5) and runs[1:] == [runs[0]] * 2 and POOL.taken == taken + 2


def test_an_instance_that_returned_fatal_is_neither_reused_nor_freed(kernel):
    path = built_fmu("Chatty")
    c = FmuComponent(f"fatal-{kernel}", path)
    result, _ = run(c, ["messages"], kernel, steps=6, inputs={"u": 0.0},
                    parameters={"fail_at": 0.25, "log_every": 0})
    assert result.outcome == "error" and c._fatal and c._fmu is None
    kept, taken = POOL.kept(), POOL.taken
    assert POOL.take(c._pool_key) is None
    again = FmuComponent(c.name, path)
    result, _ = run(again, ["messages"], kernel, steps=6, inputs={"u": 0.0}, parameters={"log_every": 0})
    assert result.outcome == "timeout" and POOL.taken == taken and again._c.value != c._c.value
    assert POOL.kept() == kept + 1                # the fresh one, which went well, is kept


def test_an_fmu_made_elsewhere_is_freed_not_kept(kernel):
    c = FmuComponent(f"c-made-{kernel}", built_fmu("Warner"))
    assert not c.resets_as_new
    kept = POOL.kept()
    result, _ = run(c, ["y"], kernel, inputs={"u": 1.0})
    assert result.outcome == "timeout" and POOL.kept() == kept and POOL.take(c._pool_key) is None


@pytest.mark.parametrize("status", [3, 4], ids=["Error", "Fatal"])
def test_an_instance_whose_reset_fails_is_not_given_and_one_that_was_fatal_is_left_alone(status):
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    path = built_fmu("Faulty")
    md = FmuComponent("f", path).md
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=f"f;fmi2Reset={status}@2")          # its first reset answers OK, its second not
    fmu.instantiate()
    pool = InstancePool()
    kept = KeptInstance(fmu, None, 0, fmu.dll, pool.number())
    pool.give("f", kept)
    assert pool.take("f") is kept and pool.taken == 1
    pool.give("f", kept)
    assert pool.take("f") is None and pool.kept() == 0 and pool.taken == 1
    assert pool.left == ([kept] if status == 4 else [])


EXIT = r'''
import atexit, json, os, sys

def report():                  # registered before the engine's exit handler, so it runs after it
    from orchestrator.engine.instance_pool import POOL, InstancePool, KeptInstance
    print(json.dumps({"freed": POOL.freed_at_exit, "kept": POOL.kept()}), flush=True)

atexit.register(report)
sys.path.insert(0, "tests")
from test_worker_reuse import run
from orchestrator.engine.fmu_component import FmuComponent
from orchestrator.engine.instance_pool import POOL, InstancePool, KeptInstance

for name in ("a", "b", "a", "b"):
    assert run(FmuComponent(name, sys.argv[1]), ["y"], "python", inputs={"u": 1.0})[0].outcome == "timeout"
assert POOL.kept() == 2 and POOL.taken == 2
child = os.fork()
if child == 0:                 # the parent's instances are not the child's: it makes its own
    ok = POOL.kept() == 0 and run(FmuComponent("a", sys.argv[1]), ["y"], "python")[0].outcome == "timeout"
    os._exit(0 if ok and POOL.taken == 2 and POOL.kept() == 1 else 3)
_, status = os.waitpid(child, 0)
print(json.dumps({"child": os.waitstatus_to_exitcode(status)}), flush=True)
'''


def test_kept_instances_are_freed_at_exit_newest_first_and_a_forked_child_makes_its_own(tmp_path: Path) -> None:
    path = built_fmu("Types")
    env = {**os.environ, "PYTHONMALLOC": "debug", "PYTHONPATH": str(ROOT / "tests" / "fmus")}
    proc = subprocess.run([sys.executable, "-c", EXIT, str(path)], cwd=ROOT, capture_output=True, text=True,
                          timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    assert lines[0] == {"child": 0}
    freed = lines[1]["freed"]
    assert len(freed) == 2 and freed == sorted(freed, reverse=True) and lines[1]["kept"] == 0


@pytest.fixture(autouse=True, scope="module")
def _no_leftovers() -> Any:
    yield
    POOL.free_all()            # this module's instances go now, not with the next module's tests
