"""Studies: the paper's protocol (sec. IV) in one file, run here or on a Dask cluster.

A study file names the subjects (synthetic pilots: a style and the parameters
that make each one a person of its own), the sections (LISA off, then on),
each subject's mapping order, the tests, the practice (candidate gains, a few
trials each) and the number of measured trials. For every combination
(subject, section, mapping, test) the pilot first practises: it tries every
candidate gain on the same practice targets and keeps one by ``GAIN_RULE``;
then the gain is fixed and the measured trials follow, each on its own seeded
random target.

Every trial is one ``run_trial`` of a scenario generated from the study's
per-combination scenario file. Its seed is derived from the study seed and the
trial's identity (never from the order it ran in), so a trial's result is the
same whichever process, pool or cluster ran it, and whenever. Results are
stored one file per trial as they come in (``trials/<key>.json``); a study run
again on the same folder reuses them and runs only what is missing.

Execution: serially in this process (``workers=1``), a process pool over the
cores (default), or a Dask distributed cluster (``scheduler=ADDRESS``). Trials
are sent as plain data: the scenario texts travel with them, so workers need
the same teleop-cosim installed and nothing else; every result's FMU sha256s
and the digest of the code that ran it are checked against this machine's.
"""
from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import math
import multiprocessing
import os
import sys
import tempfile
import time
from collections import deque
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Literal, Union

import yaml
from pydantic import BaseModel, ConfigDict, PositiveInt, ValidationError, field_validator

from fmus import FMU_MODULES
from fmus.models.noise import derive_seed
from fmus.models.pilot import STYLE_FIELDS, STYLES

from .component import TeleopError
from .scenario import ScenarioError, TargetModel, _expected, load_scenario
from .structure import Problem
from .study_trial import Combination, TrialSpec, _materialise, code_digest, execute_trial
from .yamlfile import YamlSyntaxError, load_located

Section = Literal["off", "on"]
MappingName = Literal["fb", "ff"]
TestName = Literal["position", "velocity"]
PHASES = ("practice", "test")

GAIN_RULE = (
    "The pilot tries every candidate gain of the mapping on the same practice targets (same seeds, so the "
    "gains are compared on equal terms). A gain is comfortable when every practice trial with it was "
    "completed (no fall, no timeout). The pilot keeps the comfortable gain with the shortest mean practice "
    "completion time; when no gain is comfortable, the one with the fewest failed practice trials, then "
    "the shortest mean completion time of those it completed; ties go to the lower gain. (A tilt limit "
    "would add nothing: the pilot never asks for more tilt than its style's range.)"
)
"""The gain choice, in words; ``choose_gain`` is this rule, and the report quotes it."""


class StudyError(TeleopError):
    """A study file is wrong, or a result folder holds results of another study; nothing runs."""

    SHOWN = 8

    def __init__(self, problems: list[Problem]) -> None:
        self.problems = problems
        shown = problems if len(problems) <= self.SHOWN else [
            *problems[:self.SHOWN - 2], Problem("", f"... and {len(problems) - self.SHOWN + 1} more like these"),
            problems[-1]]
        lines = "\n".join(f"  {p}" for p in shown)
        super().__init__(f"{len(problems)} problem{'s' if len(problems) != 1 else ''} in the study:\n{lines}")


class StudyRunError(TeleopError):
    """A study stopped while running (a worker failed or ran other FMU builds); what is stored stays."""


# --- the study file ----------------------------------------------------------------------------
class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)


def _on_off(v: Any) -> Any:
    # YAML 1.1 reads on/off as booleans: take them back as the section names.
    if isinstance(v, bool):
        return "on" if v else "off"
    return v


TargetSpec = Union[TargetModel, Literal["random"]]


class SubjectModel(_Strict):
    id: PositiveInt
    style: str
    mapping_order: list[MappingName] = ["fb", "ff"]
    parameters: dict[str, Union[bool, int, float, str]] = {}
    pilot: dict[str, Union[int, float]] = {}
    note: str = ""

    @field_validator("style")
    @classmethod
    def _known_style(cls, v: str) -> str:
        if v not in STYLES:
            raise ValueError(f"unknown pilot style {v!r}; known: {', '.join(STYLES)}")
        return v

    @field_validator("pilot")
    @classmethod
    def _known_fields(cls, v: dict[str, float]) -> dict[str, float]:
        unknown = [k for k in v if k not in STYLE_FIELDS]
        if unknown:
            raise ValueError(f"unknown pilot parameter {', '.join(unknown)}; known: {', '.join(STYLE_FIELDS)}")
        return v

    @field_validator("mapping_order")
    @classmethod
    def _each_once(cls, v: list[str]) -> list[str]:
        if len(set(v)) != len(v) or not v:
            raise ValueError("give each mapping (fb, ff) at most once, at least one")
        return v


