"""LISA's effect read so that a target exit cannot make it: per mapping and test, the subjects' LISA on - off
differences of the median completion time (not the Fitts line's least squares, which one 3 s exit moves), and of
the target exits per trial, each with its 95 % bootstrap interval over the subjects.

Under FB position most of a trial's spread is exits (each restarts the 3 s hold), so a mean or a least-squares
fit there answers "how often did it overshoot" more than "how fast did it approach"; the median and the exit
count answer the two apart.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ....core.seeds import derive_seed
from ..inference import Interval, bootstrap_interval, verdict
from .rows import CombinationRow
from .table import CombinationTable


@dataclass(frozen=True)
class RobustLine:
    """One mapping and test: the subjects' on - off differences, robust and not."""

    mapping: str
    test: str
    normalized: Interval | None
    """Median over subjects of on - off normalised (Fitts) time, s."""
    median_time: Interval | None
    """Median over subjects of on - off median completion time, s."""
    decided: str
    """The verdict on ``median_time`` (LISA on shorter: below 0): yes, no, undecided, n/a."""
    exits_off: float | None
    exits_on: float | None
    """Mean over subjects of exits per trial (None: the trials carry no exit count)."""
    exits: Interval | None
    """Median over subjects of on - off exits per trial."""


def _differences(table: CombinationTable, mapping: str, test: str, attr: str) -> list[float]:
    return [on - off for s in table.subjects
            if (on := table.value(s, ("on", mapping, test), attr)) is not None
            and (off := table.value(s, ("off", mapping, test), attr)) is not None]


def _interval(values: Sequence[float], *parts: str) -> Interval | None:
    return bootstrap_interval(values, np.median, seed=derive_seed(0, "robust", *parts)) if values else None


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def robust_lines(combos: Sequence[CombinationRow]) -> list[RobustLine]:
    """Per mapping and test that has both sections: the robust reading of LISA on - off."""
    table = CombinationTable(combos)
    cells = sorted({(m, t) for _, m, t in table.cells if ("on", m, t) in table.cells and ("off", m, t) in table.cells})
    lines = []
    for m, t in cells:
        median = _interval(_differences(table, m, t, "median_completion_time"), m, t, "median")
        exits = _differences(table, m, t, "exits_per_trial")
        per_section = {sec: [v for s in table.subjects if (v := table.value(s, (sec, m, t), "exits_per_trial"))
                             is not None] for sec in ("off", "on")}
        lines.append(RobustLine(m, t, _interval(_differences(table, m, t, "normalized_completion_time"), m, t, "fit"),
                                median, "n/a" if median is None else verdict(median, 0.0, "below"),
                                _mean(per_section["off"]), _mean(per_section["on"]), _interval(exits, m, t, "exits")))
    return lines
