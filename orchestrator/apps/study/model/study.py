"""The resolved study: its subjects and combinations, and every trial it runs (``TrialSpec``), each with
the seed derived from the study seed and the trial's identity (never from the order it ran in)."""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

import yaml


from ....core.errors import ProblemsError
from ....core.seeds import derive_seed
from ..trial import Combination, TrialSpec
from .arms import Arm
from .gains import Extension, GainChoice, PracticeRound, practice_search

if TYPE_CHECKING:
    from ..population import DrawnSubject

PHASES = ("practice", "test")


class StudyError(ProblemsError):
    """A study file is wrong, or a result folder holds results of another study; nothing runs."""

    subject = "the study"
    shown = 8


Chain = tuple[tuple[tuple[str, str], ...], str]
"""The texts of a scenario file and every file it extends (path relative to their common folder, text),
and the scenario's own relative path: what a trial carries to its worker."""


@dataclass(frozen=True)
class Subject:
    id: int
    style: str
    mapping_order: tuple[str, ...]
    parameters: dict[str, Any]
    pilot: dict[str, float]
    note: str = ""


@dataclass(frozen=True)
class TrialsPlan:
    """``trials: {plan: ...}`` resolved: the measured trials per cell come from the planner's pilot
    (``planner.planned_study``), at most ``most``."""

    effect: float
    power: float
    pairs: int
    most: int
    needed: int | None = None
    """Once planned: the paired trials per cell the pilot asks for (the study runs ``min(needed, most)``)."""


