"""A study file and the study it describes: the paper's protocol (sec. IV) on synthetic subjects.

A study file names the subjects (synthetic pilots: a style and the parameters that make each
one a person of its own), the sections (LISA off, then on), each subject's mapping order, the
tests, the practice (candidate gains, a few trials each) and the number of measured trials.
For every combination (subject, section, mapping, test) the pilot first practises: it tries
every candidate gain on the same practice targets and keeps one by ``GAIN_RULE``; then the gain
is fixed and the measured trials follow, each on its own seeded random target.

Two options, off by default (docs/study.md): ``pairing: sections`` leaves the section out of the
seeds, so LISA-on and LISA-off trials pair up; ``practice.extend`` makes the practice a search in
rounds (``practice_search``) that steps outward from a grid end while the choice sits there.

Every trial is one run of a scenario generated from the study's per-combination scenario file
(``TrialSpec``). Its seed is derived from the study seed and the trial's identity (never from the
order it ran in), so a trial's result is the same whichever process, pool or cluster ran it.

One concern per module: ``schema`` (the file's format), ``loading`` (``load_study``: the file read and
checked), ``study`` (the resolved study and its trials), ``design`` (design sweeps), ``gains`` (the gain
choice and the search beyond the grid), ``arms`` (gain protocols side by side). The names below are the package's public ones.
"""
from __future__ import annotations

from ..trial import Combination, TrialSpec
from .arms import ARMS, ARMS_RULE, Arm
from .design import STUDY_SETS, SWEEP_RULE, SweepAxis, SweepStudy, with_sweep
from .gains import (
    EXTEND_RULE,
    GAIN_RULE,
    RETRY_RULE,
    CandidateScore,
    Extension,
    GainChoice,
    PracticePlan,
    PracticeRound,
    choose_gain,
    gain_rule,
    practice_search,
)
from .loading import load_study
from .schema import LisaState, MappingName, StudyFile, TestName
from .study import PHASES, Chain, Study, StudyError, Subject, TrialsPlan

__all__ = ["ARMS", "ARMS_RULE", "Arm", "CandidateScore", "Chain", "Combination", "EXTEND_RULE", "Extension", "GAIN_RULE", "GainChoice",
           "LisaState", "MappingName", "PHASES", "PracticePlan", "PracticeRound", "RETRY_RULE", "STUDY_SETS",
           "SWEEP_RULE", "Study", "StudyError", "StudyFile", "Subject", "SweepAxis", "SweepStudy", "TestName",
           "TrialSpec", "TrialsPlan", "choose_gain", "gain_rule", "load_study", "practice_search", "with_sweep"]
