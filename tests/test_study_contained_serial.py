"""A serial study (``--workers 1``) contains a trial whose FMU crashes: the trial runs in a worker process of
the study's, the Crash test FMU (tests/fmus/c/crash.c) segfaults in its doStep there, the trial runs once
more in a fresh worker, crashes again and is an error row that is not stored; the other trials are those
of an undisturbed study, byte for byte, and a resume runs only the crashed trial. Real processes, a real
segfault; one subject, one combination, four trials."""
from __future__ import annotations

import csv
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT, built_test_fmu, log_case
from test_isolate_study import small_study

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.timeout(900)]

CRASHED = "s3-lisa-off-fb-velocity-test-01"
"""The trial given a component that crashes: a measured one, so the practice and the gain do not change."""
OUTPUTS = ("trials.csv", "combinations.csv", "practice.csv", "report.md")

DRIVER = """
import dataclasses, sys
from pathlib import Path
from orchestrator.apps.study.model import Study, load_study
from orchestrator.apps.study.runner import run_study

study_file, out, crash_fmu, keys, scheduler = sys.argv[1:]
hurt = dict(k.partition("@")[::2] for k in keys.split(","))      # trial key -> "hang" or "" (a crash)
trial_spec = Study.trial_spec

def with_crash(self, combo, phase, gain, index):
    # The study itself, a trial of it given one more component: a Crash FMU that segfaults at t = 0.5 s, or
    # (KEY@hang) one whose doStep never returns from t = 0.3 s.
    spec = trial_spec(self, combo, phase, gain, index)
    if spec.key not in hurt:
        return spec
    bad = "hang_at: 0.3" if hurt[spec.key] == "hang" else "crash_at: 0.5"
    return dataclasses.replace(spec, text=spec.text + (
        f"components:\\n  crash: {{fmu: {crash_fmu}, parameters: {{{bad}}}}}\\n"
        "order: [pilot, human, lisa, forceplate, robot, mapping, task, crash]\\n"))

Study.trial_spec = with_crash
run = run_study(load_study(Path(study_file)).subset([3]), Path(out), progress=False,
                **({"scheduler": scheduler} if scheduler != "-" else {"workers": 1}))
print(f"ran {run.ran} reused {run.reused} failures {run.failures} on {run.executor}")
"""


def drive(study: Path, out: Path, crash_fmu: Path, crashed: str = "-", scheduler: str = "-",
          timeout: float = 600, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """The study in a process of its own (a crash that is not contained ends that process, not the tests);
    ``crashed``: the trial keys given a crashing component, comma-separated (KEY@hang: a hanging one)."""
    return subprocess.run([sys.executable, "-c", DRIVER, str(study), str(out), str(crash_fmu), crashed, scheduler],
                          cwd=ROOT, capture_output=True, text=True, timeout=timeout, env={**os.environ, **(env or {})})


def rows(out: Path) -> dict[str, dict[str, str]]:
    return {r["trial"]: r for r in csv.DictReader(io.StringIO((out / "trials.csv").read_text()))}


def journal(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "journal.jsonl").read_text().splitlines()]


@pytest.fixture(scope="module")
def clean(tmp_path_factory: pytest.TempPathFactory, built_fmus) -> tuple[Path, Path, Path]:
    """The study file, the Crash FMU, and the study's folder run with no crash."""
    folder = tmp_path_factory.mktemp("contained")
    study, crash_fmu = small_study(folder, measured=2), built_test_fmu("Crash", folder / "fmus")
    done = drive(study, folder / "clean", crash_fmu)
    assert done.returncode == 0, done.stderr
    assert "ran 4 reused 0" in done.stdout, done.stdout
    return study, crash_fmu, folder / "clean"


def check_contained(out: Path, reference: Path, reason: str) -> list[dict]:
    """The crashed trial is an error row, not stored, twice contained; every other row and stored record is
    the undisturbed study's. Returns the journal's contained entries of the crashed trial (on Dask a trial
    waiting on the worker that died is given up too when that happens twice: it then runs again, and its row is
    still the undisturbed one)."""
    got, want = rows(out), rows(reference)
    others = [key for key in want if key != CRASHED]
    log_case(f"a study whose trial {CRASHED} has an FMU that crashes ({reason})", f"run_study {out.name}",
             "that trial an error row, contained twice, not stored; every other row the clean run's",
             f"{got.get(CRASHED, {}).get('outcome')} row; {sum(e['event'] == 'contained' and e['key'] == CRASHED for e in journal(out))} "
             f"contained; {sum(got.get(k) == want[k] for k in others)} of {len(others)} other rows identical", "")
    assert got.keys() == want.keys()
    assert got[CRASHED]["outcome"] == "error"
    for key in want:
        if key != CRASHED:
            assert got[key] == want[key], key
    assert (out / "practice.csv").read_bytes() == (reference / "practice.csv").read_bytes()
    stored = sorted(p.name for p in (out / "trials").glob("*.json"))
    assert stored == sorted(p.name for p in (reference / "trials").glob("*.json") if p.stem != CRASHED)
    contained = [e for e in journal(out) if e["event"] == "contained" and e["key"] == CRASHED]
    assert len(contained) == 2 and {e["reason"] for e in contained} == {reason}, contained
    return contained