class PracticeModel(_Strict):
    trials: PositiveInt
    gains: dict[MappingName, list[Union[int, float]]]
    targets: dict[TestName, TargetSpec] = {"position": "random", "velocity": "random"}


class StudyFile(_Strict):
    name: str
    description: str = ""
    seed: int
    scenario: str
    sections: list[Section]
    mappings: list[MappingName] = ["fb", "ff"]
    tests: list[TestName]
    trials: PositiveInt
    targets: dict[TestName, TargetSpec] = {"position": "random", "velocity": "random"}
    practice: PracticeModel
    subjects: list[SubjectModel]

    @field_validator("sections", mode="before")
    @classmethod
    def _section_names(cls, v: Any) -> Any:
        return [_on_off(x) for x in v] if isinstance(v, list) else v


# --- the resolved study ------------------------------------------------------------------------
@dataclass(frozen=True)
class Subject:
    id: int
    style: str
    mapping_order: tuple[str, ...]
    parameters: dict[str, Any]
    pilot: dict[str, float]
    note: str = ""


@dataclass
class Study:
    path: Path
    name: str
    description: str
    seed: int
    sections: list[str]
    tests: list[str]
    trials: int
    targets: dict[str, Any]
    practice_trials: int
    practice_gains: dict[str, list[float]]
    practice_targets: dict[str, Any]
    subjects: list[Subject]
    combinations: list[Combination]
    chains: dict[Combination, tuple[tuple[tuple[str, str], ...], str]] = field(repr=False)
    refs: dict[Combination, dict[str, str]] = field(repr=False)   # component -> built-in FMU name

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

    @property
    def total_trials(self) -> int:
        return sum(len(self.practice_gains[c.mapping]) * self.practice_trials + self.trials
                   for c in self.combinations)

    def practice_specs(self, combo: Combination) -> list[TrialSpec]:
        return [self._spec(combo, "practice", g, i) for g in self.practice_gains[combo.mapping]
                for i in range(1, self.practice_trials + 1)]

    def test_specs(self, combo: Combination, gain: float) -> list[TrialSpec]:
        return [self._spec(combo, "test", gain, i) for i in range(1, self.trials + 1)]

    def _spec(self, combo: Combination, phase: str, gain: float, index: int) -> TrialSpec:
        # Practice seeds leave the gain out: every candidate gain meets the same targets and noise.
        seed = derive_seed(self.seed, "subject", str(combo.subject), "lisa", combo.section, combo.mapping,
                           combo.test, phase, str(index))
        subject = self.subject(combo.subject)
        key = (f"{combo.key}-practice-g{gain!r}-{index:02d}" if phase == "practice"
               else f"{combo.key}-test-{index:02d}")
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


def _chain(path: Path, where: str, problems: list[Problem]) -> list[Path]:
    """The scenario file and every file it extends, outermost last."""
    chain: list[Path] = []
    while True:
        path = path.resolve()
        if path in chain or not path.is_file():
            problems.append(Problem(where, f"scenario file {path} does not exist" if not path.is_file()
                                    else f"'extends' makes a cycle through {path}"))
            return []
        chain.append(path)
        try:
            data = yaml.safe_load(path.read_text(encoding="utf-8"))
        except yaml.YAMLError as e:
            problems.append(Problem(str(path), f"not valid YAML: {e}"))
            return []
        parent = data.get("extends") if isinstance(data, dict) else None
        if not parent:
            return chain
        path = path.parent / parent


