"""Scenario files: YAML, validated with typed errors, resolved into a SystemStructure.

A base system file (``scenarios/system.yaml``) holds the standard wiring. A
scenario ``extends`` it and sets the experiment in the paper's own terms:

    test: position | velocity        -> task.test
    mapping: fb | ff                 -> shared parameter 'mapping' (mapping, pilot)
    gain: 24                         -> shared parameter 'gain' (mapping, pilot);
                                        default: the pilot style's preferred gain
    lisa: on | off                   -> mapping.force_feedback
    target: {distance: 4.0, speed: 3.0} | random
                                     -> task.distance, task.speed; 'random' draws
                                        from the paper's ranges with the seed
    pilot: {style: lglt, <field>: value}
                                     -> every pilot style parameter
    seed: 1                          -> every component's 'seed' parameter,
                                        one independent stream each

and may set any component parameter (``parameters: {robot.x0: 0.0}``), any
shared parameter by name (``parameters: {human_height: 1.1}``), and override
or remove components (``components: {lisa: {adapter: lisa-udp}, pilot: null}``).

Every problem is reported at once, each as ``file:line: field: what was
expected``; nothing is run until the scenario is whole.
"""
from __future__ import annotations

import copy
import random
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Optional, Union

from pydantic import (BaseModel, ConfigDict, Field, PositiveFloat, PositiveInt, ValidationError, field_validator,
                      model_validator)

from fmus.models.mapping import FB, FF
from fmus.models.noise import derive_seed
from fmus.models.pilot import STYLE_FIELDS, STYLES, style_dict
from fmus.models.task import POSITION, VELOCITY

from .component import TeleopError
from .structure import (ComponentSpec, Connection, MasterKind, Problem, StopRule, SystemStructure,
                        parse_connection, split_variable)
from .yamlfile import Located, YamlSyntaxError, load_located

Scalar = Union[bool, int, float, str]

PAPER_RANGES = {
    "position": {"distance": (3.0, 5.0)},
    "velocity": {"distance": (1.0, 2.0), "speed": (2.0, 4.0)},
}
"""Target ranges of the paper's tests (sec. IV); 'random' draws from them."""


class ScenarioError(TeleopError):
    """A scenario cannot be loaded; ``problems`` lists every reason with its place."""

    def __init__(self, problems: list[Problem]) -> None:
        self.problems = problems
        lines = "\n".join(f"  {p}" for p in problems)
        super().__init__(f"{len(problems)} problem{'s' if len(problems) != 1 else ''} in the scenario:\n{lines}")


# --- the file format -------------------------------------------------------------------------
class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)


class ComponentModel(_Strict):
    fmu: Optional[str] = Field(None, description="built-in FMU name (Task, Pilot, ...) or a path to an .fmu")
    adapter: Optional[str] = Field(None, description="registered hardware adapter, e.g. lisa-udp")
    options: dict[str, Any] = {}
    parameters: dict[str, Scalar] = {}
    inputs: dict[str, Scalar] = {}
    every: Optional[PositiveInt] = None


class SharedParameterModel(_Strict):
    value: Scalar
    to: list[str]
    unit: Optional[str] = None
    description: str = ""


class StopModel(_Strict):
    when: str
    outcome: str
    below: Optional[float] = None      # a Real output: stop once it is below this
    above: Optional[float] = None      # ... or above this
    after: float = 0.0                 # s of simulation time before which the rule does not fire

    @model_validator(mode="after")
    def _one_threshold(self) -> "StopModel":
        if self.below is not None and self.above is not None:
            raise ValueError("give 'below' or 'above', not both (two rules stop on either)")
        return self


class TargetModel(_Strict):
    distance: Union[float, int, Literal["random"], None] = None
    speed: Union[float, int, Literal["random"], None] = None


class PilotModel(BaseModel):
    model_config = ConfigDict(extra="allow", strict=True)
    style: Optional[str] = None

    @field_validator("style")
    @classmethod
    def _known_style(cls, v: Optional[str]) -> Optional[str]:
        if v is not None and v not in STYLES:
            raise ValueError(f"unknown pilot style {v!r}; known: {', '.join(STYLES)}")
        return v