def test_a_segfaulting_trial_of_a_serial_study_is_an_error_row_and_a_resume_runs_it_again(clean, tmp_path):
    study, crash_fmu, reference = clean
    out = tmp_path / "hurt"
    hurt = drive(study, out, crash_fmu, crashed=CRASHED)
    assert hurt.returncode == 0, hurt.stderr
    assert "Traceback" not in hurt.stderr
    assert "ran 4 reused 0 failures" in hurt.stdout and "on serial" in hurt.stdout, hurt.stdout
    contained = check_contained(out, reference, "signal SIGSEGV")
    assert sum(e["event"] == "contained" for e in journal(out)) == 2, "no other trial was touched"
    assert all("component 'crash'" in e["message"] and "fmi2DoStep" in e["message"] and "t = 0.500 s"
               in e["message"] for e in contained), contained
    resumed = drive(study, out, crash_fmu)                       # the crash gone: only that trial runs
    assert resumed.returncode == 0, resumed.stderr
    assert "ran 1 reused 3" in resumed.stdout, resumed.stdout
    for name in OUTPUTS:
        assert (out / name).read_bytes() == (reference / name).read_bytes(), name


HUNG = "s3-lisa-off-fb-velocity-test-02"
"""The trial given a component whose doStep never returns (the other measured one)."""


def test_a_study_with_a_segfaulting_and_a_hanging_trial_records_both_and_the_rest_is_the_clean_run(clean, tmp_path):
    """The closing note's study: one trial's FMU segfaults, another's hangs (no progress for the trial timeout);
    both are error rows, each contained twice (the retry in a fresh worker), neither stored; every other row,
    stored record and practice.csv is the undisturbed study's, and a resume runs those two only, to its bytes."""
    study, crash_fmu, reference = clean
    out = tmp_path / "hurt"
    hurt = drive(study, out, crash_fmu, crashed=f"{CRASHED},{HUNG}@hang", env={"TELEOP_TRIAL_TIMEOUT_S": "10"})
    got, want = rows(out), rows(reference)
    contained = [e for e in journal(out) if e["event"] == "contained"]
    others = [k for k in want if k not in (CRASHED, HUNG)]
    log_case("a study with a trial whose FMU segfaults and one whose FMU hangs", "run_study (serial), "
             "TELEOP_TRIAL_TIMEOUT_S=10", "both error rows (SIGSEGV, timeout), twice contained, not stored; "
             "the rest byte-identical to a clean run",
             f"{got.get(CRASHED, {}).get('outcome')}, {got.get(HUNG, {}).get('outcome')} rows; contained: "
             f"{', '.join(sorted(e['reason'] for e in contained))}; {sum(got.get(k) == want[k] for k in others)} "
             f"of {len(others)} other rows identical", hurt.stdout.strip())
    assert hurt.returncode == 0, hurt.stderr
    assert "Traceback" not in hurt.stderr
    assert got.keys() == want.keys()
    assert got[CRASHED]["outcome"] == got[HUNG]["outcome"] == "error"
    assert all(got[k] == want[k] for k in others), others
    assert (out / "practice.csv").read_bytes() == (reference / "practice.csv").read_bytes()
    assert sorted((e["key"], e["reason"]) for e in contained) == [(CRASHED, "signal SIGSEGV")] * 2 + \
        [(HUNG, "timeout")] * 2, contained
    assert any("component 'crash'" in e["message"] and "t = 0.300 s" in e["message"] for e in contained
               if e["key"] == HUNG), contained
    stored = sorted(p.name for p in (out / "trials").glob("*.json"))
    assert stored == sorted(p.name for p in (reference / "trials").glob("*.json") if p.stem not in (CRASHED, HUNG))
    resumed = drive(study, out, crash_fmu)                       # both mended: only those two run
    assert resumed.returncode == 0, resumed.stderr
    assert "ran 2 reused 2" in resumed.stdout, resumed.stdout
    same = [name for name in OUTPUTS if (out / name).read_bytes() == (reference / name).read_bytes()]
    log_case("the same study resumed without the faults", "run_study (serial), resume",
             "2 run, 2 reused; every output byte-identical to the clean run", f"{resumed.stdout.strip()}; "
             f"identical: {', '.join(same)}", "")
    assert same == list(OUTPUTS)