def load_study(path: str | Path) -> Study:
    """Read and check a study file; raises StudyError listing every problem (every scenario it makes is loaded once)."""
    path = Path(path)
    try:
        located = load_located(path)
    except FileNotFoundError:
        raise StudyError([Problem("", f"study file {path} does not exist")]) from None
    except YamlSyntaxError as e:
        raise StudyError([Problem(f"{e.path}:{e.line}" if e.line else str(e.path), str(e).split(": ", 1)[-1])]) \
            from None
    try:
        model = StudyFile.model_validate(located.data if isinstance(located.data, dict) else {})
    except ValidationError as e:
        problems = []
        for err in e.errors():
            keys = tuple(k for k in err["loc"] if not (isinstance(k, str) and (k[:1].isupper() or "[" in k)))
            problems.append(Problem(located.where(*keys), f"{'.'.join(map(str, keys))}: {_expected(err)}"))
        raise StudyError(problems) from None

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
    for key in ("sections", "tests", "mappings"):
        values = getattr(model, key)
        if not values or len(set(values)) != len(values):
            problems.append(Problem(located.where(key), f"{key}: give each at most once, at least one"))
    if problems:
        raise StudyError(problems)

    combos = [Combination(s.id, sec, m, t) for s in model.subjects for sec in model.sections
              for m in s.mapping_order if m in model.mappings for t in model.tests]
    chains: dict[Combination, tuple[tuple[tuple[str, str], ...], str]] = {}
    by_file: dict[Path, tuple[tuple[tuple[str, str], ...], str]] = {}
    where = located.where("scenario")
    for combo in combos:
        try:
            file = path.parent / model.scenario.format(test=combo.test, mapping=combo.mapping, lisa=combo.section)
        except (KeyError, IndexError, ValueError) as e:
            raise StudyError([Problem(where, f"scenario: a template with {{test}}, {{mapping}}, {{lisa}}; "
                                             f"got {model.scenario!r} ({e})")]) from None
        file = file.resolve()
        if file not in by_file:
            chain = _chain(file, where, problems)
            if not chain:
                continue
            root = Path(os.path.commonpath([p.parent for p in chain]))
            by_file[file] = (tuple((p.relative_to(root).as_posix(), p.read_text(encoding="utf-8")) for p in chain),
                             file.relative_to(root).as_posix())
        chains[combo] = by_file[file]
    if problems:
        raise StudyError(problems)

    study = Study(path=path, name=model.name, description=model.description, seed=model.seed,
                  sections=list(model.sections), tests=list(model.tests), trials=model.trials,
                  targets=_targets(model.targets), practice_trials=model.practice.trials,
                  practice_gains={m: [float(g) for g in gs] for m, gs in model.practice.gains.items()},
                  practice_targets=_targets(model.practice.targets),
                  subjects=[Subject(s.id, s.style, tuple(s.mapping_order), dict(s.parameters),
                                    {k: float(v) for k, v in s.pilot.items()}, s.note) for s in model.subjects],
                  combinations=combos, chains=chains, refs={})
    for t in study.tests:
        if t not in study.targets or t not in study.practice_targets:
            problems.append(Problem(located.where("targets"), f"targets.{t}: give the {t} test's targets"))
    # Load one scenario of each subject and combination: a wrong parameter is found before anything runs.
    with tempfile.TemporaryDirectory(prefix="teleop-study-check-") as tmp:
        for combo in combos:
            spec = study.practice_specs(combo)[0]
            try:
                scenario = load_scenario(_materialise(spec, Path(tmp) / combo.key))
            except ScenarioError as e:
                for p in e.problems:
                    problems.append(Problem(where if tmp in p.where else p.where,
                                            f"subject {combo.subject}, {combo.key}: {p.message}"))
                continue
            refs = {}
            for name, c in scenario.structure.components.items():
                if c.kind != "fmu" or c.ref not in FMU_MODULES:
                    problems.append(Problem(where, f"{combo.key}: component '{name}' is {c.kind} {c.ref!r}; "
                                                   f"a study runs the built-in FMUs only ({', '.join(FMU_MODULES)})"))
                refs[name] = c.ref
            study.refs[combo] = refs
    if problems:
        raise StudyError(problems)
    return study


def _targets(targets: dict[str, Any]) -> dict[str, Any]:
    return {t: v if isinstance(v, str) else v.model_dump(exclude_none=True) for t, v in targets.items()}


# --- gain choice ---------------------------------------------------------------------------------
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
    comfortable: bool
    candidates: tuple[CandidateScore, ...]


