"""Practising like a person on real FMUs (small slices of the smoke study): paired sections, the gain search beyond the
grid, resuming in the middle of it; and a default study's outputs as before."""
from __future__ import annotations

import csv
import json
import shutil
import subprocess
from pathlib import Path

import pytest
from conftest import ROOT, SCENARIOS, kill_study_when, study_command

from orchestrator.apps.study.model import StudyError, load_study
from orchestrator.apps.study.runner import run_study
from orchestrator.apps.study.store import DIGEST, record_digest

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.timeout(600)]

SMOKE = (SCENARIOS / "study-smoke.yaml").read_text().replace(
    '"{test}-{mapping}-lisa-{lisa}.yaml"', f'"{SCENARIOS}/{{test}}-{{mapping}}-lisa-{{lisa}}.yaml"')
GRID = "    ff: [1.5, 6]\n"
EXTEND = "    ff: [1.5, 3]\n  extend: {factor: 2, max_steps: 2, max_trials: 2}\n"
"""Subject 3 (HGST) on FF [1.5, 3] chooses 3, then 6 (round 1), then keeps 6 over 12 (round 2): two rounds."""
OUTPUTS = ("trials.csv", "practice.csv", "combinations.csv", "report.md")


def study_file(tmp_path: Path, name: str, *changes: tuple[str, str]) -> Path:
    text = SMOKE
    for old, new in changes:
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return path


def rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


# --- paired sections -------------------------------------------------------------------------------------
PAIRED = (("lisa: [off]", "lisa: [off, on]"), ("mappings: [fb, ff]", "mappings: [ff]\npairing: sections"))


@pytest.fixture(scope="module")
def paired(tmp_path_factory, built_fmus) -> tuple[Path, Path]:
    tmp = tmp_path_factory.mktemp("paired")
    path = study_file(tmp, "paired", *PAIRED)
    out = tmp / "out"
    run = run_study(load_study(path).subset([4]), out, workers=1, progress=False)
    assert run.ran == 2 * (2 + 3)
    return path, out


def test_paired_trials_meet_the_same_targets_and_noise(paired):
    _, out = paired
    trials = rows(out / "trials.csv")
    assert all("-paired-" in r["trial"] for r in trials)
    for phase in ("practice", "test"):
        off = {(r["gain"] if phase == "practice" else "", r["index"]): r for r in trials
               if r["phase"] == phase and r["lisa"] == "off"}
        on = {(r["gain"] if phase == "practice" else "", r["index"]): r for r in trials
              if r["phase"] == phase and r["lisa"] == "on"}
        assert off.keys() == on.keys() and off
        for k in off:
            assert (off[k]["seed"], off[k]["target_distance"], off[k]["target_speed"]) == (
                on[k]["seed"], on[k]["target_distance"], on[k]["target_speed"])
    tests = [r for r in trials if r["phase"] == "test" and r["lisa"] == "off"]
    assert len({r["seed"] for r in tests}) == 3 and len({r["target_distance"] for r in tests}) == 3
    pairs = rows(out / "paired.csv")
    assert len(pairs) == 3 and all(p["same_target"] == "True" for p in pairs)
    summary = rows(out / "paired_summary.csv")
    assert len(summary) == 1 and summary[0]["pairs"] == "3"
    report = (out / "report.md").read_text()
    assert "## Paired sections: LISA on - off, trial by trial" in report and "'paired', mapping" in report
    for p, t in zip(pairs, (r for r in trials if r["phase"] == "test" and r["lisa"] == "on")):
        off_t = next(r for r in tests if r["index"] == t["index"])
        if p["completion_time_diff"]:
            assert float(p["completion_time_diff"]) == float(t["completion_time"]) - float(off_t["completion_time"])


def test_a_folder_of_the_other_pairing_is_refused(paired, tmp_path):
    path, out = paired
    unpaired = study_file(tmp_path, "unpaired", PAIRED[0], ("mappings: [fb, ff]", "mappings: [ff]"))
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    with pytest.raises(StudyError, match=r"a trial of a paired study \(`pairing: sections`.*but this study file is "
                                         r"unpaired: give `pairing: sections` to resume it"):
        run_study(load_study(unpaired).subset([4]), copy, workers=1, progress=False)
    # and an unpaired trial in the folder of a paired study (its record renamed as the unpaired study names it)
    other = tmp_path / "other" / "trials"
    other.mkdir(parents=True)
    source = next((out / "trials").glob("s4-lisa-on-ff-velocity-paired-test-01.json"))
    record = json.loads(source.read_text())
    record["key"] = record["key"].replace("-paired", "")
    record[DIGEST] = record_digest(record)          # as an unpaired study would have stored it
    (other / f"{record['key']}.json").write_text(json.dumps(record))
    with pytest.raises(StudyError, match="a trial of an unpaired study .* says `pairing: sections`: remove that line"):
        run_study(load_study(path).subset([4]), other.parent, workers=1, progress=False)
    assert not (other.parent / "trials.csv").exists()


# --- the gain search beyond the grid -------------------------------------------------------------------
@pytest.fixture(scope="module")
def extended(tmp_path_factory, built_fmus) -> tuple[Path, Path]:
    tmp = tmp_path_factory.mktemp("extended")
    path = study_file(tmp, "extended", (GRID, EXTEND))
    out = tmp / "out"
    run_study(load_study(path).subset([3]), out, workers=1, progress=False)
    return path, out


