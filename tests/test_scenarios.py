"""The shipped scenarios end to end through real FMUs: completion, determinism, LISA-off forces."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import SCENARIOS, check_completed

from orchestrator.apps.paper import load_scenario
from orchestrator.apps.run import run_trial

pytestmark = pytest.mark.integration

COMBINATIONS = [f"{t}-{m}-lisa-{l}" for t in ("position", "velocity") for m in ("fb", "ff") for l in ("off", "on")]


@pytest.fixture(scope="module")
def shipped_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("shipped")
    for name in COMBINATIONS:
        run_trial(load_scenario(SCENARIOS / f"{name}.yaml"), out / name, plot=False)
    return out


@pytest.fixture(scope="module")
def shipped_runs(shipped_dir) -> dict[str, dict]:
    return {name: json.loads((shipped_dir / name / "summary.json").read_text()) for name in COMBINATIONS}


@pytest.mark.parametrize("name", COMBINATIONS)
def test_shipped_scenario_completes_as_the_trace_shows(shipped_runs, shipped_dir, name):
    check_completed(shipped_runs[name], shipped_dir / name / "trace.csv")


def test_lisa_off_force_is_what_the_paper_measured(shipped_runs):
    """Paper: max normalised LISA force 1-2.3 % of body weight with actuation off; here each LISA-off run
    stays below 2.3 %, none is free of the carriage's resistance, and at least one reaches 1 %."""
    forces = [shipped_runs[n]["max_normalized_lisa_force"] for n in COMBINATIONS if n.endswith("off")]
    assert all(0.005 <= f <= 0.023 for f in forces), forces
    assert max(forces) >= 0.010


def test_lisa_on_pushes_back(shipped_runs):
    for n in COMBINATIONS:
        if n.endswith("on"):
            assert shipped_runs[n]["max_normalized_lisa_force"] > 0.03


def test_same_scenario_and_seed_give_the_same_bytes(tmp_path):
    path = SCENARIOS / "velocity-ff-lisa-on.yaml"
    for master in ("gauss-seidel", "jacobi"):
        a, b = tmp_path / f"{master}-a", tmp_path / f"{master}-b"
        for out in (a, b):
            run_trial(load_scenario(path, master=master), out, plot=False)
        assert (a / "trace.csv").read_bytes() == (b / "trace.csv").read_bytes()
    other = tmp_path / "seed2"
    run_trial(load_scenario(path, seed=2), other, plot=False)
    assert (other / "trace.csv").read_bytes() != (tmp_path / "gauss-seidel-a" / "trace.csv").read_bytes()


def test_jacobi_master_completes_the_task_on_a_trajectory_of_its_own(tmp_path, shipped_runs, shipped_dir):
    """Jacobi feeds every input the outputs of the step's start: the same task is completed, on a
    trajectory that is not Gauss-Seidel's (the loops' delays differ)."""
    name = "position-fb-lisa-off"
    s = run_trial(load_scenario(SCENARIOS / f"{name}.yaml", master="jacobi"), tmp_path, plot=False).summary
    check_completed(s, tmp_path / "trace.csv")
    assert s["resolved_scenario"]["master"] == "jacobi"
    assert (tmp_path / "trace.csv").read_bytes() != (shipped_dir / name / "trace.csv").read_bytes()
    assert abs(s["completion_time"] - shipped_runs[name]["completion_time"]) < 0.1


