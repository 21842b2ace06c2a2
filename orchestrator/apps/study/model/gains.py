"""A combination's gain: the choice among the candidate gains practised (``GAIN_RULE``, ``choose_gain``) and,
with ``practice.extend``, the search beyond the grid in rounds (``EXTEND_RULE``, ``practice_search``).

The search reads of a study only what ``PracticePlan`` names, so it stands apart from the study file."""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Callable, Protocol

from ..trial import Combination, TrialSpec

GAIN_RULE = (
    "The pilot tries every candidate gain of the mapping on the same practice targets (same seeds, so the "
    "gains are compared on equal terms). A gain is comfortable when every practice trial with it was "
    "completed (no fall, no timeout). The pilot keeps the comfortable gain with the shortest mean practice "
    "completion time; when no gain is comfortable, the one with the fewest failed practice trials, then "
    "the shortest mean completion time of those it completed; ties go to the lower gain. (A tilt limit "
    "would add nothing: the pilot never asks for more tilt than its style's range.)"
)
"""The gain choice, in words; ``choose_gain`` is this rule, and the report quotes it."""


@dataclass(frozen=True)
class CandidateScore:
    gain: float
    trials: int
    completed: int
    mean_time: float | None
    comfortable: bool


@dataclass(frozen=True)
class GainChoice:
    combination: Combination
    gain: float
    comfortable: bool | None
    """Whether the gain was comfortable in practice; None where nothing was practised (a fixed arm)."""
    candidates: tuple[CandidateScore, ...]
    rounds: tuple[int, ...] = ()
    """With ``practice.extend``: the round each candidate's scored trials ran in (parallel to ``candidates``)."""
    retried: tuple[tuple[int, CandidateScore], ...] = ()
    """With ``practice.extend``: (round, score) of each first attempt a retry replaced."""
    stop: str = ""
    """With ``practice.extend`` and the gain at an end of what was practised, why the search stopped there:
    'steps' or 'trials' (the budget ran out), 'floor' (the next gain down is below ``floor``), 'uncomfortable'
    (no gain practised was comfortable: the search steps outward only from a comfortable choice)."""


def _score(gain: float, summaries: list[dict[str, Any]]) -> CandidateScore:
    times = [s["completion_time"] for s in summaries if s["outcome"] == "completed"]
    n = len(summaries)
    return CandidateScore(gain, n, len(times), math.fsum(times) / len(times) if times else None, len(times) == n)


def choose_gain(combo: Combination, practice: dict[float, list[dict[str, Any]]]) -> GainChoice:
    """``GAIN_RULE`` over the practice summaries of each candidate gain."""
    scores = [_score(gain, practice[gain]) for gain in sorted(practice)]
    best = min(scores, key=lambda c: (c.trials - c.completed, math.inf if c.mean_time is None else c.mean_time,
                                      c.gain))
    return GainChoice(combo, best.gain, best.comfortable, tuple(scores))


# --- the gain search beyond the grid (practice.extend) ---------------------------------------------
EXTEND_RULE = (
    "Then the search brackets: while the chosen gain is comfortable and the highest (lowest) gain practised, the "
    "pilot practises "
    "the next gain outward, {factor:g} times the highest (1/{factor:g} of the lowest, not below {floor}), on the "
    "same practice seeds, and chooses again by the same rule among every gain practised; at most {max_steps} "
    "such step(s) and {max_trials} extra practice trial(s) per combination.{retry}"
)
"""The extension of ``GAIN_RULE`` in words (``gain_rule``), for studies with ``practice.extend``."""

RETRY_RULE = (
    " When no gain is comfortable, before the choice falls on one that is not, the highest gain practised, if it "
    "failed, is tried once more on as many fresh practice trials (the next indices' seeds) and scored on those "
    "alone: a fall at the top of the range may be chance, a timeout at its bottom is not."
)

@dataclass(frozen=True)
class Extension:
    """``practice.extend`` resolved: the budget is per combination, so no combination's search depends on
    another's (nor on the order trials finish in, nor on ``Study.subset``)."""

    factor: float
    max_steps: int
    max_trials: int
    floor: dict[str, float]
    retry_top: bool


@dataclass(frozen=True)
class PracticeRound:
    """One batch of a combination's gain search: round 0 is the grid; each later round one or two gains
    outward, or a retry of the top gain on the next practice indices."""

    number: int
    gains: tuple[float, ...]
    indices: tuple[int, ...]
    retry: bool = False