def choose_gain(combo: Combination, practice: dict[float, list[dict[str, Any]]]) -> GainChoice:
    """``GAIN_RULE`` over the practice summaries of each candidate gain."""
    scores = []
    for gain in sorted(practice):
        times = [s["completion_time"] for s in practice[gain] if s["outcome"] == "completed"]
        n = len(practice[gain])
        scores.append(CandidateScore(gain, n, len(times), math.fsum(times) / len(times) if times else None,
                                     len(times) == n))
    best = min(scores, key=lambda c: (c.trials - c.completed, math.inf if c.mean_time is None else c.mean_time,
                                      c.gain))
    return GainChoice(combo, best.gain, best.comfortable, tuple(scores))


# --- execution ---------------------------------------------------------------------------------
class SerialExecutor(cf.Executor):
    """Runs each submitted call at once, in this process; a finished Future comes back."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> cf.Future:
        future: cf.Future = cf.Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as e:  # noqa: BLE001 - handed to the caller through the Future
            if isinstance(e, KeyboardInterrupt):
                raise
            future.set_exception(e)
        return future


@dataclass
class StudyRun:
    out: Path
    total: int
    ran: int
    reused: int
    failures: int
    seconds: float
    executor: str


class _Store:
    """The result folder: one JSON record per trial, and an append-only journal of what ran."""

    def __init__(self, out: Path) -> None:
        self.out = out
        self.trials = out / "trials"
        self.trials.mkdir(parents=True, exist_ok=True)
        self._journal: Any = None           # opened at the first event: a study refused writes nothing

    def load(self) -> dict[str, dict[str, Any]]:
        records = {}
        for path in sorted(self.trials.glob("*.json")):
            try:
                records[path.stem] = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, json.JSONDecodeError) as e:
                raise StudyError([Problem(str(path), f"not a trial record ({e}); delete it and run again")]) \
                    from None
        return records

    def save(self, record: dict[str, Any]) -> None:
        from .results import write_json

        write_json(self.trials / f"{record['key']}.json", record)

    def log(self, event: str, **data: Any) -> None:
        if self._journal is None:
            self._journal = open(self.out / "journal.jsonl", "a", encoding="utf-8")
        self._journal.write(json.dumps({"event": event, "time": time.time(), **data}) + "\n")
        self._journal.flush()

    def close(self) -> None:
        if self._journal is not None:
            self._journal.close()


def read_journal(out: Path) -> list[dict[str, Any]]:
    """The events of every run on a result folder (a line cut short by a kill is skipped)."""
    events = []
    path = out / "journal.jsonl"
    if path.exists():
        for line in path.read_text(encoding="utf-8").splitlines():
            try:
                events.append(json.loads(line))
            except json.JSONDecodeError:
                continue
    return events


def expected_fmus() -> dict[str, str]:
    """sha256 of this machine's build of every built-in FMU (building what is missing)."""
    from fmus.build import ensure_fmus

    from .fmu_component import file_sha256

    return {name: file_sha256(p) for name, p in ensure_fmus().items()}


def _check_builds(study: Study, spec: TrialSpec, record: dict[str, Any], expected: dict[str, str]) -> str | None:
    """Why a record was not made by this machine's FMU builds and trial code, or None if it was."""
    ex = record.get("execution", {})
    where = f"(host {ex.get('host')}, pid {ex.get('pid')})"
    for comp, ref in study.refs[spec.combination].items():
        got = record["summary"]["fmus"].get(comp)
        if got != expected[ref]:
            return (f"trial {spec.key} ran component '{comp}' on FMU {ref} with sha256 {str(got)[:16]}... {where}, "
                    f"but this machine's build is {expected[ref][:16]}...; the worker runs other teleop-cosim "
                    "sources: install the same version there")
    if record.get("code_sha256") != code_digest():
        return (f"trial {spec.key} was run by other teleop-cosim trial code {where} (sha256 "
                f"{(record.get('code_sha256') or 'not recorded')[:16]}..., here {code_digest()[:16]}...): install "
                "the same version there")
    return None


