"""A study's arms (``arms:``): the practised arm is the plain paired study trial for trial; the fixed arm runs no
practice, one gain in both sections, on the same seeds; the file is checked at load; a run gives the same bytes
serially, on a pool, on Dask and after a kill; the arms' outputs re-derive from the arms' folders."""
from __future__ import annotations

import csv
import shutil
import subprocess
from pathlib import Path

import pytest
import yaml
from conftest import ROOT, SCENARIOS, kill_study_when, study_command

from orchestrator.apps.study.arms import run_arms, write_arms_outputs
from orchestrator.apps.study.cluster import loopback_cluster
from orchestrator.apps.study.model import StudyError, load_study
from orchestrator.apps.study.rederive import rederive
from orchestrator.apps.study.runner import run_study

ARMS = SCENARIOS / "study-arms-smoke.yaml"
ARM_OUTPUTS = ("trials.csv", "combinations.csv", "practice.csv", "paired.csv", "paired_summary.csv", "report.md")
TOP_OUTPUTS = ("arms.csv", "report.md")


@pytest.fixture
def variant(tmp_path):
    """The arms smoke study with top-level keys changed (None: removed), in ``tmp_path``."""
    made = []

    def make(**changes) -> Path:
        doc = yaml.safe_load(ARMS.read_text())
        doc["scenario"] = f"{SCENARIOS}/{doc['scenario']}"
        for key, value in changes.items():
            if value is None:
                doc.pop(key, None)
            else:
                doc[key] = value
        path = tmp_path / f"variant-{len(made)}.yaml"
        path.write_text(yaml.safe_dump(doc, sort_keys=False))
        made.append(path)
        return path

    return make


def _problems(path: Path) -> str:
    with pytest.raises(StudyError) as e:
        load_study(path)
    return str(e.value)


# --- the file ----------------------------------------------------------------------------------------------
def test_the_practised_arm_is_the_plain_paired_study_trial_for_trial(variant):
    arms = load_study(ARMS)
    plain = load_study(variant(arms=None))
    practised = arms.at_arm("practised")
    for combo in plain.combinations:
        for a, b in zip(plain.practice_specs(combo), practised.practice_specs(combo), strict=True):
            assert (a.key, a.seed, a.text) == (b.key, b.seed, b.text)
        assert [s.digest for s in plain.test_specs(combo, 24.0)] == [s.digest for s in practised.test_specs(combo, 24.0)]


def test_the_fixed_arm_practises_nothing_and_shares_the_seeds(variant):
    study = load_study(variant(arms={"fixed": {"gains": {"lglt": {"fb": 30}}}}))
    fixed = study.at_arm("fixed")
    combo = fixed.combinations[0]
    assert fixed.practice_specs(combo) == [] and fixed.total_trials == 2 * 2
    rounds, choice = fixed.practice_search(combo, lambda key: None)
    assert rounds == [] and choice.gain == 30.0 and choice.comfortable is None
    practised_seeds = [s.seed for s in load_study(ARMS).at_arm("practised").test_specs(combo, 24.0)]
    specs = fixed.test_specs(combo, choice.gain)
    assert [s.seed for s in specs] == practised_seeds
    assert [s.key for s in specs] == ["fixed-s4-lisa-off-fb-position-paired-test-01",
                                      "fixed-s4-lisa-off-fb-position-paired-test-02"]


def test_given_gains_may_differ_by_test(variant):
    path = variant(tests=["position", "velocity"], practice={**yaml.safe_load(ARMS.read_text())["practice"],
                                                            "targets": {"position": "random", "velocity": "random"}},
                   arms={"fixed": {"gains": {"lglt": {"fb": {"position": 24, "velocity": 48}}}}})
    fixed = load_study(path).at_arm("fixed")
    gains = {c.test: fixed.practice_search(c, lambda k: None)[1].gain for c in fixed.combinations}
    assert gains == {"position": 24.0, "velocity": 48.0}


