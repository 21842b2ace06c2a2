"""`teleop fmu-env`: what a host that is not a Python program must set, shown with a real C++ host.

The host is ecos's own ``ecos`` program (C++, bundled with ecospy). It runs the
exported system with exactly what ``teleop fmu-env`` prints, and fails without
each part: no preloaded libpython and the pythonfmu binaries cannot start
Python; no PYTHONHOME and the embedded Python takes the standard library of
whatever ``python3`` the PATH shows it; no PYTHONPATH and an FMU cannot import
a package that lives only where this Python finds it.
"""
from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from conftest import SCENARIOS
from foreign_hosts import ecos_binaries, in_subprocess

from orchestrator.apps.paper import load_scenario
from orchestrator.formats.ssp import PARAMETER_SET, export_ssp

pytestmark = pytest.mark.integration
BIN = Path(sys.executable).parent
ENV_VARS = ("LD_PRELOAD", "PYTHONHOME", "PYTHONPATH")


def clean_env(**extra: str) -> dict[str, str]:
    """This process's environment without what fmu-env is about (so each test sets exactly that)."""
    env = {k: v for k, v in os.environ.items() if k not in ENV_VARS}
    env["PATH"] = f"{BIN}{os.pathsep}{env.get('PATH', '')}"
    env.update(extra)
    return env


def fmu_env(*args: str, env: dict[str, str] | None = None) -> dict:
    proc = subprocess.run([str(BIN / "teleop"), "fmu-env", "--json", *args], capture_output=True, text=True,
                          env=env or clean_env())
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def ecos(path: Path, cwd: Path, stop: float, env: dict[str, str], *extra: str) -> subprocess.CompletedProcess:
    """ecos's C++ program: run an .ssp or .fmu, write <name>.csv in ``cwd``."""
    program = ecos_binaries()["ecos"]
    # ecos_binaries put PyPI's libtbb on LD_LIBRARY_PATH (and an unzip shim on PATH, where the machine has
    # none) in this process: whether an earlier test already did decides nothing, ``env`` gets them too.
    env = dict(env)
    for var in ("LD_LIBRARY_PATH", "PATH"):
        have = env.get(var, "").split(os.pathsep)
        added = [p for p in os.environ.get(var, "").split(os.pathsep) if p and p not in have]
        if added:
            env[var] = os.pathsep.join(added + [p for p in have if p])
    cmd = [str(program), "simulate", "--path", str(path), "--stepSize", "0.001",
           "--stopTime", repr(stop), "--noParallel", "-l", "warn", *extra]
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, env=env, timeout=300)


@pytest.fixture(scope="module")
def pfb_ssp(tmp_path_factory: pytest.TempPathFactory, built_fmus: dict[str, Path]) -> Path:
    out = tmp_path_factory.mktemp("fmu-env") / "pfb.ssp"
    export_ssp(load_scenario(SCENARIOS / "position-fb-lisa-off.yaml"), out)
    return out


def test_fmu_env_names_this_pythons_libpython_and_home(built_fmus: dict[str, Path]) -> None:
    env = fmu_env()
    lib = Path(env["variables"]["LD_PRELOAD"])
    assert lib.is_file() and lib.name.startswith(f"libpython{sys.version_info[0]}.{sys.version_info[1]}")
    assert env["variables"]["PYTHONHOME"] == sys.base_prefix
    # our FMUs import only the standard library and the packages they carry
    assert "PYTHONPATH" not in env["variables"] and env["missing"] == []
    assert {"fmus", "pythonfmu"} <= set(env["bundled"])
    shell = subprocess.run(["bash", "-c", 'eval "$(teleop fmu-env)"; printf "%s|%s" "$LD_PRELOAD" "$PYTHONHOME"'],
                           capture_output=True, text=True, env=clean_env())
    assert shell.stdout == f"{lib}|{sys.base_prefix}", shell.stderr