def run_study(study: Study, out: Path, *, workers: int | None = None, scheduler: str | None = None,
              progress: bool = True) -> StudyRun:
    """Run every trial not yet stored in ``out``, then write the tables, figures and report.

    ``workers=1`` runs serially in this process; otherwise a process pool of ``workers``
    (default: the cores), or the Dask cluster at ``scheduler``. The results do not depend on which.
    """
    from .analysis import trial_row, write_outputs

    out = Path(out)
    store = _Store(out)
    t0 = time.perf_counter()
    expected = expected_fmus()
    stored = store.load()

    # Plan what the stored records allow: practice of every combination, then each one's trials.
    specs: dict[str, TrialSpec] = {}
    choices: dict[Combination, GainChoice] = {}

    def plan_practice(combo: Combination) -> list[TrialSpec]:
        new = study.practice_specs(combo)
        specs.update((s.key, s) for s in new)
        return new

    def maybe_choose(combo: Combination, records: dict[str, dict[str, Any]]) -> list[TrialSpec]:
        practice = study.practice_specs(combo)
        if combo in choices or any(s.key not in records for s in practice):
            return []
        by_gain: dict[float, list[dict[str, Any]]] = {}
        for s in practice:
            by_gain.setdefault(s.gain, []).append(records[s.key]["summary"])
        choices[combo] = choose_gain(combo, by_gain)
        new = study.test_specs(combo, choices[combo].gain)
        specs.update((s.key, s) for s in new)
        return new

    for combo in study.combinations:
        plan_practice(combo)
        maybe_choose(combo, stored)
    problems = []
    for key, record in stored.items():
        spec = specs.get(key)
        if spec is None or record.get("spec_sha256") != spec.digest:
            problems.append(Problem(str(store.trials / f"{key}.json"),
                                    "not a trial of this study as it now stands" if spec is None else
                                    "this trial's scenario has changed since it ran"))
        elif (msg := _check_builds(study, spec, record, expected)) is not None:
            problems.append(Problem(str(store.trials / f"{key}.json"), "made by other FMUs or code: " + msg))
    if problems:
        raise StudyError(problems + [Problem("", f"{out} holds results of another study: give another --out, "
                                                 f"or delete {store.trials} to start over")])

    records = dict(stored)
    order = {c: i for i, c in enumerate(study.combinations)}
    queue = deque(s for s in sorted(specs.values(), key=lambda s: (s.phase != "practice", order[s.combination]))
                  if s.key not in records)
    failures = sum(1 for r in records.values() if r["summary"]["outcome"] != "completed")
    executor, capacity, label = _executor(workers, scheduler)
    store.log("start", study=study.name, file=str(study.path), executor=label, pid=os.getpid(),
              stored=len(records), total=study.total_trials)
    bar = _progress(study, len(records), failures, progress)
    ran = 0
    in_flight: dict[cf.Future, TrialSpec] = {}
    try:
        while queue or in_flight:
            room = capacity() - len(in_flight)
            while queue and room > 0:
                room -= 1
                spec = queue.popleft()
                in_flight[executor.submit(execute_trial, spec)] = spec
                store.log("submitted", key=spec.key)
            done, _ = cf.wait(list(in_flight), return_when=cf.FIRST_COMPLETED)
            for future in sorted(done, key=lambda f: in_flight[f].key):
                spec = in_flight.pop(future)
                try:
                    record = future.result()
                except Exception as e:  # noqa: BLE001 - any worker failure stops the study, with its trial
                    raise StudyRunError(f"trial {spec.key} failed on its worker: {type(e).__name__}: {e}; "
                                        f"{len(records)} trials are stored in {out}: run again to resume") from e
                msg = _check_builds(study, spec, record, expected)
                if msg is not None:
                    raise StudyRunError(msg)
                store.save(record)
                store.log("finished", key=spec.key, nonce=record["execution"]["nonce"],
                          pid=record["execution"]["pid"], host=record["execution"]["host"])
                records[spec.key] = record
                ran += 1
                failures += record["summary"]["outcome"] != "completed"
                bar.update(1)
                bar.set_postfix(failed=failures, refresh=False)
                queue.extend(maybe_choose(spec.combination, records))
    except BaseException:
        for future in in_flight:
            future.cancel()
        raise
    finally:
        bar.close()
        _shutdown(executor)
        store.log("stop", ran=ran, stored=len(records))
        store.close()

    rows = [trial_row(specs[k], records[k]) for k in _canonical(study, specs)]
    write_outputs(study, rows, [choices[c] for c in study.combinations], out)
    return StudyRun(out, study.total_trials, ran, len(stored), failures, time.perf_counter() - t0, label)


def _canonical(study: Study, specs: dict[str, TrialSpec]) -> list[str]:
    """Trial keys in the study's order: subject, section, mapping order, test, practice then test."""
    order = {c: i for i, c in enumerate(study.combinations)}
    return sorted(specs, key=lambda k: (order[specs[k].combination], PHASES.index(specs[k].phase),
                                        specs[k].gain if specs[k].phase == "practice" else 0.0, specs[k].index))