@pytest.mark.parametrize("changes, words", [
    ({"pairing": None}, "arms: arms compare the same trials: give `pairing: sections`"),
    ({"arms": {"fixed": {"from": "off"}}}, "takes the practised arm's choice: give `practised: {}` too"),
    ({"arms": {"practised": {}, "fixed": {"from": "on"}}, "lisa": ["off"]}, "the study has no LISA-on section"),
    ({"arms": {"fixed": {"gains": {"hgst": {"fb": 48}}}}}, "arms.fixed.gains: give a gain for lglt.fb"),
    ({"arms": {"fixed": {"gains": {"lglt": {"fb": 24}}, "from": "off"}}}, "one of the two"),
    ({"arms": {"fixed": {}}}, "one of the two"),
    ({"arms": {"fixed": {"gains": {"lglt": {"fb": -1}}}}}, "give positive finite gains"),
    ({"arms": {"fixed": {"gains": {"lglt": {"fb": float("nan")}}}}}, "give positive finite gains"),
    ({"arms": {"fixed": {"gains": {"banana": {"fb": 24}}}}}, "unknown pilot style banana"),
    ({"arms": {"practised": {"trials": 3}}}, "the practised arm takes no options"),
    ({"arms": {"other": {}}}, "arms.other"),
    ({"arms": {}}, "arms: give `practised: {}`, `fixed: {...}` or both"),
])
def test_a_wrong_arms_field_is_refused_at_its_line(variant, changes, words):
    path = variant(**changes)
    message = _problems(path)
    assert words in message, message
    line = next(i for i, text in enumerate(path.read_text().splitlines(), 1)
                if text.startswith("arms:") or text.startswith("pairing:") or text.startswith("lisa:"))
    assert f"{path.name}:" in message and any(f":{n}:" in message for n in range(line, line + 12)), message


def test_a_study_with_arms_is_sized_with_both_arms():
    study = load_study(ARMS)
    # practised: 2 combinations x (2 gains x 1 practice trial + 2 measured); fixed: 2 x 2 measured
    assert study.total_trials == 2 * (2 + 2) + 2 * 2
    with pytest.raises(StudyError, match="more than --max-trials 11"):
        load_study(ARMS, max_trials=11)


# --- runs ---------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def serial(tmp_path_factory, built_fmus) -> Path:
    out = tmp_path_factory.mktemp("arms") / "serial"
    run = run_arms(load_study(ARMS), out, workers=1, progress=False)
    assert (run.total, run.ran, run.reused) == (12, 12, 0)
    return out


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _same_outputs(a: Path, b: Path) -> None:
    for name in TOP_OUTPUTS:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    for arm in ("practised", "fixed"):
        for name in ARM_OUTPUTS:
            assert (a / arm / name).read_bytes() == (b / arm / name).read_bytes(), f"{arm}/{name}"


@pytest.mark.integration
@pytest.mark.slow
def test_the_fixed_arm_runs_the_practised_arms_lisa_off_gain_in_both_sections(serial):
    practised = {(r["lisa"], r["mapping"], r["test"]): float(r["gain"])
                 for r in _rows(serial / "practised" / "combinations.csv")}
    fixed = _rows(serial / "fixed" / "trials.csv")
    assert {r["phase"] for r in fixed} == {"test"} and len(fixed) == 4
    assert {float(r["gain"]) for r in fixed} == {practised[("off", "fb", "position")]}
    # the same seeds and gain as the practised arm's LISA-off trials: the same numbers
    measured = {r["trial"]: r for r in _rows(serial / "practised" / "trials.csv") if r["phase"] == "test"}
    for r in fixed:
        twin = measured[r["trial"].removeprefix("fixed-")]
        assert r["seed"] == twin["seed"] and r["target_distance"] == twin["target_distance"]
        if r["lisa"] == "off":
            assert {k: v for k, v in r.items() if k != "trial"} == {k: v for k, v in twin.items() if k != "trial"}
    pairs = _rows(serial / "fixed" / "paired.csv")
    assert len(pairs) == 2 and all(p["gain_off"] == p["gain_on"] and p["same_target"] == "True" for p in pairs)
    arms = _rows(serial / "arms.csv")
    assert [(r["arm"], r["finding"]) for r in arms] == [(a, str(n)) for a in ("practised", "fixed")
                                                        for n in range(1, 15)]
    report = (serial / "report.md").read_text()
    assert "[practised](practised/report.md)" in report and "[fixed](fixed/report.md)" in report
    assert "the gain the practised arm chose with LISA off" in report
    assert "No practice (the study's `fixed` arm)" in (serial / "fixed" / "report.md").read_text()


