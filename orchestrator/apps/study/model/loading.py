"""Reading a study file: its format (``schema``), then what the format alone cannot say, then one scenario of
every combination loaded, so a wrong parameter is found before anything runs (``load_study``)."""
from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from fmus import FMU_MODULES

from ....core.errors import Problem
from ....formats.scenario_yaml import ScenarioError, scenario_chain
from ....formats.yamlfile import (
    Located,
    YamlSyntaxError,
    load_located,
    validation_problems,
)
from ...paper import load_scenario
from .arms import Arm, given_gains
from .bounds import DEFAULT_MAX_TRIALS, size_problems
from ..trial import Combination, materialise
from .design import with_sweep
from .gains import Extension
from .schema import ExtendModel, StudyFile
from .study import Chain, Study, StudyError, Subject, TrialsPlan

def load_study(path: str | Path, max_trials: int = DEFAULT_MAX_TRIALS) -> Study:
    """Read and check a study file; raises StudyError listing every problem (every scenario it makes is loaded once).

    A study of more than ``max_trials`` trials (sweep points included) is refused before anything is laid out."""
    path = Path(path)
    located, model = _read_study_file(path)
    _check_size(located, model, max_trials)
    _check_file(located, model)
    combos = [Combination(s.id, sec, m, t) for s in model.subjects for sec in model.lisa
              for m in s.mapping_order if m in model.mappings for t in model.tests]
    study = Study(path=path, name=model.name, description=model.description, seed=model.seed,
                  lisa=list(model.lisa), tests=list(model.tests),
                  trials=model.trials if isinstance(model.trials, int) else 0,
                  targets=_targets(model.targets), practice_trials=model.practice.trials,
                  practice_gains={m: [float(g) for g in gs] for m, gs in model.practice.gains.items()},
                  practice_targets=_targets(model.practice.targets),
                  subjects=[Subject(s.id, s.style, tuple(s.mapping_order), dict(s.parameters),
                                    {k: float(v) for k, v in s.pilot.items()}, s.note) for s in model.subjects],
                  combinations=combos, chains=_scenario_chains(path, located, model, combos), refs={},
                  pairing=model.pairing, extend=_extension(model.practice.extend),
                  population=model._population, trials_plan=_trials_plan(model), arms=_arms(model))
    problems = [Problem(located.where("targets"), f"targets.{t}: give the {t} test's targets")
                for t in study.tests if t not in study.targets or t not in study.practice_targets]
    if not problems:       # a scenario of a test without targets cannot be made, nor checked
        problems = _check_scenarios(study, located.where("scenario"))
    if problems:
        raise StudyError(problems)
    return study if model.sweep is None else with_sweep(study, located, model.sweep)


def _read_study_file(path: Path) -> tuple[Located, "StudyFile"]:
    try:
        located = load_located(path)
    except FileNotFoundError:
        raise StudyError([Problem("", f"study file {path} does not exist")]) from None
    except YamlSyntaxError as e:
        raise StudyError([e.problem]) from None
    try:
        return located, StudyFile.model_validate(located.data if isinstance(located.data, dict) else {})
    except ValidationError as e:
        raise StudyError(validation_problems(located, e)) from None


def _check_size(located: Located, model: "StudyFile", max_trials: int) -> None:
    problems = size_problems(located, model, max_trials)
    if problems:
        raise StudyError(problems)


def _check_file(located: Located, model: "StudyFile") -> None:
    """What the file format alone cannot say: unique subjects, gains for every mapping used, no repeats."""
    problems: list[Problem] = []
    ids = [s.id for s in model.subjects]
    for i, s in enumerate(model.subjects):
        if ids.count(s.id) > 1:
            problems.append(Problem(located.where("subjects", i, "id"), f"subjects[{i}].id: subject {s.id} "
                                                                       "appears more than once"))
    for m in model.mappings:
        if not model.practice.gains.get(m):
            problems.append(Problem(located.where("practice", "gains"), f"practice.gains.{m}: the study uses "
                                                                        f"the {m.upper()} mapping: give its candidate gains"))
    for m, gains in model.practice.gains.items():
        if any(g <= 0 for g in gains) or len(set(gains)) != len(gains):
            problems.append(Problem(located.where("practice", "gains", m), f"practice.gains.{m}: give distinct "
                                                                           "positive gains"))
    ext = model.practice.extend
    for m, floor in ({} if ext is None else ext.floor).items():
        if not 0 < floor <= min(model.practice.gains.get(m) or [math.inf]):
            problems.append(Problem(located.where("practice", "extend", "floor"), f"practice.extend.floor.{m}: "
                                    f"give a positive gain at or below the grid's lowest (got {floor})"))
    problems += _plan_problems(located, model)
    problems += _arms_problems(located, model)
    for key in ("lisa", "tests", "mappings"):
        values = getattr(model, key)
        if not values or len(set(values)) != len(values):
            problems.append(Problem(located.where(key), f"{key}: give each at most once, at least one"))
    if problems:
        raise StudyError(problems)


def _trials_plan(model: "StudyFile") -> TrialsPlan | None:
    if isinstance(model.trials, int):
        return None
    plan = model.trials.plan
    return TrialsPlan(float(plan.effect), float(plan.power), plan.pairs, plan.max)


