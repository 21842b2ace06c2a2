"""The power planner on synthetic cells whose spread is known."""
from __future__ import annotations

import json
import random
import statistics

import pytest

from orchestrator.apps.study.inference import trials_to_decide
from orchestrator.apps.study.planner import PilotPair, make_plan, write_plan


def _cell(diffs, base=6.0, seconds=2.0):
    return [PilotPair(base, base + d, seconds, seconds) for d in diffs]


def test_a_cell_of_known_spread_needs_what_the_t_test_says():
    rng = random.Random(11)
    diffs = [rng.gauss(-0.2, 0.6) for _ in range(4000)]
    plan = make_plan({"s1-fb-position": _cell(diffs)}, effect=0.3)
    (cell,) = plan.cells
    assert cell.sd_difference == pytest.approx(0.6, rel=0.03)
    truth = trials_to_decide(0.3, 0.6)           # 34 pairs at the true sd
    assert abs(cell.pairs_needed - truth) <= 0.07 * truth + 1
    assert plan.pairs_per_cell == cell.pairs_needed and plan.total_trials == 2 * cell.pairs_needed


def test_the_plan_by_hand():
    # Differences +-0.5 alternating: sd exactly 0.5345 (n-1), so 0.3 s at 80 % needs trials_to_decide(0.3, sd).
    diffs = [0.5, -0.5] * 4
    pairs = _cell(diffs, seconds=1.5) + [PilotPair(None, 6.0, 3.0, 1.0)]     # one incomplete pair
    plan = make_plan({"a": pairs, "b": _cell([0.0, 0.1, -0.1, 0.05])}, effect=0.3, power=0.8)
    a, b = plan.cells
    assert (a.pairs, a.completed_pairs) == (9, 8) and a.mean_difference == 0.0
    assert a.sd_difference == pytest.approx(statistics.stdev(diffs))
    assert a.pairs_needed == trials_to_decide(0.3, statistics.stdev(diffs))
    assert plan.pairs_per_cell == max(a.pairs_needed, b.pairs_needed)
    # 26 trial times: 1.0, sixteen of 1.5, eight of 2.0, 3.0: the median is 1.5
    assert plan.pilot_trials == 2 * 9 + 2 * 4 and plan.seconds_per_trial == 1.5
    assert plan.wall_seconds(2) == plan.total_trials * 1.5 / 2


def test_a_cell_that_cannot_tell_is_named_and_the_rest_planned():
    plan = make_plan({"a": _cell([0.2, -0.3]), "b": [PilotPair(None, None, 1.0, 1.0)]}, effect=0.3)
    assert plan.cells[1].pairs_needed is None and plan.cells_that_cannot_tell == ["b"]
    assert plan.pairs_per_cell == plan.cells[0].pairs_needed and plan.total_trials == 2 * 2 * plan.pairs_per_cell
    blind = make_plan({"b": [PilotPair(None, None, 1.0, 1.0)]}, effect=0.3)
    assert blind.pairs_per_cell is None and blind.total_trials is None
    assert json.loads(blind.to_json())["projected_wall_s"]["1 worker"] is None


@pytest.mark.parametrize("effect,power", [(0.0, 0.8), (-1.0, 0.8), (float("nan"), 0.8), (0.3, 1.0), (0.3, 0.0)])
def test_a_plan_refuses_meaningless_targets(effect, power):
    with pytest.raises(ValueError):
        make_plan({"a": _cell([0.1, 0.2])}, effect=effect, power=power)


def test_plan_json(tmp_path):
    plan = make_plan({"a": _cell([0.5, -0.5] * 4)}, effect=0.3)
    write_plan(plan, tmp_path / "plan.json", workers=(1, 4))
    doc = json.loads((tmp_path / "plan.json").read_text())
    assert doc["pairs_per_cell"] == plan.pairs_per_cell and doc["total_trials"] == plan.total_trials
    assert set(doc["projected_wall_s"]) == {"1 worker", "4 workers"}
    assert doc["cells"][0]["cell"] == "a" and not (tmp_path / "plan.json.part").exists()
    # the plan re-derives from its own file
    again = make_plan({c: [PilotPair(*p) for p in pairs] for c, pairs in doc["pilot_pairs"].items()}, effect=0.3)
    assert again.to_json((1, 4)) == (tmp_path / "plan.json").read_text()


def test_the_pilot_pairs_share_seeds_and_keys_of_their_own():
    """The pilot's trials: per cell LISA off and on on one seed, other seeds than the measured trials', keys
    that say plan."""
    from conftest import SCENARIOS
    from orchestrator.apps.study.model import load_study
    from orchestrator.apps.study.planner import pilot_specs

    study = load_study(SCENARIOS / "study-paper.yaml")
    cells = pilot_specs(study, pairs=3)
    assert len(cells) == 7 * 2 * 2 and all(len(p) == 3 for p in cells.values())
    measured = {s.seed for c in study.combinations for s in study.test_specs(c, 24.0)}
    for cell, pairs in cells.items():
        for off, on in pairs:
            assert off.seed == on.seed and off.seed not in measured
            assert (off.combination.lisa, on.combination.lisa) == ("off", "on")
            assert "-paired-plan-" in off.key and f"name: {off.key}" in off.text
    assert len({off.seed for pairs in cells.values() for off, _ in pairs}) == 7 * 2 * 2 * 3


@pytest.mark.slow
@pytest.mark.parametrize("from_file", [False, True], ids=["--pairs 2", "the file's plan.pairs 2"])
def test_teleop_study_plan_runs_the_pilot_and_writes_plan_json(tmp_path, from_file):
    import subprocess
    import sys

    from conftest import ROOT, SCENARIOS

    text = (SCENARIOS / "study-smoke.yaml").read_text()
    text = text.replace("lisa: [off]", "lisa: [off, on]").replace("mappings: [fb, ff]", "mappings: [fb]")
    text = text.replace('scenario: "{test}', f'scenario: "{SCENARIOS}/{{test}}')
    text = text[:text.index("  - id: 4")]
    if from_file:
        text = text.replace("trials: 3\n", "trials: {plan: {effect: 0.3, power: 0.8, pairs: 2}}\npairing: sections\n")
    study = tmp_path / "plan.yaml"
    study.write_text(text)
    pairs = [] if from_file else ["--pairs", "2"]
    proc = subprocess.run([sys.executable, "-m", "orchestrator.ui.cli", "study", str(study), "--plan", *pairs,
                           "--workers", "1", "--out", str(tmp_path / "out")], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / "out" / "plan.json").read_text())
    assert doc["pilot"]["trials"] == 4 and [c["cell"] for c in doc["cells"]] == ["s3-fb-velocity"]
    assert doc["cells"][0]["pairs"] == 2
    assert "paired trials per cell" in proc.stdout or "cannot tell" in proc.stdout
