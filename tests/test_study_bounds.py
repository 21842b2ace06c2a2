"""Bounded work at load: a study states its size, and one above ``--max-trials`` (or with a number the gain
search cannot multiply) is refused with its file:line before anything is laid out."""
from __future__ import annotations

from pathlib import Path

import pytest
from conftest import SCENARIOS, first_line, log_case

from orchestrator.ui.cli import main

SMOKE = (SCENARIOS / "study-smoke.yaml").read_text().replace('scenario: "', f'scenario: "{SCENARIOS}/')


def study(tmp_path: Path, capsys: pytest.CaptureFixture, text: str, *extra: str,
          case: tuple[str, int] = ("a study", 0)) -> tuple[int, str, str]:
    """``teleop study --check`` of ``text``; its row of the case table under ``case`` (name, expected exit)."""
    path = tmp_path / "study.yaml"
    path.write_text(text)
    code = main(["study", str(path), "--check", *extra])
    out = capsys.readouterr()
    first = first_line(out.err) or next((line for line in out.out.splitlines() if "trials" in line), "")
    log_case(case[0], ["study", str(path), "--check", *extra], case[1], code, first)
    return code, out.out, out.err


def grid(n: int) -> str:
    values = ", ".join(repr(0.5 + i * 1e-4) for i in range(n))
    return ("sweep:\n" + "".join(f"  - {{parameter: {p}, values: [{values}]}}\n"
                                  for p in ("k_hmi_scale", "pilot.visual_delay", "pilot.motor_lag")))


CASES = {
    "trials 10^12": (SMOKE.replace("\ntrials: 3\n", "\ntrials: 1000000000000\n"), ":11:", "4000000000008 trials"),
    "practice.trials 10^9": (SMOKE.replace("  trials: 1\n", "  trials: 1000000000\n"), ":13:", "8000000012 trials"),
    "a 3-axis grid of 2.7e10 points": (SMOKE.replace("seed: 2024\n", "seed: 2024\n" + grid(3000)), ":7:",
                                       "at each of 27000000000 sweep points"),
    "practice.extend.factor inf": (SMOKE.replace("  trials: 1\n", "  trials: 1\n  extend: {factor: .inf}\n"),
                                   ":14:", "practice.extend.factor: give a factor in (1, 100] (got inf)"),
    "practice.extend.factor 1e6": (SMOKE.replace("  trials: 1\n", "  trials: 1\n  extend: {factor: 1.0e6}\n"),
                                   ":14:", "(got 1000000.0)"),
    "practice.extend.max_trials 10^9": (SMOKE.replace("  trials: 1\n", "  trials: 1\n  extend: {max_trials: "
                                                      "1000000000}\n"), ":14:", "4000000020 trials"),
    "a gain of .inf": (SMOKE.replace("fb: [24, 96]", "fb: [24, .inf]"), ":15:", "practice.gains.fb: give finite"),
    "a sweep value of .nan": (SMOKE.replace("seed: 2024\n", "seed: 2024\nsweep: {parameter: k_hmi_scale, "
                                                            "values: [1.0, .nan]}\n"), ":7:", "give finite values"),
}


@pytest.mark.parametrize("name", list(CASES))
def test_unbounded_work_is_refused_at_load_with_its_place(name, tmp_path, capsys):
    text, line, says = CASES[name]
    code, _, err = study(tmp_path, capsys, text, case=(name, 2))
    assert code == 2, err
    assert f"study.yaml{line}" in err and says in err, err
    assert "Traceback" not in err


def test_the_study_states_its_size_and_the_limit_is_raised_on_purpose(tmp_path, capsys):
    code, out, err = study(tmp_path, capsys, SMOKE, case=("the smoke study states its size", 0))
    assert code == 0 and "20 trials" in out, err
    code, _, err = study(tmp_path, capsys, SMOKE, "--max-trials", "19", case=("20 trials above --max-trials 19", 2))
    assert code == 2 and "more than --max-trials 19" in err, err
    code, out, err = study(tmp_path, capsys, SMOKE, "--max-trials", "20", case=("20 trials within --max-trials 20", 0))
    assert code == 0, err