def test_the_search_extends_from_a_grid_end_and_stops_at_the_budget(extended):
    path, out = extended
    practice = rows(out / "practice.csv")
    assert list(practice[0])[-1] == "round"
    study = load_study(path)
    for mapping in ("fb", "ff"):
        mine = [r for r in practice if r["mapping"] == mapping]
        grid = study.practice_gains[mapping]
        assert [float(r["gain"]) for r in mine if r["round"] == "0"] == grid
        beyond = [r for r in mine if r["round"] != "0"]
        # a two-gain grid: the choice is always at an end, so the search always went outward ...
        assert beyond, mine
        # ... one gain a round, on the grid's seeds (one trial each), at most 2 extra trials
        assert sum(int(r["trials"]) for r in beyond) <= 2 and [r["round"] for r in beyond] == sorted(
            r["round"] for r in beyond)
        for r in beyond:
            g = float(r["gain"])
            assert g in (max(grid) * 2, max(grid) * 4, min(grid) / 2, min(grid) / 4)
    trials = rows(out / "trials.csv")
    seeds = {r["seed"] for r in trials if r["phase"] == "practice" and r["mapping"] == "ff"}
    assert len(seeds) == 1                                       # every gain met the same target and noise
    assert max(int(r["round"]) for r in practice) == 2, "the resume tests want a search of two rounds"
    report = (out / "report.md").read_text()
    assert "### The gain search beyond the grid" in report and "on the same practice seeds" in report
    chosen = {r["mapping"]: r for r in practice if r["chosen"] == "True"}
    for mapping, r in chosen.items():
        gains = sorted(float(x["gain"]) for x in practice if x["mapping"] == mapping)
        if float(r["gain"]) in (gains[0], gains[-1]):              # still at an end: the budget stopped it
            assert "budget ran out" in report


def test_a_pool_gives_the_same_bytes_with_the_search(extended, tmp_path):
    path, reference = extended
    run = run_study(load_study(path).subset([3]), tmp_path / "pool", workers=2, progress=False)
    assert run.ran == run.total == len(rows(reference / "trials.csv"))
    for name in OUTPUTS:
        assert (tmp_path / "pool" / name).read_bytes() == (reference / name).read_bytes(), name


def cut_and_resume(path: Path, reference: Path, tmp: Path, keep: int) -> Path:
    """A folder holding the reference run's first ``keep`` finished trials (as a kill after them leaves it),
    run again: what it writes."""
    out = tmp / f"cut{keep}"
    (out / "trials").mkdir(parents=True)
    finished = [json.loads(line)["key"] for line in (reference / "journal.jsonl").read_text().splitlines()
                if json.loads(line)["event"] == "finished"]
    for key in finished[:keep]:
        shutil.copy(reference / "trials" / f"{key}.json", out / "trials")
    run = run_study(load_study(path).subset([3]), out, workers=1, progress=False)
    assert run.reused == keep and run.ran == len(finished) - keep
    return out


def beyond_grid(key: str) -> bool:
    return "-practice-" in key and key.split("-g")[1].split("-")[0] not in ("1.5", "3.0", "24.0", "96.0")


@pytest.mark.parametrize("cut", ["grid", "first beyond", "last beyond"])
def test_resumed_mid_extension_gives_the_same_bytes(extended, tmp_path, cut):
    path, reference = extended
    finished = [json.loads(line) for line in (reference / "journal.jsonl").read_text().splitlines()]
    keys = [e["key"] for e in finished if e["event"] == "finished"]
    beyond = [i for i, k in enumerate(keys) if beyond_grid(k)]
    assert len(beyond) >= 3
    keep = {"grid": 4, "first beyond": beyond[0] + 1, "last beyond": beyond[-1] + 1}[cut]
    out = cut_and_resume(path, reference, tmp_path, keep)
    for name in OUTPUTS:
        assert (out / name).read_bytes() == (reference / name).read_bytes(), (keep, name)


def test_killed_mid_extension_and_resumed(extended, tmp_path):
    path, reference = extended
    small = tmp_path / "small.yaml"
    small.write_text(_only_subject(path.read_text(), 3))
    out = tmp_path / "killed"
    cmd = study_command(small, out, "--workers", "1")
    kill_study_when(cmd, lambda: any(beyond_grid(p.stem) for p in (out / "trials").glob("*-practice-g*.json")))
    stored = len(list((out / "trials").glob("*.json")))
    assert not (out / "trials.csv").exists() and stored < len(rows(reference / "trials.csv"))
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert f"{stored} reused" in p.stdout
    for name in ("trials.csv", "practice.csv", "combinations.csv"):
        assert (out / name).read_bytes() == (reference / name).read_bytes(), name


def _only_subject(text: str, sid: int) -> str:
    head, subjects = text.split("subjects:\n", 1)
    block = subjects.split(f"  - id: {sid}\n", 1)[1].split("  - id:", 1)[0]
    return head + f"subjects:\n  - id: {sid}\n" + block


# --- default studies ----------------------------------------------------------------------------------
def test_a_default_study_writes_what_it_wrote_before(built_fmus, tmp_path):
    out = tmp_path / "default"
    run_study(load_study(study_file(tmp_path, "default")).subset([4], trials=1), out, workers=1, progress=False)
    assert (out / "practice.csv").read_text().splitlines()[0] == (
        "subject,style,lisa,mapping,test,gain,trials,completed,mean_completion_time,comfortable,chosen")
    assert not (out / "paired.csv").exists()
    report = (out / "report.md").read_text()
    assert "### The gain search" not in report and "Paired" not in report and "'lisa', section" in report
    assert all("-paired-" not in p.name for p in (out / "trials").glob("*.json"))