class ScenarioFile(_Strict):
    extends: Optional[str] = None
    name: Optional[str] = None
    description: Optional[str] = None
    step: Optional[PositiveFloat] = None
    stop_time: Optional[PositiveFloat] = None
    record_every: Optional[PositiveInt] = None
    master: Optional[Literal["gauss-seidel", "jacobi"]] = None
    realtime: Optional[bool] = None
    components: dict[str, Optional[ComponentModel]] = {}
    order: Optional[list[str]] = None
    connections: list[str] = []
    shared_parameters: dict[str, SharedParameterModel] = {}
    parameters: dict[str, Scalar] = {}
    record: Optional[list[str]] = None
    stop: Optional[list[StopModel]] = None
    test: Optional[Literal["position", "velocity"]] = None
    mapping: Optional[Literal["fb", "ff"]] = None
    lisa: Optional[bool] = None
    gain: Optional[PositiveFloat] = None
    target: Union[TargetModel, Literal["random"], None] = None
    pilot: Optional[PilotModel] = None
    seed: Optional[int] = None

    @field_validator("lisa", mode="before")
    @classmethod
    def _on_off(cls, v: Any) -> Any:
        # YAML 1.1 already reads on/off as booleans; accept the words when quoted too.
        if isinstance(v, str) and v.lower() in ("on", "off"):
            return v.lower() == "on"
        return v


def _expected(err: dict[str, Any]) -> str:
    msg = err["msg"]
    if err["type"] == "extra_forbidden":
        return "unknown field"
    if err["type"] == "missing":
        return "required field is missing"
    value = err.get("input")
    shown = repr(value) if not isinstance(value, (dict, list)) else type(value).__name__
    return f"{msg} (got {shown})"


# --- loading -------------------------------------------------------------------------------------
@dataclass
class _Layer:
    located: Located
    model: ScenarioFile


def _load_layers(path: Path, problems: list[Problem], chain: tuple[Path, ...] = ()) -> list[_Layer]:
    path = path.resolve()
    if path in chain:
        problems.append(Problem(str(chain[-1]), f"'extends' makes a cycle through {path}"))
        return []
    if not path.is_file():
        where = str(chain[-1]) if chain else ""
        problems.append(Problem(where, f"scenario file {path} does not exist"))
        return []
    try:
        located = load_located(path)
    except YamlSyntaxError as e:
        problems.append(Problem(f"{e.path}:{e.line}" if e.line else str(e.path),
                                str(e).split(": not valid YAML: ", 1)[-1].join(["not valid YAML: ", ""])))
        return []
    if not isinstance(located.data, dict):
        problems.append(Problem(str(path), "a scenario must be a YAML mapping of fields"))
        return []
    try:
        model = ScenarioFile.model_validate(located.data)
    except ValidationError as e:
        for err in e.errors():
            loc = tuple(err["loc"])
            # pydantic reports union members separately; keep the first message of a field
            keys = tuple(k for k in loc if not (isinstance(k, str) and k[0].isupper() or "[" in str(k)))
            field_path = ".".join(str(k) for k in keys)
            problems.append(Problem(located.where(*keys), f"{field_path}: {_expected(err)}"))
        return []
    layers: list[_Layer] = []
    if model.extends:
        layers += _load_layers(path.parent / model.extends, problems, chain + (path,))
    layers.append(_Layer(located, model))
    return layers


@dataclass
class Scenario:
    """A scenario resolved to a structure, with everything the run summary should say about it."""

    path: Path
    structure: SystemStructure
    seed: int
    experiment: dict[str, Any]
    resolved: dict[str, Any]
    shared: dict[str, dict[str, Any]] = field(default_factory=dict)