def test_summary_holds_what_the_issue_asks(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "orchestrator.ui.cli", "run",
                           str(SCENARIOS / "position-ff-lisa-on.yaml"), "--out", str(out), "--no-plot",
                           "--set", "robot.x0=0.25", "--seed", "4"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    s = json.loads((out / "summary.json").read_text())
    for key in ("outcome", "completion_time", "max_tilt_deg", "max_normalized_lisa_force", "seed", "steps",
                "loop_seconds", "fmus", "resolved_scenario", "versions", "units"):
        assert key in s
    assert s["seed"] == 4
    assert set(s["fmus"]) == {"task", "pilot", "human", "lisa", "forceplate", "mapping", "robot"}
    assert all(len(h) == 64 for h in s["fmus"].values())
    assert s["resolved_scenario"]["components"]["robot"]["parameters"]["x0"] == 0.25
    assert s["units"]["robot.x"] == "m" and s["units"]["lisa.force_measured"] == "N"
    rows = (out / "trace.csv").read_text().splitlines()
    times = [float(r.split(",")[0]) for r in rows[1:]]
    assert times[1] - times[0] == pytest.approx(0.005)          # 200 Hz
    assert s["steps"] == round(times[-1] / 1e-3)


def test_a_human_who_does_not_balance_falls_and_the_run_says_so(tmp_path):
    path = tmp_path / "wobbly.yaml"
    path.write_text(f"extends: {SCENARIOS / 'position-fb-lisa-off.yaml'}\npilot: {{balance_gain: -2.0}}\n")
    s = run_trial(load_scenario(path), None, plot=False).summary
    assert s["outcome"] == "fell" and s["stopped_by"] == "human.fallen"
    assert s["completion_time"] is None and s["sim_time"] < 3.0


def test_the_mappings_choice_is_mapping_mode_and_the_old_name_is_refused_naming_it(tmp_path):
    """mapping: ff reaches the Mapping as mapping.mode (mapping.mapping crashed OMSimulator's Python API); a file
    that still sets mapping.mapping is refused at check, the Mapping's parameters listed, mode first."""
    path = tmp_path / "ff.yaml"
    path.write_text(f"extends: {SCENARIOS / 'position-ff-lisa-off.yaml'}\n")
    mapping = load_scenario(path).structure.components["mapping"].parameters
    assert mapping["mode"] == 2 and "mapping" not in mapping
    path.write_text(f"extends: {SCENARIOS / 'position-fb-lisa-off.yaml'}\nparameters: {{mapping.mapping: 2}}\n")
    proc = subprocess.run([sys.executable, "-m", "orchestrator.ui.cli", "check", str(path)], capture_output=True,
                          text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert (f"{path}:2: component 'mapping' has no parameter 'mapping' (parameter) Its parameters: mode, gain, "
            in proc.stderr)


def test_a_run_that_reaches_its_stop_time_times_out(tmp_path):
    path = tmp_path / "short.yaml"
    path.write_text(f"extends: {SCENARIOS / 'position-fb-lisa-off.yaml'}\nstop_time: 4.0\n")
    s = run_trial(load_scenario(path), tmp_path / "out", plot=False).summary
    assert s["outcome"] == "timeout" and s["steps"] == 4000 and s["sim_time"] == pytest.approx(4.0)
    rows = (tmp_path / "out" / "trace.csv").read_text().splitlines()
    assert len(rows) == 1 + 801 and rows[-1].startswith("4.0,")


def test_a_threshold_rule_stops_at_the_first_observation_past_it_and_not_before_its_time(tmp_path):
    """Stop rules on a Real: 'above'/'below', checked at the 200 Hz observations, from 'after' on."""
    path = tmp_path / "threshold.yaml"
    path.write_text(f"extends: {SCENARIOS / 'position-fb-lisa-off.yaml'}\n"
                    "stop:\n  - {when: robot.x, above: 1.0, outcome: completed}\n")
    s = run_trial(load_scenario(path), tmp_path / "x", plot=False).summary
    assert s["outcome"] == "completed" and s["stopped_by"] == "robot.x > 1.0"
    header, *rows = (tmp_path / "x" / "trace.csv").read_text().splitlines()
    x = [float(r.split(",")[header.split(",").index("robot.x")]) for r in rows]
    assert x[-1] > 1.0 and max(x[:-1]) <= 1.0
    # Always true (the robot starts at 0 > -1), but not before 2 s of simulated time.
    path.write_text(f"extends: {SCENARIOS / 'position-fb-lisa-off.yaml'}\n"
                    "stop:\n  - {when: robot.x, above: -1.0, after: 2.0, outcome: fell}\n")
    s = run_trial(load_scenario(path), None, plot=False).summary
    assert s["outcome"] == "fell" and s["sim_time"] == pytest.approx(2.0)
