"""The smoke study run serially, on a process pool, on a Dask cluster of two worker processes, and killed
partway then resumed: the same trials.csv every time, and no finished trial run twice."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import zipfile
from pathlib import Path

import pytest
from conftest import ROOT, SCENARIOS, kill_study_when, study_command

from orchestrator.apps.study.cluster import loopback_cluster
from orchestrator.apps.study.executors import StudyRunError
from orchestrator.apps.study.model import StudyError, load_study
from orchestrator.apps.study.runner import run_study
from orchestrator.apps.study.store import DIGEST, read_journal, record_digest

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.timeout(900)]

SMOKE = SCENARIOS / "study-smoke.yaml"
OUTPUTS = ("trials.csv", "combinations.csv", "practice.csv", "report.md", "fig7a_completion_time.png",
           "fig7b_normalized.png", "fig7c_tilt.png", "fig7d_force.png", "fig8_gains.png")


@pytest.fixture(scope="module")
def serial(tmp_path_factory, built_fmus) -> Path:
    out = tmp_path_factory.mktemp("study") / "serial"
    run = run_study(load_study(SMOKE), out, workers=1, progress=False)
    assert (run.ran, run.reused, run.total) == (20, 0, 20)
    return out


def records(out: Path) -> dict[str, dict]:
    return {p.stem: json.loads(p.read_text()) for p in (out / "trials").glob("*.json")}


def test_serial_run_writes_every_output(serial):
    for name in OUTPUTS:
        assert (serial / name).stat().st_size > 0, name
    lines = (serial / "trials.csv").read_text().splitlines()
    assert len(lines) == 1 + 20
    assert lines[0].startswith("trial,subject,style,lisa,mapping,test,phase,gain,index,target_distance,"
                               "target_speed,outcome,completion_time,max_tilt_deg,max_normalized_lisa_force")
    assert len((serial / "combinations.csv").read_text().splitlines()) == 1 + 4
    report = (serial / "report.md").read_text()
    assert "## The paper's findings" in report and "![gains](fig8_gains.png)" in report
    pids = {r["execution"]["pid"] for r in records(serial).values()}    # one worker process, not this one
    assert len(pids) == 1 and os.getpid() not in pids


def test_pool_gives_the_same_bytes(serial, tmp_path):
    run = run_study(load_study(SMOKE), tmp_path / "pool", workers=2, progress=False)
    assert run.ran == 20
    for name in ("trials.csv", "combinations.csv", "practice.csv", "report.md"):
        assert (tmp_path / "pool" / name).read_bytes() == (serial / name).read_bytes(), name
    pids = {r["execution"]["pid"] for r in records(tmp_path / "pool").values()}
    assert len(pids) == 2 and os.getpid() not in pids


def test_dask_cluster_of_two_worker_processes_gives_the_same_bytes(serial, tmp_path):
    with loopback_cluster(2) as address:
        assert address.startswith("tcp://127.0.0.1:")
        run = run_study(load_study(SMOKE), tmp_path / "dask", scheduler=address, progress=False)
    assert run.ran == 20 and run.executor == f"dask {address}"
    for name in ("trials.csv", "combinations.csv", "practice.csv", "report.md"):
        assert (tmp_path / "dask" / name).read_bytes() == (serial / name).read_bytes(), name
    pids = {r["execution"]["pid"] for r in records(tmp_path / "dask").values()}
    assert len(pids) == 2 and os.getpid() not in pids


def _study_cmd(out: Path, *extra: str) -> list[str]:
    return study_command(SMOKE, out, *extra)


def test_killed_partway_and_resumed(serial, tmp_path):
    out = tmp_path / "killed"
    kill_study_when(_study_cmd(out, "--workers", "2"), lambda: len(list((out / "trials").glob("*.json"))) >= 5)
    before = {p.name: p.read_bytes() for p in (out / "trials").glob("*.json")}
    assert 5 <= len(before) < 20
    assert not (out / "trials.csv").exists()
    killed_events = len(read_journal(out))

    p = subprocess.run(_study_cmd(out, "--workers", "2"), cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert f"({20 - len(before)} run, {len(before)} reused" in p.stdout

    # identical again
    assert (out / "trials.csv").read_bytes() == (serial / "trials.csv").read_bytes()
    assert (out / "combinations.csv").read_bytes() == (serial / "combinations.csv").read_bytes()
    # no finished trial ran twice: its record is untouched (same run nonce, pid, times) ...
    for name, data in before.items():
        assert (out / "trials" / name).read_bytes() == data, name
    # ... the resumed run never submitted it, and every trial finished exactly once over both runs
    resumed = read_journal(out)[killed_events:]
    assert resumed[0]["event"] == "start" and resumed[0]["stored"] == len(before)
    submitted = [e["key"] for e in resumed if e["event"] == "submitted"]
    assert not set(submitted) & {Path(n).stem for n in before}
    assert len(submitted) == 20 - len(before)
    finished = [e["key"] for e in read_journal(out) if e["event"] == "finished"]
    assert sorted(finished) == sorted(records(out))
    nonces = [e["nonce"] for e in read_journal(out) if e["event"] == "finished"]
    assert sorted(nonces) == sorted(r["execution"]["nonce"] for r in records(out).values())


def test_a_finished_study_runs_nothing_again(serial, tmp_path):
    out = tmp_path / "again"
    shutil.copytree(serial, out)
    for name in OUTPUTS:
        (out / name).unlink()
    run = run_study(load_study(SMOKE), out, workers=2, progress=False)
    assert (run.ran, run.reused) == (0, 20)
    assert (out / "trials.csv").read_bytes() == (serial / "trials.csv").read_bytes()
    assert (out / "report.md").read_bytes() == (serial / "report.md").read_bytes()


def test_results_of_another_study_or_other_fmus_are_refused(serial, tmp_path):
    out = tmp_path / "other"
    shutil.copytree(serial, out)
    # a subject changed since the trials ran
    changed = tmp_path / "study-smoke.yaml"
    changed.write_text(SMOKE.read_text().replace("human_mass: 75.0", "human_mass: 76.0").replace(
        '"{test}-{mapping}-lisa-{lisa}.yaml"', f'"{SCENARIOS}/{{test}}-{{mapping}}-lisa-{{lisa}}.yaml"'))
    with pytest.raises(StudyError, match="this trial's scenario has changed since it ran"):
        run_study(load_study(changed), out, workers=1, progress=False)
    # a record made with another build of an FMU
    path = next((out / "trials").glob("s4-*.json"))
    record = json.loads(path.read_text())
    record["summary"]["fmus"]["pilot"] = "0" * 64
    record[DIGEST] = record_digest(record)       # as that build stored it: whole, only not of this machine
    path.write_text(json.dumps(record))
    with pytest.raises(StudyError, match="made by other FMUs or code: .*component 'pilot' on FMU Pilot"):
        run_study(load_study(SMOKE), out, workers=1, progress=False)
    # a record made by other trial code (e.g. another version of the master or the metrics)
    record["summary"]["fmus"]["pilot"] = json.loads((serial / "trials" / path.name).read_text())["summary"]["fmus"][
        "pilot"]
    record["code_sha256"] = "f" * 64
    record[DIGEST] = record_digest(record)
    path.write_text(json.dumps(record))
    with pytest.raises(StudyError, match="made by other FMUs or code: .*other teleop-cosim trial code"):
        run_study(load_study(SMOKE), out, workers=1, progress=False)


def test_a_worker_with_other_fmu_builds_fails_loudly(built_fmus, tmp_path):
    # The worker's cache holds a Pilot.fmu that runs but is not this machine's build.
    other = tmp_path / "other-cache"
    shutil.copytree(built_fmus["Pilot"].parents[1], other)
    pilot = other / built_fmus["Pilot"].parent.name / "Pilot.fmu"
    with zipfile.ZipFile(pilot, "a") as z:
        z.writestr("documentation/extra.txt", "not the same bytes")
    study = load_study(SMOKE).subset([4], trials=1, practice_trials=1)
    with loopback_cluster(1, env={"TELEOP_FMU_CACHE": str(other)}) as address:
        with pytest.raises(StudyRunError, match=r"component 'pilot' on FMU Pilot with sha256 .* but this "
                                                r"machine's build is"):
            run_study(study, tmp_path / "mismatch", scheduler=address, progress=False)
    assert not list((tmp_path / "mismatch" / "trials").glob("*.json"))
