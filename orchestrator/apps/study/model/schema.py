"""The study file's format (pydantic): what a study file may say, checked field by field. What the format
alone cannot say (unique subjects, gains for every mapping used) is ``loading``'s check."""
from __future__ import annotations

from typing import Annotated, Any, Literal, Optional, Union

from pydantic import ConfigDict, Discriminator, Field, PositiveInt, PrivateAttr, Tag, field_validator, model_validator

from fmus.models.pilot import STYLE_FIELDS, STYLES

from ....formats.scenario_yaml import Strict
from ...paper import TargetModel

LisaState = Literal["off", "on"]
MappingName = Literal["fb", "ff"]
TestName = Literal["position", "velocity"]


def _on_off(v: Any) -> Any:
    # YAML 1.1 reads on/off as booleans: take them back as the names of the LISA states.
    if isinstance(v, bool):
        return "on" if v else "off"
    return v


TargetSpec = Union[TargetModel, Literal["random"]]


class SweepAxisModel(Strict):
    """One parameter of a design sweep and its values (``sweep:``; ``SweepStudy``)."""

    parameter: str
    values: list[Union[bool, int, float]] = Field(min_length=1)


class SubjectModel(Strict):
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


class ExtendModel(Strict):
    """``practice.extend``: the search beyond the grid (``EXTEND_RULE``)."""

    factor: Union[int, float] = 2.0
    max_steps: PositiveInt = 2
    max_trials: PositiveInt = 8
    floor: dict[MappingName, Union[int, float]] = {"fb": 3.0, "ff": 0.19}
    retry_top: bool = True

    @field_validator("factor")
    @classmethod
    def _outward(cls, v: float) -> float:
        if not v > 1:
            raise ValueError(f"give a factor above 1 (the next gain outward is the end's gain times it); got {v}")
        return v


class PracticeModel(Strict):
    trials: PositiveInt
    gains: dict[MappingName, list[Union[int, float]]]
    targets: dict[TestName, TargetSpec] = {"position": "random", "velocity": "random"}
    extend: Optional[ExtendModel] = None


class PopulationModel(Strict):
    """``subjects: {sample: 60, styles: {lglt: 5, hgst: 2}, seed: 1, ranges: {...}}``: a drawn population
    (``apps.study.population``); ``ranges`` give ``[low, high]`` or ``{scale: [low, high]}`` per drawn field."""

    sample: int = Field(ge=1, le=10000)
    styles: dict[str, int]
    seed: int = 1
    ranges: dict[str, Union[list[float], dict[str, list[float]]]] = {}

    @field_validator("styles")
    @classmethod
    def _weights(cls, v: dict[str, int]) -> dict[str, int]:
        unknown = [k for k in v if k not in STYLES]
        if unknown:
            raise ValueError(f"unknown pilot style {', '.join(unknown)}; known: {', '.join(STYLES)}")
        if any(w < 0 for w in v.values()) or not any(v.values()):
            raise ValueError("style weights are whole numbers >= 0, not all 0")
        return v

    @field_validator("ranges")
    @classmethod
    def _ranges(cls, v: dict[str, Any]) -> dict[str, Any]:
        import math

        from ..population import DRAW_RANGES

        for name, r in v.items():
            if name not in DRAW_RANGES:
                raise ValueError(f"no drawn field {name!r}; drawn: {', '.join(DRAW_RANGES)}")
            bounds = r.get("scale") if isinstance(r, dict) and set(r) == {"scale"} else r
            if (not isinstance(bounds, list) or len(bounds) != 2 or not all(math.isfinite(b) for b in bounds)
                    or bounds[0] > bounds[1] or bounds[0] <= 0):
                raise ValueError(f"ranges.{name}: give [low, high] (or {{scale: [low, high]}}), finite, "
                                 "0 < low <= high")
        return v