@dataclass
class Study:
    path: Path
    name: str
    description: str
    seed: int
    lisa: list[str]
    """The sections in order: LISA off, on, or both."""
    tests: list[str]
    trials: int
    targets: dict[str, Any]
    practice_trials: int
    practice_gains: dict[str, list[float]]
    practice_targets: dict[str, Any]
    subjects: list[Subject]
    combinations: list[Combination]
    chains: dict[Combination, "Chain"] = field(repr=False)
    refs: dict[Combination, dict[str, str]] = field(repr=False)   # component -> built-in FMU name
    pairing: str = "none"
    """'sections': a trial's seed leaves the section out (its key says ``-paired-``), so the LISA-on and LISA-off
    trials of the same index meet the same target and noise."""
    extend: "Extension | None" = None
    """The gain search beyond the grid (``EXTEND_RULE``); None: the grid only."""
    population: "list[DrawnSubject] | None" = None
    """The drawn subjects when the file gives a population (``apps.study.population``): subjects.csv."""
    trials_plan: TrialsPlan | None = None
    """With ``trials: {plan: ...}``: the plan; ``trials`` is 0 until ``planner.planned_study`` sets it."""
    arms: tuple[Arm, ...] = ()
    """With ``arms:``, every arm in the order they run (``model.arms``); () for a study of one protocol."""
    arm: Arm | None = None
    """The arm this study runs (``at_arm``); None: the study as a whole (with ``arms``, it has no trials of its
    own) or a study without arms."""

    def subject(self, sid: int) -> Subject:
        return next(s for s in self.subjects if s.id == sid)

    def subset(self, subjects: list[int] | None = None, trials: int | None = None,
               practice_trials: int | None = None) -> "Study":
        """The same study on fewer subjects or trials (benchmarks, quick looks); trial seeds are unchanged."""
        keep = [s for s in self.subjects if subjects is None or s.id in subjects]
        combos = [c for c in self.combinations if any(c.subject == s.id for s in keep)]
        return replace(self, subjects=keep, combinations=combos, trials=trials or self.trials,
                       practice_trials=practice_trials or self.practice_trials,
                       chains={c: self.chains[c] for c in combos}, refs={c: self.refs[c] for c in combos})

    def at_arm(self, arm: Arm | str) -> "Study":
        """The study of one of its arms (by name, or an ``Arm`` with its gains resolved)."""
        if isinstance(arm, str):
            arm = next(a for a in self.arms if a.name == arm)
        return replace(self, arm=arm)

    @property
    def practises(self) -> bool:
        """Whether its combinations practise (every study but a fixed arm)."""
        return self.arm is None or self.arm.practises

    @property
    def total_trials(self) -> int:
        one_arm = sum(self.grid_trials(c) + self.trials for c in self.combinations)
        if self.arm is not None or not self.arms:
            return one_arm
        return sum(self.at_arm(a).total_trials for a in self.arms)

    def grid_trials(self, combo: Combination) -> int:
        """The practice trials of ``combo``'s grid (none in a fixed arm)."""
        return len(self.practice_gains[combo.mapping]) * self.practice_trials if self.practises else 0

    def practice_specs(self, combo: Combination) -> list[TrialSpec]:
        if not self.practises:
            return []
        return [self.trial_spec(combo, "practice", g, i) for g in self.practice_gains[combo.mapping]
                for i in range(1, self.practice_trials + 1)]

    def test_specs(self, combo: Combination, gain: float) -> list[TrialSpec]:
        return [self.trial_spec(combo, "test", gain, i) for i in range(1, self.trials + 1)]

    def practice_round_specs(self, combo: Combination, practice_round: "PracticeRound") -> list[TrialSpec]:
        """The trials of one round of ``combo``'s gain search (round 0: ``practice_specs``)."""
        return [self.trial_spec(combo, "practice", g, i) for g in practice_round.gains for i in practice_round.indices]

    def practice_search(self, combo: Combination, summary_of: Callable[[str], dict[str, Any] | None]
                        ) -> tuple[list["PracticeRound"], GainChoice | None]:
        """``combo``'s practice rounds as far as the stored summaries (``summary_of(key)``, None: not run) decide
        them, and its gain once the search has ended (None while a round's trials are missing). A fixed arm has
        no rounds: its gain is given (``comfortable`` None: nothing was practised)."""
        if not self.practises:
            assert self.arm is not None
            gain = self.arm.gain(combo.subject, self.subject(combo.subject).style, combo.mapping, combo.test)
            return [], None if gain is None else GainChoice(combo, gain, None, ())
        return practice_search(self, combo, summary_of)

    def trial_spec(self, combo: Combination, phase: str, gain: float, index: int) -> TrialSpec:
        """One trial of ``combo``: its key, seed and scenario (``phase``: practice, test, or plan for the
        planner's pilot trials; ``index`` from 1)."""
        # Practice seeds leave the gain out: every candidate gain meets the same targets and noise.
        # Paired studies leave the section out too: LISA on and off meet the same targets and noise.
        section = ("paired",) if self.pairing == "sections" else ("lisa", combo.lisa)
        seed = derive_seed(self.seed, "subject", str(combo.subject), *section, combo.mapping,
                           combo.test, phase, str(index))
        subject = self.subject(combo.subject)
        stem = f"{combo.key}-paired" if self.pairing == "sections" else combo.key
        if self.arm is not None:      # the arm is in the key, never in the seed: arms meet the same trials
            stem = self.arm.key_prefix + stem
        key = (f"{stem}-practice-g{gain!r}-{index:02d}" if phase == "practice"
               else f"{stem}-{phase}-{index:02d}")     # test; plan (the planner's pilot trials)
        files, base_rel = self.chains[combo]
        target = (self.practice_targets if phase == "practice" else self.targets)[combo.test]
        doc: dict[str, Any] = {
            "extends": Path(base_rel).name,
            "name": key,
            "seed": seed,
            "gain": float(gain),
            "target": target,
            "pilot": {"style": subject.style, **subject.pilot},
        }
        if subject.parameters:
            doc["parameters"] = dict(subject.parameters)
        text = yaml.safe_dump(doc, sort_keys=False, default_flow_style=None)
        rel = (Path(base_rel).parent / f"_trial_{key}.yaml").as_posix()
        return TrialSpec(key, combo, subject.style, phase, float(gain), index, seed, files, rel, text)
