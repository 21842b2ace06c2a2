"""The size of a study, known before anything is laid out: trials, practice, the extension's budget and a
sweep's grid are counted from the file's numbers (never by enumerating them) and refused above a limit the
user raises on purpose (``teleop study --max-trials``); every number the gain search multiplies is finite."""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

from ....core.errors import Problem
from ....formats.yamlfile import Located
from .schema import measured_trials

if TYPE_CHECKING:
    from .schema import StudyFile

DEFAULT_MAX_TRIALS = 100_000
"""Trials a study may hold unless the user says more (``--max-trials``): the paper's study is 1568."""

MAX_EXTEND_FACTOR = 100.0
"""The largest step outward of the gain search (``practice.extend.factor``): beyond, a gain leaps past any
that a pilot can fly, and the trials fail one by one on the workers."""

MAX_EXTEND_STEPS = 100


def study_size(model: "StudyFile") -> tuple[int, int]:
    """(trials of one pass of the study, points of its sweep), counted without laying anything out; a
    combination's practice counts every candidate gain and the extension's budget."""
    combinations = sum(len([m for m in s.mapping_order if m in model.mappings]) for s in model.subjects) \
        * len(model.lisa) * len(model.tests)
    gains = max((len(g) for g in model.practice.gains.values()), default=0)
    extension = 0 if model.practice.extend is None else model.practice.extend.max_trials
    per_combination = measured_trials(model) + gains * model.practice.trials + extension
    if model.arms is not None and model.arms.fixed is not None:      # the fixed arm: its measured trials only
        per_combination = (per_combination if model.arms.practised is not None else 0) + measured_trials(model)
    axes = model.sweep if isinstance(model.sweep, list) else [model.sweep] if model.sweep is not None else []
    return combinations * per_combination, math.prod(len(a.values) for a in axes)


def size_problems(located: Located, model: "StudyFile", max_trials: int) -> list[Problem]:
    """Why the study is too large to start, or holds a number the search cannot multiply (none: fine)."""
    problems = _finiteness_problems(located, model)
    one_pass, points = study_size(model)
    total = one_pass * points
    if total > max_trials:
        where = located.where("sweep") if points > 1 else located.where(*_largest_part(model))
        grid = f" at each of {points} sweep points ({one_pass * points} in all)" if points > 1 else ""
        problems.append(Problem(where, f"the study holds {one_pass} trials{grid}, more than --max-trials "
                                       f"{max_trials}; make it smaller (trials, practice.trials, subjects, the "
                                       "sweep's values) or, on purpose, raise --max-trials"))
    return problems


def _largest_part(model: "StudyFile") -> tuple[str, ...]:
    """The key of the number that makes a combination's trials most: where the mend most likely is."""
    gains = max((len(g) for g in model.practice.gains.values()), default=0)
    parts = {("trials",): measured_trials(model), ("practice", "trials"): gains * model.practice.trials,
             ("practice", "extend", "max_trials"): 0 if model.practice.extend is None else
             model.practice.extend.max_trials}
    return max(parts, key=lambda k: parts[k])


def _finiteness_problems(located: Located, model: "StudyFile") -> list[Problem]:
    problems = []
    for m, gains in model.practice.gains.items():
        if not all(math.isfinite(g) for g in gains):
            problems.append(Problem(located.where("practice", "gains", m),
                                    f"practice.gains.{m}: give finite gains (got {gains})"))
    ext = model.practice.extend
    if ext is not None:
        if not math.isfinite(ext.factor) or ext.factor > MAX_EXTEND_FACTOR:
            problems.append(Problem(located.where("practice", "extend", "factor"), "practice.extend.factor: give "
                                    f"a factor in (1, {MAX_EXTEND_FACTOR:g}] (got {ext.factor})"))
        if ext.max_steps > MAX_EXTEND_STEPS:
            problems.append(Problem(located.where("practice", "extend", "max_steps"), "practice.extend.max_steps: "
                                    f"give at most {MAX_EXTEND_STEPS} (got {ext.max_steps})"))
        for m, floor in ext.floor.items():
            if not math.isfinite(floor):
                problems.append(Problem(located.where("practice", "extend", "floor"),
                                        f"practice.extend.floor.{m}: give a finite gain (got {floor})"))
    axes = model.sweep if isinstance(model.sweep, list) else [model.sweep] if model.sweep is not None else []
    for i, axis in enumerate(axes):
        bad = [v for v in axis.values if isinstance(v, float) and not math.isfinite(v)]
        if bad:
            label = f"sweep[{i}]" if isinstance(model.sweep, list) else "sweep"
            problems.append(Problem(located.where(*(("sweep", i) if isinstance(model.sweep, list) else ("sweep",)),
                                                  "values"), f"{label}.values: give finite values (got {bad[0]})"))
    return problems