class FixedArmModel(Strict):
    """``arms.fixed``: no practice; the gains are given (``gains``: style -> mapping -> a gain, or test -> gain) or
    taken from the practised arm's choice in one section (``from: off``), in both sections (``model.arms``)."""

    model_config = ConfigDict(extra="forbid", strict=True, populate_by_name=True)
    gains: Optional[dict[str, dict[MappingName, Union[float, int, dict[TestName, Union[float, int]]]]]] = None
    source: Optional[LisaState] = Field(default=None, alias="from")

    @field_validator("source", mode="before")
    @classmethod
    def _section(cls, v: Any) -> Any:
        return _on_off(v)

    @field_validator("gains")
    @classmethod
    def _gains(cls, v: Any) -> Any:
        import math

        if v is None:
            return v
        unknown = [k for k in v if k not in STYLES]
        if unknown:
            raise ValueError(f"unknown pilot style {', '.join(unknown)}; known: {', '.join(STYLES)}")
        for style, by_mapping in v.items():
            for mapping, g in by_mapping.items():
                for gain in (g.values() if isinstance(g, dict) else [g]):
                    if isinstance(gain, bool) or not (math.isfinite(gain) and gain > 0):
                        raise ValueError(f"{style}.{mapping}: give positive finite gains (got {gain!r})")
        return v

    @model_validator(mode="after")
    def _one_source(self) -> "FixedArmModel":
        if (self.gains is None) == (self.source is None):
            raise ValueError("give the fixed arm its gains (`gains: {lglt: {fb: 24, ff: 3}, ...}`) or the section "
                             "of the practised arm whose choice it keeps (`from: off`), one of the two")
        return self


class ArmsModel(Strict):
    """``arms:``: the practised arm (the paper's practice and gain choice) and/or the fixed arm."""

    practised: Optional[dict[str, Any]] = None
    fixed: Optional[FixedArmModel] = None

    @field_validator("practised")
    @classmethod
    def _empty(cls, v: Any) -> Any:
        if v:
            raise ValueError("the practised arm takes no options (give `practised: {}`): its practice is the "
                             "study's `practice:`")
        return v


class PlanModel(Strict):
    """``trials: {plan: {effect: 0.3, power: 0.8}}``: the measured trials per cell are the planner's
    (``planner``): a pilot of ``pairs`` paired seeds per cell, then the count that sees ``effect`` (s, LISA on -
    off) with ``power``, at most ``max``."""

    effect: float = Field(gt=0, allow_inf_nan=False)
    power: float = Field(gt=0, lt=1)
    pairs: int = Field(default=8, ge=2)
    max: PositiveInt = 100


class PlannedTrialsModel(Strict):
    plan: PlanModel


def _trials_kind(v: Any) -> str:
    return "Planned" if isinstance(v, (dict, PlannedTrialsModel)) else "Count"


def measured_trials(model: "StudyFile") -> int:
    """The most measured trials per combination the file allows: its count, or its plan's ``max``."""
    return model.trials if isinstance(model.trials, int) else model.trials.plan.max


class StudyFile(Strict):
    name: str
    description: str = ""
    sweep: Union[SweepAxisModel, list[SweepAxisModel], None] = None
    seed: int
    scenario: str
    lisa: list[LisaState]
    mappings: list[MappingName] = ["fb", "ff"]
    tests: list[TestName]
    trials: Annotated[Union[Annotated[PositiveInt, Tag("Count")], Annotated[PlannedTrialsModel, Tag("Planned")]],
                      Discriminator(_trials_kind)]
    """A count per combination, or ``{plan: ...}``; the mapping decides which, so a wrong count or a wrong plan
    is reported alone (the tags are capitalised: ``validation_problems`` leaves union members out of the key)."""
    targets: dict[TestName, TargetSpec] = {"position": "random", "velocity": "random"}
    practice: PracticeModel
    subjects: Union[list[SubjectModel], PopulationModel]
    pairing: Literal["none", "sections"] = "none"
    arms: Optional[ArmsModel] = None
    _population: Any = PrivateAttr(default=None)
    """The drawn subjects of a population (``_drawn``), for subjects.csv; None for listed subjects."""

    @model_validator(mode="after")
    def _drawn(self) -> "StudyFile":
        """A population becomes its drawn subjects (what the rest of the study reads); the draw is kept for
        subjects.csv."""
        if isinstance(self.subjects, PopulationModel):
            from ..population import draw_population, parse_population

            spec = parse_population(self.subjects.model_dump())
            people = draw_population(spec, {name: vars(style) for name, style in STYLES.items()})
            object.__setattr__(self, "subjects", [
                SubjectModel(id=p.id, style=p.style, mapping_order=list(p.mapping_order),
                             parameters=dict(p.parameters), pilot=dict(p.pilot), note="drawn") for p in people])
            self._population = people
        return self

    @field_validator("lisa", mode="before")
    @classmethod
    def _lisa_states(cls, v: Any) -> Any:
        return [_on_off(x) for x in v] if isinstance(v, list) else v