def test_a_cpp_host_runs_the_exported_system_with_that_environment(pfb_ssp: Path, tmp_path: Path) -> None:
    variables = fmu_env(str(pfb_ssp))["variables"]
    run = ecos(pfb_ssp, tmp_path, 0.6, clean_env(**variables), "--parameterSet", PARAMETER_SET)
    assert run.returncode == 0, run.stdout + run.stderr
    with open(tmp_path / "pfb.csv") as f:
        rows = list(csv.reader(f, skipinitialspace=True))
    header, rows = rows[0], rows[1:]
    assert len(rows) >= 500
    names = ["robot.x", "mapping.cop_cmd", "human.com", "lisa.back_x_measured", "forceplate.cop_x_measured"]
    teleop = in_subprocess("teleop", pfb_ssp, 500, names, master="jacobi")
    for name in names:
        column = header.index(name.replace(".", "::") + "[REAL]")
        got = {int(r[0]): float(r[column]) for r in rows}
        for k in (1, 100, 500):              # ecos writes 6 decimals
            assert abs(got[k] - teleop.rows[name][k - 1]) <= 5.01e-7, (name, k)
    without = ecos(pfb_ssp, tmp_path, 0.01, clean_env(PYTHONHOME=variables["PYTHONHOME"]))
    assert without.returncode != 0        # no libpython: the FMU binaries cannot start Python


def test_pythonhome_is_needed_when_the_path_shows_another_python(pfb_ssp: Path, tmp_path: Path) -> None:
    # A python3 first on PATH whose prefix holds another (here: an empty) standard library.
    fake = tmp_path / "other-python"
    (fake / "bin").mkdir(parents=True)
    (fake / "lib" / f"python{sys.version_info[0]}.{sys.version_info[1]}").mkdir(parents=True)
    (fake / "lib" / f"python{sys.version_info[0]}.{sys.version_info[1]}" / "os.py").write_text("")
    (fake / "bin" / "python3").write_text("#!/bin/sh\n")
    (fake / "bin" / "python3").chmod(0o755)
    variables = fmu_env()["variables"]
    env = clean_env(**variables)
    env["PATH"] = f"{fake / 'bin'}{os.pathsep}{env['PATH']}"
    assert ecos(pfb_ssp, tmp_path, 0.01, env, "--parameterSet", PARAMETER_SET).returncode == 0
    del env["PYTHONHOME"]
    failed = ecos(pfb_ssp, tmp_path, 0.01, env, "--parameterSet", PARAMETER_SET)
    assert failed.returncode != 0 and "encodings" in failed.stdout + failed.stderr


def test_pythonpath_for_a_package_an_fmu_imports(tmp_path: Path) -> None:
    """An FMU made elsewhere that imports a package installed only where this Python looks."""
    site = tmp_path / "site"
    (site / "gainlib").mkdir(parents=True)
    (site / "gainlib" / "__init__.py").write_text("def gain(t):\n    return 2.0 * t\n")
    src = tmp_path / "src"
    src.mkdir()
    (src / "ramp.py").write_text(textwrap.dedent("""\
        from pythonfmu import Fmi2Causality, Fmi2Slave, Real
        import gainlib

        class Ramp(Fmi2Slave):
            description = "y = gainlib.gain(t)"

            def __init__(self, **kwargs):
                super().__init__(**kwargs)
                self.y = 0.0
                self.register_variable(Real("y", causality=Fmi2Causality.output, description="2 t"))

            def do_step(self, t, dt):
                self.y = gainlib.gain(t + dt)
                return True
        """))
    with_site = clean_env(PYTHONPATH=str(site))
    build = subprocess.run([str(BIN / "pythonfmu"), "build", "-f", str(src / "ramp.py"), "-d", str(tmp_path)],
                           capture_output=True, text=True, env=with_site)
    assert build.returncode == 0, build.stdout + build.stderr
    fmu = tmp_path / "Ramp.fmu"
    env = fmu_env(str(fmu), env=with_site)
    assert env["imports"] == {"gainlib": str(site)} and env["variables"]["PYTHONPATH"] == str(site)
    run = ecos(fmu, tmp_path, 0.01, clean_env(**env["variables"]))
    assert run.returncode == 0, run.stdout + run.stderr
    with open(tmp_path / "Ramp.csv") as f:
        last = list(csv.reader(f, skipinitialspace=True))[-1]
    assert float(last[1]) > 0 and abs(float(last[-1]) - 2 * float(last[1])) < 1e-6     # y = 2 t
    no_path = {k: v for k, v in env["variables"].items() if k != "PYTHONPATH"}
    assert ecos(fmu, tmp_path, 0.01, clean_env(**no_path)).returncode != 0   # the FMU cannot import gainlib