@pytest.mark.integration
@pytest.mark.slow
def test_arms_on_a_pool_and_on_dask_give_the_same_bytes(serial, tmp_path):
    run_arms(load_study(ARMS), tmp_path / "pool", workers=2, progress=False)
    _same_outputs(serial, tmp_path / "pool")
    with loopback_cluster(2) as address:
        run_arms(load_study(ARMS), tmp_path / "dask", scheduler=address, progress=False)
    _same_outputs(serial, tmp_path / "dask")


@pytest.mark.integration
@pytest.mark.slow
def test_arms_killed_partway_resume_to_the_same_bytes(serial, tmp_path):
    out = tmp_path / "killed"
    cmd = study_command(ARMS, out, "--workers", "2")
    kill_study_when(cmd, lambda: len(list((out / "practised" / "trials").glob("*.json"))) >= 5)
    assert not (out / "arms.csv").exists()
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert "reused" in p.stdout and "(12 run" not in p.stdout
    _same_outputs(serial, out)


@pytest.mark.integration
@pytest.mark.slow
def test_arms_rederive_from_their_folders(serial, tmp_path):
    study = load_study(ARMS)
    for arm in ("practised", "fixed"):
        rederive(study, serial / arm, tmp_path / arm)
        for name in ARM_OUTPUTS:
            assert (tmp_path / arm / name).read_bytes() == (serial / arm / name).read_bytes(), f"{arm}/{name}"
    write_arms_outputs(study, tmp_path)
    for name in TOP_OUTPUTS:
        assert (tmp_path / name).read_bytes() == (serial / name).read_bytes(), name


@pytest.mark.integration
def test_a_plain_studys_folder_is_refused_to_arms_and_arms_to_run_study(serial, tmp_path):
    shutil.copytree(serial / "practised", tmp_path / "plain")
    with pytest.raises(StudyError, match="holds the trials of a study that is not one with arms"):
        run_arms(load_study(ARMS), tmp_path / "plain", workers=1, progress=False)
    with pytest.raises(StudyError, match="runs arm by arm"):
        run_study(load_study(ARMS), tmp_path / "other", workers=1, progress=False)


def test_a_test_without_targets_is_reported_not_a_traceback(variant):
    message = _problems(variant(tests=["position", "velocity"]))
    assert "targets.velocity: give the velocity test's targets" in message, message


@pytest.mark.integration
@pytest.mark.slow
def test_a_sweep_with_arms_runs_both_arms_at_every_point_and_rederives(built_fmus, tmp_path):
    from orchestrator.apps.study.sweep import write_sweep_outputs

    doc = yaml.safe_load((SCENARIOS / "sweep-smoke.yaml").read_text())
    doc.update(scenario=f"{SCENARIOS}/{doc['scenario']}", pairing="sections", trials=1, lisa=["on"],
               arms={"practised": {}, "fixed": {"from": "on"}})
    path = tmp_path / "sweep-arms.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    study = load_study(path)
    out = tmp_path / "out"
    run = run_arms(study, out, workers=2, progress=False)
    # practised: 2 points x (2 gains x 1 practice trial + 1 measured); fixed: 2 points x 1 measured
    assert (run.total, run.ran) == (2 * 3 + 2 * 1, 8)
    for point in ("mapping.k_hmi_scale=0.0", "mapping.k_hmi_scale=2.0"):
        chosen = _rows(out / "practised" / point / "combinations.csv")[0]["gain"]
        fixed = _rows(out / "fixed" / point / "trials.csv")
        assert [(r["trial"], r["gain"]) for r in fixed] == [
            (f"{point}-fixed-s4-lisa-on-fb-position-paired-test-01", chosen)]
    for arm in ("practised", "fixed"):
        sweep = _rows(out / arm / "sweep.csv")
        assert len(sweep) == 2 and "style_median_low" in sweep[0]
        rederived = tmp_path / "again" / arm
        for point in ("mapping.k_hmi_scale=0.0", "mapping.k_hmi_scale=2.0"):
            rederive(study, out / arm / point, rederived / point)
            assert ((rederived / point / "combinations.csv").read_bytes()
                    == (out / arm / point / "combinations.csv").read_bytes())
        write_sweep_outputs(study.at_arm(arm), rederived)
        assert (rederived / "sweep.csv").read_bytes() == (out / arm / "sweep.csv").read_bytes()
    assert "[fixed](fixed/report.md)" in (out / "report.md").read_text()