def _executor(workers: int | None, scheduler: str | None) -> tuple[cf.Executor, Callable[[], int], str]:
    if scheduler is not None:
        try:
            from distributed import Client
        except ImportError as e:  # pragma: no cover - a dependency, but say what to do if it is gone
            raise TeleopError(f"--scheduler needs dask.distributed ({e}): pip install 'dask[distributed]'") from e
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as e:
            raise StudyRunError(f"cannot reach the Dask scheduler at {scheduler}: {e}; start one with "
                                "`dask scheduler` and workers with `dask worker ADDRESS --nthreads 1`") from e
        threads = client.nthreads()
        if any(n > 1 for n in threads.values()):
            print("teleop study: note: a trial is single-threaded Python; workers with more than one thread "
                  "run trials side by side under one GIL (start them with --nthreads 1)", file=sys.stderr)
        executor = client.get_executor(pure=False)
        executor._teleop_client = client  # type: ignore[attr-defined]
        return executor, lambda: max(2 * sum(client.nthreads().values()), 2), f"dask {scheduler}"
    n = workers or os.cpu_count() or 1
    if n == 1:
        return SerialExecutor(), lambda: 1, "serial"
    # spawn: workers start clean, as Dask's do; nothing of this process's state reaches a trial.
    pool = cf.ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn"))
    return pool, lambda: 2 * n, f"pool of {n}"


def _shutdown(executor: cf.Executor) -> None:
    """Stop without waiting; what has not run is cancelled (it is not stored, so a rerun does it)."""
    client = getattr(executor, "_teleop_client", None)
    if client is None:
        executor.shutdown(wait=False, cancel_futures=True)
    else:
        executor.shutdown(wait=False)       # ClientExecutor: cancels what is still pending
        client.close()


class _NoBar:
    def update(self, n: int) -> None: ...
    def set_postfix(self, **kw: Any) -> None: ...
    def close(self) -> None: ...


def _progress(study: Study, done: int, failures: int, show: bool) -> Any:
    if not show:
        return _NoBar()
    from tqdm import tqdm

    bar = tqdm(total=study.total_trials, initial=done, desc=f"study {study.name}", unit="trial",
               smoothing=0.05, file=sys.stderr, dynamic_ncols=True)
    bar.set_postfix(failed=failures)
    return bar


# --- the command ---------------------------------------------------------------------------------
def _cmd_study(args: argparse.Namespace) -> int:
    study = load_study(args.study)
    if args.scheduler and args.workers:
        raise StudyError([Problem("--workers", "with --scheduler the cluster's workers run the trials: "
                                               "leave --workers out")])
    out = Path(args.out) if args.out else Path("results") / f"study-{study.name}"
    print(f"study {study.name}: {len(study.subjects)} subjects, {len(study.combinations)} combinations, "
          f"{study.total_trials} trials -> {out}", file=sys.stderr)
    try:
        result = run_study(study, out, workers=args.workers, scheduler=args.scheduler, progress=not args.quiet)
    except StudyRunError as e:
        print(f"teleop study: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"teleop study: interrupted; the finished trials are stored in {out}: run the same command "
              "again to resume", file=sys.stderr)
        return 130
    print(f"study {study.name}: {result.total} trials ({result.ran} run, {result.reused} reused, "
          f"{result.failures} not completed) in {result.seconds:.1f} s on {result.executor} -> "
          f"{out / 'report.md'}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """The ``study`` command."""
    p = sub.add_parser("study", help="run a study (the paper's protocol) and write trials.csv, "
                                     "combinations.csv, figures and report.md")
    p.add_argument("study", help="study file (YAML), e.g. scenarios/study-paper.yaml")
    p.add_argument("--out", help="result folder (default: results/study-<name>); a folder with "
                                 "stored trials is resumed")
    p.add_argument("--workers", type=int, help="processes on this machine (default: the cores; 1 = serial)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on the Dask cluster at ADDRESS (tcp://host:port)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_study)


__all__ = ["GAIN_RULE", "Combination", "Study", "StudyError", "StudyRun", "StudyRunError", "TrialSpec",
           "choose_gain", "execute_trial", "load_study", "read_journal", "run_study"]
