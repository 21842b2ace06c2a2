"""A finished study's outputs again, from its trials.csv alone: no trial runs.

The trials' rows carry everything the analysis reads (the gains, targets, outcomes and metrics of every
practice and measured trial); the gain each combination kept is chosen again from its practice rows by the
study's own rule (``Study.practice_search``), so combinations.csv, practice.csv, the paired tables, the figures
and report.md come out of the same code a run writes them with (``runner.write_outputs``). A shipped result is
checked this way (tests/test_shipped_results.py): what it says follows from its trials.

A result that kept its combinations.csv and practice.csv but not its trials still draws the figures that need
no trial (``table_figures``); its per-trial figure (Fig. 7a) and its trial-level statistics cannot come back
without running the study again.
"""
from __future__ import annotations

import gzip
from dataclasses import replace
from pathlib import Path
from typing import Any, Sequence

from ...core.errors import Problem
from .analysis import CombinationRow, PracticeRoundRow, PracticeRow, TrialRow, read_csv
from .figures import combination_figures
from .model import GainChoice, Study, StudyError, SweepStudy
from .planner import planned_study
from .runner import resolved_arm, write_outputs

TRIALS_FILES = ("trials.csv", "trials.csv.gz")
"""Where a result folder keeps its trials: plain, or gzipped where large."""


def trials_file(folder: Path) -> Path:
    """The folder's trials.csv (or trials.csv.gz); StudyError when it has neither."""
    for name in TRIALS_FILES:
        if (Path(folder) / name).exists():
            return Path(folder) / name
    raise StudyError([Problem(str(folder), "holds no trials.csv (nor trials.csv.gz): its outputs cannot be "
                                           "derived again; run the study to make them")])


def trials_text(path: Path) -> str:
    """The text of a trials.csv, read through gzip where the name ends in .gz."""
    data = Path(path).read_bytes()
    return (gzip.decompress(data) if str(path).endswith(".gz") else data).decode("ascii")


def read_trials(folder: Path) -> list[TrialRow]:
    """The rows of the folder's trials.csv (or trials.csv.gz), in their file order."""
    return read_csv(trials_file(folder), TrialRow)


def choices_from_rows(study: Study, rows: Sequence[TrialRow]) -> list[GainChoice]:
    """Every combination's gain choice, made again from its practice rows by the study's rule."""
    by_key = {r.trial: r for r in rows}

    def summary_of(key: str) -> dict[str, Any] | None:
        r = by_key.get(key)
        return None if r is None else {"outcome": r.outcome, "completion_time": r.completion_time}

    choices, problems = [], []
    for combo in study.combinations:
        _, choice = study.practice_search(combo, summary_of)
        if choice is None:
            problems.append(Problem(f"combination {combo.key}", "trials.csv lacks practice trials this study's gain "
                                                                "search needs: it is not this study's, or cut short"))
        else:
            choices.append(choice)
    if problems:
        raise StudyError(problems)
    return choices


def point_of(study: Study, folder: Path) -> Study:
    """The point of a sweep whose results ``folder`` holds (named by its label, ``parameter=value``), or
    ``study`` itself when it is no sweep."""
    if not isinstance(study, SweepStudy) or study.point:
        return study
    point = next((p for p in study.points() if study.label(p) == folder.name), None)
    if point is None:
        raise StudyError([Problem(str(folder), "the study is a sweep: give one point's folder ("
                                               + ", ".join(study.label(p) for p in study.points()) + ")")])
    return study.at(point)


def arm_of(study: Study, folder: Path) -> Study:
    """The arm of ``study`` whose results ``folder`` holds (``<out>/<arm>``; a fixed arm ``from`` a section with
    the choices of its sibling ``practised`` folder), or ``study`` itself when it has no arms."""
    if not study.arms or study.arm is not None:
        return study
    arm_folder = folder.parent if isinstance(study, SweepStudy) else folder     # a sweep's: <out>/<arm>/<point>
    arm = next((a for a in study.arms if a.name == arm_folder.name), None)
    if arm is None:
        raise StudyError([Problem(str(folder), f"the study has arms ({', '.join(a.name for a in study.arms)}): "
                                               "give one arm's folder (<out>/<arm>, a sweep's <out>/<arm>/<point>)")])
    if arm.source is not None:
        arm = replace(arm, practised_out=str(arm_folder.parent / "practised"))
    return resolved_arm(study.at_arm(arm))


def rederive(study: Study, folder: Path, out: Path) -> list[str]:
    """Write into ``out`` every output ``study`` derives from ``folder``'s trials; returns the files written
    (trials.csv among them: its rows read back and written again)."""
    rows = read_trials(folder)
    study = arm_of(point_of(study, Path(folder)), Path(folder))
    if study.trials_plan is not None:       # its measured trials per cell are the plan's: plan.json, never a pilot
        planned = Path(folder) if study.arm is None else Path(folder).parent     # arms share their plan
        if not (planned / "plan.json").exists():
            raise StudyError([Problem(str(planned), "the study plans its trials (`trials: {plan: ...}`), but the "
                                                    "folder holds no plan.json")])
        study = planned_study(study, planned)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_outputs(study, rows, choices_from_rows(study, rows), out)
    return sorted(p.name for p in out.iterdir() if p.is_file())


def table_figures(folder: Path, out: Path) -> dict[str, str]:
    """The figures ``folder``'s combinations.csv and practice.csv give (``figures.combination_figures``), drawn
    into ``out``; returns name -> file name."""
    folder = Path(folder)
    combos = read_csv(folder / "combinations.csv", CombinationRow)
    header = (folder / "practice.csv").read_text(encoding="ascii").split("\n", 1)[0].split(",")
    practice = read_csv(folder / "practice.csv", PracticeRoundRow if "round" in header else PracticeRow)
    tried = {m: sorted({p.gain for p in practice if p.mapping == m}) for m in ("fb", "ff")}
    Path(out).mkdir(parents=True, exist_ok=True)
    return combination_figures(combos, tried, Path(out))
