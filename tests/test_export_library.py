"""Our FMUs carry pythonfmu's export library built from its vendored sources with our patches where a C++
compiler is there, the released binary where not (fmus/export_library.py); summary.json says which. The
built library frees a slave after fmi2Fatal without releasing anything twice, and its interpreter state once
at exit (docs/pythonfmu-teardown.md)."""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from conftest import SCENARIOS

import testfmus
from fmus import export_library as el
from fmus.build import build_slave_fmu

pytestmark = pytest.mark.integration

SCENARIO = SCENARIOS / "position-fb-lisa-off.yaml"


def _binary(fmu: Path) -> bytes:
    with zipfile.ZipFile(fmu) as z:
        (name,) = [n for n in z.namelist() if n.startswith("binaries/linux64/") and n.endswith(".so")]
        return z.read(name)


def _marker(fmu: Path) -> str:
    with zipfile.ZipFile(fmu) as z:
        return z.read(el.MARKER).decode()


def _built() -> el.ExportLibrary:
    lib = el.export_library()
    if not lib.built:
        pytest.skip(f"this machine does not build the export library: {lib.note}")
    return lib


def _run(out: Path, env: dict[str, str]) -> dict:
    proc = subprocess.run([sys.executable, "-m", "orchestrator.ui.cli", "run", str(SCENARIO), "--out", str(out),
                           "--no-plot"], capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads((out / "summary.json").read_text())


def test_our_fmus_carry_the_built_library_where_a_compiler_exists(built_fmus: dict[str, Path],
                                                                  tmp_path: Path) -> None:
    lib = _built()
    released = el.released_library().path.read_bytes()
    for name, fmu in built_fmus.items():
        assert _binary(fmu) == lib.path.read_bytes() != released, name
        assert _marker(fmu).splitlines()[0] == "built (patched 0.7.0)", name
    summary = _run(tmp_path / "run", dict(os.environ))
    assert summary["fmu_export"] == "built (patched 0.7.0)"


def test_without_a_compiler_the_fmus_carry_the_released_one_and_the_summary_says_so(tmp_path: Path) -> None:
    env = {**os.environ, "CXX": "/bin/false", "TELEOP_FMU_CACHE": str(tmp_path / "fmus"),
           "TELEOP_EXPORT_CACHE": str(tmp_path / "export")}
    summary = _run(tmp_path / "run", env)
    assert summary["fmu_export"] == "released 0.7.0"
    released = el.released_library().path.read_bytes()
    fmus = sorted((tmp_path / "fmus").glob("*/*.fmu"))
    assert len(fmus) == len(summary["fmus"]) == 7
    for fmu in fmus:
        assert _binary(fmu) == released, fmu.name
        marker = _marker(fmu)
        assert marker.startswith("released 0.7.0\n") and "/bin/false does not answer --version" in marker
    assert not (tmp_path / "export").exists()         # nothing compiled, nothing tried


def test_a_failed_build_falls_back_to_the_released_library_once(tmp_path: Path,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    """A compiler that answers --version but cannot compile: the released binary, the failure kept in the
    cache and said in the note, and not tried again by the next process."""
    fake = tmp_path / "fake-c++"
    calls = tmp_path / "calls"
    fake.write_text(f'#!/bin/sh\nif [ "$1" = --version ]; then echo "fake c++ 1.0"; exit 0; fi\n'
                    f'echo compile >> {calls}; echo "fake: cannot compile" >&2; exit 3\n')
    fake.chmod(0o755)
    monkeypatch.setenv("CXX", str(fake))
    monkeypatch.setenv("TELEOP_EXPORT_CACHE", str(tmp_path / "export"))
    for _ in range(2):
        monkeypatch.setattr(el, "_chosen", {})      # a new process
        lib = el.export_library()
        assert lib.label == "released 0.7.0" and not lib.built
        assert "building the patched library failed" in lib.note and "build-failed.txt" in lib.note
    assert calls.read_text() == "compile\n"
    (failed,) = (tmp_path / "export").glob("*/build-failed.txt")
    assert "exited 3" in failed.read_text() and "fake: cannot compile" in failed.read_text()


def test_a_patch_that_does_not_apply_is_refused(tmp_path: Path) -> None:
    shutil.copytree(el.UPSTREAM / "src", tmp_path / "src")
    patch = (el.VENDOR / "percall.patch").read_text()
    el.apply_patch(tmp_path, patch)
    with pytest.raises(el.PatchError, match="PySlaveInstance.cpp: the hunk of line"):
        el.apply_patch(tmp_path, patch)                     # already applied: its old lines are gone


@pytest.mark.slow
def test_the_build_is_the_same_bytes_in_another_place(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    lib = _built()
    monkeypatch.setenv("TELEOP_EXPORT_CACHE", str(tmp_path / "elsewhere"))
    monkeypatch.setattr(el, "_chosen", {})
    again = el.export_library()
    assert again.path != lib.path and again.identity == lib.identity
    assert again.path.read_bytes() == lib.path.read_bytes()


# Instantiates the Chatty test FMU asking its step to raise (fmi2Fatal), then frees it, as some hosts do
# though FMI 2 forbids it; prints the references to the slave class held after the Fatal and after the free.
FATAL_THEN_FREE = r'''
import gc, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

path = sys.argv[1]
md = read_model_description(path)
refs = {v.name: v.valueReference for v in md.modelVariables}
unzipped = extract(path)
fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName="chatty")
fmu.instantiate()
fmu.setupExperiment(startTime=0.0)
fmu.enterInitializationMode()
fmu.setReal([refs["fail_at"]], [0.0])
fmu.exitInitializationMode()
module = open(f"{unzipped}/resources/slavemodule.txt").read().strip()
cls = sys.modules[module].Chatty
try:
    fmu.doStep(0.0, 1e-3)
except Exception as e:
    assert e.status == 4, e
gc.collect()                  # the instance's own cycles, which hold the class too
after_fatal = sys.getrefcount(cls)
fmu.freeInstance()
gc.collect()
print("refs", after_fatal, sys.getrefcount(cls))
'''


def _fatal_then_free(fmu: Path, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", FATAL_THEN_FREE, str(fmu)], capture_output=True, text=True,
                          cwd=cwd, timeout=300, env={**os.environ, "PYTHONMALLOC": "debug"})


def test_freeing_an_instance_after_fmi2fatal_releases_nothing_twice(tmp_path: Path) -> None:
    """With the teardown patch, fmi2FreeInstance after fmi2Fatal leaves the slave class's references as the
    Fatal left them; the released 0.7.0 library releases the class a second time (and its instance and log
    queue), which corrupts the host's heap: that case is not run, it would crash whatever ran next."""
    lib = el.export_library()
    if not lib.built:
        pytest.skip(f"the FMUs carry pythonfmu 0.7.0's released library, which releases the slave's objects a "
                    f"second time at fmi2FreeInstance after fmi2Fatal (docs/pythonfmu-teardown.md): {lib.note}")
    fmu = build_slave_fmu(testfmus.PYTHON_FMUS["Chatty"], tmp_path / "Chatty.fmu", export=lib)
    p = _fatal_then_free(fmu, tmp_path)
    assert p.returncode == 0, p.stderr[-3000:]
    after_fatal, after_free = map(int, p.stdout.split()[1:3])
    assert after_free == after_fatal, p.stdout


PLAIN_SLAVE = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class Plain(Fmi2Slave):
    """A pythonfmu slave without fmus.base, so without teleop's exit guard."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.0
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.y = current_time
        return True
'''

PLAIN_HOST = r'''
import sys
from fmpy import simulate_fmu
simulate_fmu(sys.argv[1], stop_time=0.05, step_size=1e-3)
'''


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed")
def test_the_built_library_releases_its_state_once_at_exit_without_the_guard(tmp_path: Path) -> None:
    """memcheck sees no access to freed memory in the library at exit, for a slave without the exit guard
    (fmus/exit_guard.py): the patched library itself releases its interpreter state once."""
    lib = _built()
    script = tmp_path / "plain.py"
    script.write_text(PLAIN_SLAVE)
    fmu = build_slave_fmu(script, tmp_path / "Plain.fmu", export=lib)
    p = subprocess.run(["valgrind", "--num-callers=8", sys.executable, "-c", PLAIN_HOST, str(fmu)],
                       capture_output=True, text=True, errors="replace", cwd=tmp_path, timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    blocks = re.split(r"\n==\d+== ?\n", p.stderr)
    in_fmu = [b for b in blocks if re.search(r"==\d+== (Invalid|Use of uninit|Conditional jump)", b)
              and ("/binaries/linux64/" in b or "finalizePythonInterpreter" in b)]
    assert not in_fmu, "\n\n".join(in_fmu)[:4000]