def _plan_problems(located: Located, model: "StudyFile") -> list[Problem]:
    """A plan sees a LISA on - off difference on paired seeds: the study must pair both sections, at one point."""
    if isinstance(model.trials, int):
        return []
    wrong = []
    if model.pairing != "sections" or set(model.lisa) != {"off", "on"}:
        wrong.append("the plan counts paired LISA on - off trials: give `pairing: sections` and `lisa: [off, on]`")
    if model.sweep is not None:
        wrong.append("a sweep plans at one point: give the sweep a number of trials (plan the study without "
                     "sweep: with `teleop study --plan`)")
    return [Problem(located.where("trials"), f"trials.plan: {w}") for w in wrong]


def _arms(model: "StudyFile") -> tuple[Arm, ...]:
    if model.arms is None:
        return ()
    fixed = model.arms.fixed
    arms = [Arm("practised")] if model.arms.practised is not None else []
    if fixed is not None:
        arms.append(Arm("fixed", given_gains(fixed.gains, list(model.tests)) if fixed.gains else (), fixed.source))
    return tuple(arms)


def _arms_problems(located: Located, model: "StudyFile") -> list[Problem]:
    """Arms compare gain protocols on the same trials: paired sections, and a fixed arm's gains all known."""
    arms = model.arms
    if arms is None:
        return []
    wrong: list[tuple[tuple[Any, ...], str]] = []
    if arms.practised is None and arms.fixed is None:
        wrong.append((("arms",), "arms: give `practised: {}`, `fixed: {...}` or both"))
    if model.pairing != "sections":
        wrong.append((("arms",), "arms: arms compare the same trials: give `pairing: sections`"))
    fixed = arms.fixed
    if fixed is not None and fixed.source is not None:
        if arms.practised is None:
            wrong.append((("arms", "fixed"), f"arms.fixed.from: {fixed.source} takes the practised arm's choice: "
                                             "give `practised: {}` too, or the fixed arm its `gains:`"))
        if fixed.source not in model.lisa:
            wrong.append((("arms", "fixed"), f"arms.fixed.from: the study has no LISA-{fixed.source} section "
                                             f"(lisa: {model.lisa})"))
    if fixed is not None and fixed.gains is not None:
        styles = sorted({s.style for s in model.subjects})
        missing = [f"{style}.{mapping}" + ("" if not isinstance(by.get(mapping), dict) else f".{test}")
                   for style in styles for mapping in model.mappings for test in model.tests
                   for by in [fixed.gains.get(style, {})]
                   if by.get(mapping) is None or (isinstance(by[mapping], dict) and test not in by[mapping])]
        if missing:
            wrong.append((("arms", "fixed", "gains"), f"arms.fixed.gains: give a gain for {', '.join(missing)} "
                                                      "(every style, mapping and test the study runs)"))
    return [Problem(located.where(*where), text) for where, text in wrong]


def _scenario_chains(path: Path, located: Located, model: "StudyFile", combos: list[Combination]
                     ) -> dict[Combination, Chain]:
    where = located.where("scenario")
    chains: dict[Combination, Chain] = {}
    by_file: dict[Path, Chain] = {}
    problems: list[Problem] = []
    for combo in combos:
        try:
            file = path.parent / model.scenario.format(test=combo.test, mapping=combo.mapping, lisa=combo.lisa)
        except (KeyError, IndexError, ValueError) as e:
            raise StudyError([Problem(where, f"scenario: a template with {{test}}, {{mapping}}, {{lisa}}; "
                                             f"got {model.scenario!r} ({e})")]) from None
        file = file.resolve()
        if file not in by_file:
            try:
                chain = scenario_chain(file)
            except ScenarioError as e:
                problems += [Problem(p.where or where, p.message) for p in e.problems]
                continue
            root = Path(os.path.commonpath([p.parent for p in chain]))
            by_file[file] = (tuple((p.relative_to(root).as_posix(), p.read_text(encoding="utf-8")) for p in chain),
                             file.relative_to(root).as_posix())
        chains[combo] = by_file[file]
    if problems:
        raise StudyError(problems)
    return chains


def _check_scenarios(study: Study, where: str) -> list[Problem]:
    """Load one scenario of each subject and combination: a wrong parameter is found before anything runs."""
    problems = []
    with tempfile.TemporaryDirectory(prefix="teleop-study-check-") as tmp:
        for combo in study.combinations:
            spec = study.practice_specs(combo)[0]
            try:
                scenario = load_scenario(materialise(spec, Path(tmp) / combo.key))
            except ScenarioError as e:
                problems += [Problem(where if tmp in p.where else p.where,
                                     f"subject {combo.subject}, {combo.key}: {p.message}") for p in e.problems]
                continue
            refs = {}
            for name, c in scenario.structure.components.items():
                if c.kind != "fmu" or c.ref not in FMU_MODULES:
                    problems.append(Problem(where, f"{combo.key}: component '{name}' is {c.kind} {c.ref!r}; "
                                                   f"a study runs the built-in FMUs only ({', '.join(FMU_MODULES)})"))
                refs[name] = c.ref
            study.refs[combo] = refs
    return problems


def _targets(targets: dict[str, Any]) -> dict[str, Any]:
    return {t: v if isinstance(v, str) else v.model_dump(exclude_none=True) for t, v in targets.items()}


def _extension(model: "ExtendModel | None") -> Extension | None:
    if model is None:
        return None
    return Extension(float(model.factor), model.max_steps, model.max_trials,
                     {m: float(f) for m, f in model.floor.items()}, model.retry_top)
