"""``teleop regress`` runs its trials contained: a scenario whose FMU crashes or hangs is that scenario's
failed line (component, call, signal or timeout), the others still run and compare, and a regression
that nothing disturbs prints and stores the bytes of one run in the command's own process. Real
processes and the Crash test FMU (tests/fmus/c/crash.c)."""
from __future__ import annotations

import json
import time
from pathlib import Path

import pytest
from conftest import built_test_fmu, first_line, log_case
from test_isolate import scenario, teleop

from orchestrator.apps.regress import format_table, regress

pytestmark = pytest.mark.integration


@pytest.fixture()
def crash_fmu(tmp_path: Path) -> Path:
    return built_test_fmu("Crash", tmp_path / "fmus")


def named(path: Path, name: str) -> Path:
    """The scenario file with another name (regress keys baselines and lines by it)."""
    renamed = path.with_name(f"{name}.yaml")
    renamed.write_text(path.read_text(encoding="utf-8").replace("name: crash", f"name: {name}"), encoding="utf-8")
    return renamed


def test_a_crash_and_a_hang_fail_their_lines_and_the_others_compare(tmp_path: Path, crash_fmu: Path) -> None:
    fine = named(scenario(tmp_path, crash_fmu), "fine")
    crashing = named(scenario(tmp_path, crash_fmu, crash_at=0.5), "crashing")
    hanging = named(scenario(tmp_path, crash_fmu, hang_at=0.3), "hanging")
    baselines = tmp_path / "baselines"
    made = teleop("regress", "--update", str(fine), "--baseline", str(baselines), "--out", str(tmp_path / "u"),
                  cwd=tmp_path)
    assert made.returncode == 0, made.stdout + made.stderr
    t0 = time.monotonic()
    r = teleop("regress", str(crashing), str(hanging), str(fine), "--baseline", str(baselines), "--trial-timeout", "2",
               "--out", str(tmp_path / "out"), cwd=tmp_path)
    lines = r.stdout.splitlines()
    log_case("regress: one scenario's FMU segfaults, one hangs, one is fine", r.args, 1, r.returncode,
             " | ".join(line for line in lines if line.startswith(("crashing ", "hanging ", "fine "))))
    assert r.returncode == 1, r.stdout + r.stderr
    assert time.monotonic() - t0 < 200, "the hang was cut at the trial timeout, not waited out"
    assert "Traceback" not in r.stderr
    lines = r.stdout.splitlines()
    crash_at = next(i for i, line in enumerate(lines) if line.startswith("crashing "))
    assert lines[crash_at].split()[1] == "error"
    assert "died (signal SIGSEGV) in component 'bad'" in lines[crash_at + 1], r.stdout
    assert "fmi2DoStep" in lines[crash_at + 1] and "t = 0.500 s" in lines[crash_at + 1]
    assert "in a fresh process" in lines[crash_at + 1], "it ran once more before it was called an error"
    hang_at = next(i for i, line in enumerate(lines) if line.startswith("hanging "))
    assert lines[hang_at].split()[1] == "error"
    assert "no answer in component 'bad'" in lines[hang_at + 1] and "t = 0.300 s" in lines[hang_at + 1], r.stdout
    assert "(the trial timeout)" in lines[hang_at + 1]
    assert next(line for line in lines if line.startswith("fine ")).split()[1] == "identical", r.stdout
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["passed"] is False
    assert [(x["scenario"], x["status"]) for x in report["results"]] == [
        ("crashing", "error"), ("hanging", "error"), ("fine", "identical")]


def test_a_regression_nothing_disturbs_has_the_bytes_of_one_run_in_process(tmp_path: Path, crash_fmu: Path) -> None:
    paths = [named(scenario(tmp_path, crash_fmu), "one"), named(scenario(tmp_path, crash_fmu, stop_time=0.5), "two")]
    baselines = tmp_path / "baselines"
    regress(paths, baselines, tmp_path / "u", True, contained=False)
    ran = {}
    for contained in (True, False):
        out = tmp_path / f"contained-{contained}"
        results = regress(paths, baselines, out, False, contained=contained)
        ran[contained] = (format_table(results), (out / "report.json").read_bytes(),
                          [(out / p.stem / "trace.csv").read_bytes() for p in paths])
    assert ran[True] == ran[False]
    assert ran[True][0].count("identical") == 2


def test_a_trial_timeout_that_is_no_wall_time_is_refused(tmp_path: Path) -> None:
    r = teleop("regress", "--trial-timeout", "0", cwd=tmp_path, timeout=60)
    log_case("regress --trial-timeout 0", r.args, 2, r.returncode, first_line(r.stderr))
    assert r.returncode == 2 and "--trial-timeout" in r.stderr, r.stderr