class PracticePlan(Protocol):
    """What the gain search reads of a study (``Study`` is one)."""

    practice_gains: dict[str, list[float]]
    practice_trials: int
    extend: Extension | None

    def practice_round_specs(self, combo: Combination, practice_round: PracticeRound) -> list[TrialSpec]: ...


def gain_rule(study: PracticePlan) -> str:
    """``GAIN_RULE``, and with ``practice.extend`` the search beyond the grid, in words."""
    ext = study.extend
    if ext is None:
        return GAIN_RULE
    floor = ", ".join(f"{m.upper()} {f:g}" for m, f in sorted(ext.floor.items())) or "no bound"
    return GAIN_RULE + " " + EXTEND_RULE.format(factor=ext.factor, floor=floor, max_steps=ext.max_steps,
                                                max_trials=ext.max_trials,
                                                retry=RETRY_RULE if ext.retry_top else "")


def practice_search(study: PracticePlan, combo: Combination, summary_of: Callable[[str], dict[str, Any] | None]
                    ) -> tuple[list[PracticeRound], GainChoice | None]:
    """Rebuild ``combo``'s rounds from the stored summaries, in order: each round's results decide the next, so
    a resumed study plans the same rounds. Returns the rounds and, once the search has ended, the choice."""
    rounds = [PracticeRound(0, tuple(study.practice_gains[combo.mapping]), tuple(range(1, study.practice_trials + 1)))]
    attempts: dict[float, tuple[int, list[dict[str, Any]]]] = {}
    first: dict[float, tuple[int, list[dict[str, Any]]]] = {}
    while True:
        last = rounds[-1]
        summaries = [summary_of(s.key) for s in study.practice_round_specs(combo, last)]
        if any(s is None for s in summaries):
            return rounds, None
        n = len(last.indices)
        for i, gain in enumerate(last.gains):
            if gain in attempts:
                first[gain] = attempts[gain]
            attempts[gain] = (last.number, [s for s in summaries[i * n:(i + 1) * n] if s is not None])
        base = choose_gain(combo, {g: sums for g, (_, sums) in attempts.items()})
        choice = replace(base, rounds=tuple(attempts[c.gain][0] for c in base.candidates),
                         retried=tuple((r, _score(g, sums)) for g, (r, sums) in sorted(first.items())))
        if study.extend is None:
            return rounds, base
        step = _next_round(study, study.extend, combo, rounds, choice)
        if isinstance(step, PracticeRound):
            rounds.append(step)
            continue
        return rounds, replace(choice, stop=step)


def _next_round(study: PracticePlan, ext: Extension, combo: Combination, rounds: list[PracticeRound],
                choice: GainChoice) -> PracticeRound | str:
    """The next round of a search, or why there is none ('' when the choice is inside what was practised)."""
    n = study.practice_trials
    used = sum(len(r.gains) * len(r.indices) for r in rounds[1:])
    retry = _retry_round(ext, rounds, choice, n, used)
    if retry is not None:
        return retry
    top, low = max(c.gain for c in choice.candidates), min(c.gain for c in choice.candidates)
    if choice.gain not in (top, low):
        return ""
    if not choice.comfortable:      # failures alone (all tied, say: every gain timed out) point nowhere
        return "uncomfortable"
    new = [top * ext.factor] if choice.gain == top else []
    if choice.gain == low and low / ext.factor >= ext.floor.get(combo.mapping, 0.0):
        new.append(low / ext.factor)
    if not new:
        return "floor"
    if sum(1 for r in rounds[1:] if not r.retry) >= ext.max_steps:
        return "steps"
    if used + len(new) * n > ext.max_trials:
        return "trials"
    return PracticeRound(len(rounds), tuple(sorted(new)), tuple(range(1, n + 1)))


def _retry_round(ext: Extension, rounds: list[PracticeRound], choice: GainChoice, n: int,
                 used: int) -> PracticeRound | None:
    """``RETRY_RULE``: the top gain once more on the next ``n`` practice indices, when no gain was comfortable,
    the top one failed, it was not retried yet and the budget has room."""
    scores = {c.gain: c for c in choice.candidates}
    top = max(scores)
    retried = {g for r in rounds if r.retry for g in r.gains}
    if (ext.retry_top and not choice.comfortable and scores[top].completed < scores[top].trials
            and top not in retried and used + n <= ext.max_trials):
        return PracticeRound(len(rounds), (top,), tuple(range(n + 1, 2 * n + 1)), retry=True)
    return None