def load_scenario(path: str | Path, *, seed: int | None = None, overrides: list[str] | None = None,
                  master: MasterKind | None = None) -> Scenario:
    """Load, merge and resolve a scenario file; raises ScenarioError listing every problem."""
    path = Path(path)
    if path.suffix.lower() == ".ssp":   # an exported system: orchestrator.ssp reads it into the same Scenario
        from .ssp import load_ssp
        return load_ssp(path, seed=seed, overrides=overrides, master=master)
    problems: list[Problem] = []
    layers = _load_layers(path, problems)
    if problems:
        _dedupe_raise(problems)
    return _resolve(path, layers, seed, overrides or [], master)


def _dedupe_raise(problems: list[Problem]) -> None:
    seen, unique = set(), []
    for p in problems:
        if (p.where, p.message) not in seen:
            seen.add((p.where, p.message))
            unique.append(p)
    raise ScenarioError(unique)


def parse_override(text: str) -> tuple[str, Scalar]:
    """'comp.param=value' (value read as a YAML scalar) from the command line."""
    import yaml

    from .yamlfile import load_scalar

    if "=" not in text:
        raise ScenarioError([Problem("--set", f"expected comp.param=value, got {text!r}")])
    key, raw = text.split("=", 1)
    try:
        value = load_scalar(raw)
    except yaml.YAMLError:
        value = raw
    if not isinstance(value, (bool, int, float, str)):
        raise ScenarioError([Problem("--set", f"{key}: expected a number, true/false or a string, got {raw!r}")])
    return key.strip(), value


