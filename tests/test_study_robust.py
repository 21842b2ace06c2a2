"""LISA's effect read robustly: target exits counted from the hold timer, the median completion time per
combination, and per mapping and test the subjects' on - off differences with intervals, against hand-computed
cases and numpy; an old trials.csv without exit counts keeps its bytes."""
from __future__ import annotations

import statistics
from dataclasses import replace

import numpy as np
import pytest

from orchestrator.apps.metrics import target_exits
from orchestrator.apps.study.analysis import CombinationRow, TrialRow, combination_table, write_csv
from orchestrator.apps.study.analysis.robust import robust_lines


@pytest.mark.parametrize("hold, exits", [
    ([], 0),
    ([0.0, 0.0, 0.0], 0),                                   # never inside
    ([0.0, 0.005, 0.01, 0.015], 0),                         # entered and held
    ([0.0, 0.005, 0.0, 0.005, 0.01, 0.0, 0.0, 0.005], 2),   # two exits, then inside again
    ([0.005, 0.0], 1),                                      # inside from the start, then out
])
def test_target_exits_are_the_hold_timer_falling_to_zero(hold, exits):
    assert target_exits(hold) == exits


def _trial(index: int, lisa: str, time: float | None, exits: int | None, distance: float) -> TrialRow:
    return TrialRow(f"t{lisa}{index}", 1, "lglt", lisa, "fb", "position", "test", 24.0, index, distance, None,
                    "completed" if time is not None else "timeout", time, 6.0, 0.01, 0.1, 5.0, index, exits)


def test_the_median_time_and_exits_per_trial_of_a_combination():
    rows = [_trial(1, "off", 5.0, 0, 3.0), _trial(2, "off", 8.1, 1, 4.0), _trial(3, "off", 5.2, 0, 5.0),
            _trial(4, "off", None, 4, 4.5)]
    (c,) = combination_table(rows)
    assert c.median_completion_time == 5.2                 # of the three completed
    assert c.exits_per_trial == pytest.approx(5 / 4)       # of the four that ran
    # one exit moves the least-squares line's value at 4 m, not the median
    assert c.normalized_completion_time == pytest.approx(np.polyval(np.polyfit([3, 4, 5], [5.0, 8.1, 5.2], 1), 4))


def _combo(subject: int, lisa: str, nct: float, median: float, exits: float | None) -> CombinationRow:
    return CombinationRow(subject, "lglt", lisa, "fb", "position", 24.0, True, 8, 8, 0, 0.5, nct - 2.0, nct, 1.0,
                          6.0, 0.5, 0.01, 0.1, 5.0, median_completion_time=median, exits_per_trial=exits)


def test_robust_lines_by_hand():
    off = {1: (6.0, 5.5, 1.5), 2: (7.0, 5.6, 2.0), 3: (5.9, 5.4, 1.0), 4: (6.5, 5.8, 1.25)}
    on = {1: (5.0, 5.4, 0.25), 2: (6.0, 5.5, 0.5), 3: (6.4, 5.3, 0.0), 4: (5.5, 5.6, 0.5)}
    combos = [_combo(s, "off", *v) for s, v in off.items()] + [_combo(s, "on", *v) for s, v in on.items()]
    (line,) = robust_lines(combos)
    assert (line.mapping, line.test) == ("fb", "position")
    median_diffs = [on[s][1] - off[s][1] for s in off]
    assert line.median_time.estimate == pytest.approx(statistics.median(median_diffs))
    assert line.median_time.n == 4 and line.median_time.low <= line.median_time.estimate <= line.median_time.high
    assert line.normalized.estimate == pytest.approx(statistics.median([on[s][0] - off[s][0] for s in off]))
    assert line.exits_off == pytest.approx(np.mean([v[2] for v in off.values()]))
    assert line.exits_on == pytest.approx(np.mean([v[2] for v in on.values()]))
    assert line.exits.estimate == pytest.approx(statistics.median([on[s][2] - off[s][2] for s in off]))
    # every median difference is -0.1 or -0.2: a bootstrap of the median cannot reach 0
    assert line.median_time.high < 0 and line.decided == "yes"
    assert robust_lines(combos) == robust_lines(list(reversed(combos)))       # seeded, order-free


def test_without_exit_counts_the_lines_say_so_and_old_tables_keep_their_columns(tmp_path):
    combos = [_combo(1, "off", 6.0, 5.5, None), _combo(1, "on", 5.0, 5.0, None)]
    (line,) = robust_lines(combos)
    assert line.exits_off is None and line.exits is None
    write_csv(tmp_path / "c.csv", combos, CombinationRow)
    assert (tmp_path / "c.csv").read_text().splitlines()[0].endswith(",median_completion_time")
    rows = [replace(_trial(1, "off", 5.0, None, 3.0))]
    write_csv(tmp_path / "t.csv", rows, TrialRow)
    assert (tmp_path / "t.csv").read_text().splitlines()[0].endswith(",seed")
    write_csv(tmp_path / "t2.csv", [_trial(1, "off", 5.0, 2, 3.0)], TrialRow)
    assert (tmp_path / "t2.csv").read_text().splitlines()[0].endswith(",seed,target_exits")