def _resolve(path: Path, layers: list[_Layer], seed_override: int | None, overrides: list[str],
             master_override: MasterKind | None) -> Scenario:
    problems: list[Problem] = []
    top: dict[str, Any] = {}
    where: dict[str, str] = {}
    comps: dict[str, dict[str, Any]] = {}
    comp_where: dict[str, str] = {}
    connections: list[Connection] = []
    shared: dict[str, dict[str, Any]] = {}
    params: dict[str, tuple[Scalar, str]] = {}
    removed: set[str] = set()

    for layer in layers:
        m, loc = layer.model, layer.located
        for key in ("name", "description", "step", "stop_time", "record_every", "master", "realtime", "order",
                    "record", "stop", "test", "mapping", "lisa", "gain", "target", "seed"):
            value = getattr(m, key)
            if value is not None:
                top[key] = value
                where[key] = loc.where(key)
        if m.pilot is not None:
            merged = dict(top.get("pilot", {}))
            merged.update(m.pilot.model_dump(exclude_none=True))
            top["pilot"] = merged
            where["pilot"] = loc.where("pilot")
        for name, cm in m.components.items():
            if cm is None:                       # 'name: null' removes the component
                comps.pop(name, None)
                removed.add(name)
                continue
            removed.discard(name)
            current = comps.setdefault(name, {"parameters": {}, "inputs": {}, "options": {}, "where": {}})
            data = cm.model_dump(exclude_unset=True)
            if "fmu" in data or "adapter" in data:
                current.pop("fmu", None)
                current.pop("adapter", None)
                current["options"] = {}
                current["base_dir"] = loc.path.parent
            for k, v in data.items():
                if k in ("parameters", "inputs", "options"):
                    current[k].update(v)
                    if k != "options":
                        current["where"].update({n: loc.where("components", name, k, n) for n in v})
                else:
                    current[k] = v
            comp_where[name] = loc.where("components", name)
        for i, text in enumerate(m.connections):
            try:
                connections.append(parse_connection(text, loc.where("connections", i)))
            except ValueError as e:
                problems.append(Problem(loc.where("connections", i), f"connections[{i}]: {e}"))
        for name, sp in m.shared_parameters.items():
            shared[name] = {**sp.model_dump(), "where": loc.where("shared_parameters", name)}
        for key, value in m.parameters.items():
            params[key] = (value, loc.where("parameters", key))

    for text in overrides:
        key, value = parse_override(text)
        params[key] = (value, f"--set {text}")
    if seed_override is not None:
        top["seed"] = seed_override
        where["seed"] = "--seed"
    if master_override is not None:
        top["master"] = master_override
        where["master"] = "--master"

    # Components that were removed take their connections with them (others stay, and an
    # unknown name in them is reported by the structure check).
    connections = [c for c in connections if c.src not in removed and c.dst not in removed]
    seed = int(top.get("seed", 0))
    experiment: dict[str, Any] = {"seed": seed}
    component_params: dict[str, dict[str, tuple[Scalar, str]]] = {name: {} for name in comps}

    def set_param(target: str, value: Scalar, origin: str) -> None:
        try:
            comp, var = split_variable(target)
        except ValueError as e:
            problems.append(Problem(origin, str(e)))
            return
        if comp not in comps:
            problems.append(Problem(origin, f"'{target}': there is no component '{comp}'; "
                                            f"components are: {', '.join(comps)}"))
            return
        component_params[comp][var] = (value, origin)

    shared_values = {name: (sp["value"], sp["where"]) for name, sp in shared.items()}
    shared_targets = {t: name for name, sp in shared.items() for t in sp["to"]}

    # The experiment vocabulary, in the paper's terms.
    if "test" in top:
        experiment["test"] = top["test"]
        set_param("task.test", POSITION if top["test"] == "position" else VELOCITY, where["test"])
    if "mapping" in top:
        experiment["mapping"] = top["mapping"]
        shared_values["mapping"] = (FB if top["mapping"] == "fb" else FF, where["mapping"])
    if "lisa" in top:
        experiment["lisa"] = "on" if top["lisa"] else "off"
        set_param("mapping.force_feedback", bool(top["lisa"]), where["lisa"])
    style_name = top.get("pilot", {}).get("style", "lglt")
    if "pilot" in top or "pilot" in comps:
        pilot = dict(top.get("pilot", {}))
        pilot.pop("style", None)
        style = style_dict(STYLES[style_name])
        for key, value in pilot.items():
            if key not in STYLE_FIELDS:
                problems.append(Problem(where.get("pilot", ""), f"pilot.{key}: unknown pilot parameter; "
                                                                f"known: style, {', '.join(STYLE_FIELDS)}"))
            elif isinstance(value, bool) or not isinstance(value, (int, float)):
                problems.append(Problem(where.get("pilot", ""), f"pilot.{key}: expected a number, got {value!r}"))
            else:
                style[key] = float(value)
        experiment["pilot"] = {"style": style_name, **style}
        if "pilot" in comps:
            for key, value in style.items():
                set_param(f"pilot.{key}", value, where.get("pilot", "pilot style " + style_name))
        mapping_code = shared_values.get("mapping", (FB, ""))[0]
        if "gain" not in top and "gain" in shared_values:
            key = "gain_fb" if mapping_code == FB else "gain_ff"
            top["gain"] = style[key]
            where["gain"] = f"pilot style {style_name} ({key})"
    if "gain" in top:
        experiment["gain"] = float(top["gain"])
        shared_values["gain"] = (float(top["gain"]), where["gain"])
    if "target" in top:
        experiment["target"] = _resolve_target(top["target"], top.get("test", "position"), seed,
                                               where["target"], problems)
        for key, value in experiment["target"].items():
            set_param(f"task.{key}", value, where["target"])

    # Free parameters: a shared name, or component.parameter (not one that a shared one owns).
    for key, (value, origin) in params.items():
        if key in shared:
            shared_values[key] = (value, origin)
        elif key in shared_targets:
            owner = shared_targets[key]
            problems.append(Problem(origin, f"'{key}' is set through the shared parameter '{owner}' "
                                            f"(it also sets {', '.join(t for t in shared[owner]['to'] if t != key)}); "
                                            f"set parameters.{owner} instead"))
        else:
            set_param(key, value, origin)
    for name, (value, origin) in shared_values.items():
        if name not in shared:
            continue
        for t in shared[name]["to"]:
            if split_variable(t)[0] in comps:
                set_param(t, value, origin)

    components: dict[str, ComponentSpec] = {}
    for name, c in comps.items():
        w = comp_where.get(name, "")
        if ("fmu" in c) == ("adapter" in c):
            problems.append(Problem(w, f"components.{name}: give exactly one of 'fmu' or 'adapter'"))
            continue
        kind = "fmu" if "fmu" in c else "adapter"
        ref = c[kind]
        if kind == "fmu" and (ref.endswith(".fmu") or "/" in ref):
            ref = str((c["base_dir"] / ref).resolve())
        params_c = dict(c.get("parameters", {}))
        params_c.update({k: v for k, (v, _) in component_params[name].items()})
        value_where = dict(c.get("where", {}))
        value_where.update({k: origin for k, (_, origin) in component_params[name].items()})
        components[name] = ComponentSpec(name, kind, ref, dict(c.get("options", {})), params_c,
                                         dict(c.get("inputs", {})), c.get("every", 1), w, value_where)

    order = [n for n in top.get("order", list(comps)) if n in comps]
    record, stop = [], []
    for text in top.get("record", []):
        try:
            comp, var = split_variable(text)
        except ValueError as e:
            problems.append(Problem(where.get("record", ""), f"record: {e}"))
            continue
        if comp in comps:
            record.append((comp, var))
    for rule in top.get("stop", []):
        try:
            comp, var = split_variable(rule.when)
        except ValueError as e:
            problems.append(Problem(where.get("stop", ""), f"stop: {e}"))
            continue
        if comp in comps:
            stop.append(StopRule(comp, var, rule.outcome, where.get("stop", ""), rule.below, rule.above,
                                 rule.after))
    if problems:
        _dedupe_raise(problems)

    structure = SystemStructure(
        name=top.get("name", path.stem), components=components, connections=connections, order=order,
        step=top.get("step", 1e-3), stop_time=top.get("stop_time", 33.0), record=record,
        record_every=top.get("record_every", 5), stop=stop, master=top.get("master", "gauss-seidel"),
        realtime=top.get("realtime", False), where=where,
    )
    resolved = {
        "file": str(path),
        "name": structure.name,
        "description": top.get("description", ""),
        "experiment": experiment,
        "master": structure.master,
        "step": structure.step,
        "stop_time": structure.stop_time,
        "record_every": structure.record_every,
        "order": order,
        "components": {n: {"kind": c.kind, "ref": c.ref if c.kind == "adapter" or "/" not in c.ref
                           else Path(c.ref).name, "every": c.every, "options": c.options,
                           "parameters": dict(sorted(c.parameters.items())),
                           "inputs": dict(sorted(c.inputs.items()))}
                       for n, c in components.items()},
        "connections": [str(c) for c in connections],
    }
    return Scenario(path, structure, seed, experiment, resolved,
                    {n: {"value": shared_values[n][0], "to": sp["to"]} for n, sp in shared.items()})


def _resolve_target(target: Any, test: str, seed: int, where: str, problems: list[Problem]) -> dict[str, float]:
    """Target distance (and speed) from the file, drawing 'random' ones from the paper's ranges."""
    wanted = {"distance": "random", "speed": "random"} if target == "random" else target.model_dump()
    rng = random.Random(derive_seed(seed, "target"))
    out: dict[str, float] = {}
    for key in ("distance", "speed"):
        value = wanted.get(key)
        if key == "speed" and test == "position":
            if value not in (None, "random"):
                out[key] = float(value)
            continue
        if value == "random":
            lo, hi = PAPER_RANGES[test][key]
            out[key] = lo + (hi - lo) * rng.random()
        elif value is not None:
            out[key] = float(value)
    return out


def with_seed_parameters(structure: SystemStructure, seed: int, seeded: dict[str, bool]) -> None:
    """Give every component with a 'seed' parameter its own stream, unless the scenario set one."""
    for name, has_seed in seeded.items():
        if has_seed and "seed" not in structure.components[name].parameters:
            structure.components[name].parameters["seed"] = derive_seed(seed, name)


def copy_structure(structure: SystemStructure) -> SystemStructure:
    return copy.deepcopy(structure)
