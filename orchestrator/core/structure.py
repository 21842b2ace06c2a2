"""The system structure: plain data, checked as a whole before the first step.

A structure names components (each an implementation: an FMU or a hardware
adapter), their parameters and constant inputs, the connections
``component.variable -> component.variable``, the stepping order, what to
record and when to stop. ``check_structure`` reports every problem it finds
at once, each with where it was written, so a user mends a file in one pass.
"""
from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from typing import Any, Literal

from .component import PortSpec
from .errors import Problem, ProblemsError
from .values import TYPES, range_problem, value_problem

MasterKind = Literal["gauss-seidel", "jacobi"]

DEFAULT_STEP = 1e-3
"""s: the macro step when a scenario gives none (1 kHz, as the paper's cRIO ran)."""
DEFAULT_STOP_TIME = 33.0
"""s: the stop time when a scenario gives none (the paper's 3 s countdown and 30 s to complete)."""
DEFAULT_RECORD_EVERY = 5
"""Macro steps per observation (recorded row) when a scenario gives none: 200 Hz, as the paper logged."""
MIN_STEP, MAX_STEP = 1e-6, 10.0
"""s: the macro steps a run may take (a smaller step would run for ever, a larger is no co-simulation)."""
MAX_STEPS = 100_000_000
"""Macro steps one run may take: a day at 1 kHz."""


class StructureError(ProblemsError):
    """The system cannot run; ``problems`` lists every reason."""

    subject = "the system"


@dataclass
class ComponentSpec:
    """Which implementation stands behind a component name, and how it is set up."""

    name: str
    kind: Literal["fmu", "adapter"]
    ref: str
    """FMU: a built-in FMU name or an .fmu path; adapter: a registered adapter name."""
    options: dict[str, Any] = field(default_factory=dict)
    parameters: dict[str, Any] = field(default_factory=dict)
    inputs: dict[str, Any] = field(default_factory=dict)
    """Constant values for inputs nothing is connected to."""
    every: int = 1
    """Step every ``every`` macro steps (decimation for slow parts)."""
    where: str = ""
    value_where: dict[str, str] = field(default_factory=dict)
    """Where each parameter or constant input value was set, when not where the component was."""

    def where_of(self, name: str) -> str:
        return self.value_where.get(name, self.where)


@dataclass(frozen=True)
class Connection:
    src: str
    src_var: str
    dst: str
    dst_var: str
    where: str = ""

    def __str__(self) -> str:
        return f"{self.src}.{self.src_var} -> {self.dst}.{self.dst_var}"


@dataclass(frozen=True)
class StopRule:
    """End the run with ``outcome`` as soon as ``variable`` is true (a Boolean output) or, with a
    threshold (a Real output), as soon as it is below ``below`` or above ``above``; from simulation
    time ``after`` on (e.g. a plate that is empty until the person's first step is not a fall)."""

    component: str
    variable: str
    outcome: str
    where: str = ""
    below: float | None = None
    above: float | None = None
    after: float = 0.0

    @property
    def threshold(self) -> bool:
        return self.below is not None or self.above is not None

    def fires(self, value: Any) -> bool:
        if self.below is not None:
            return value < self.below
        if self.above is not None:
            return value > self.above
        return bool(value)

    def __str__(self) -> str:
        if self.below is not None:
            return f"{self.component}.{self.variable} < {self.below!r}"
        if self.above is not None:
            return f"{self.component}.{self.variable} > {self.above!r}"
        return f"{self.component}.{self.variable}"


@dataclass
class SystemStructure:
    name: str
    components: dict[str, ComponentSpec]
    connections: list[Connection]
    order: list[str]
    step: float = DEFAULT_STEP
    stop_time: float = DEFAULT_STOP_TIME
    start_time: float = 0.0
    record: list[tuple[str, str]] = field(default_factory=list)
    record_every: int = DEFAULT_RECORD_EVERY
    stop: list[StopRule] = field(default_factory=list)
    master: MasterKind = "gauss-seidel"
    realtime: bool = False
    where: dict[str, str] = field(default_factory=dict)
    """Where each top-level field was written, for messages. ``step`` and ``stop_time`` missing here were
    given by no file: the run takes them from the FMUs' DefaultExperiment (``engine.assemble``)."""
    notes: list[str] = field(default_factory=list)
    """What the run took from elsewhere than the scenario (a DefaultExperiment, every output recorded)."""
    keeps_start: set[str] = field(default_factory=set)
    """Components whose unconnected inputs keep their start values (FMUs made elsewhere, as FMI has it:
    ``engine.assemble`` names them); an unconnected input of any other component is an error."""

    @property
    def n_steps(self) -> int:
        """Macro steps to the stop time (time is start + n * step, never a float sum)."""
        return int(round((self.stop_time - self.start_time) / self.step))

    def delayed_connections(self) -> list[Connection]:
        """Connections whose value is one macro step old under Gauss-Seidel: where loops are broken."""
        rank = {name: i for i, name in enumerate(self.order)}
        return [c for c in self.connections if rank.get(c.src, -1) >= rank.get(c.dst, -1)]


def parse_connection(text: str, where: str = "") -> Connection:
    """'a.x -> b.y' into a Connection; raises ValueError with what was expected."""
    parts = [p.strip() for p in text.split("->")]
    if len(parts) != 2 or not all("." in p for p in parts):
        raise ValueError(f"expected 'component.variable -> component.variable', got {text!r}")
    (src, src_var), (dst, dst_var) = (p.split(".", 1) for p in parts)
    return Connection(src, src_var, dst, dst_var, where)


def split_variable(text: str) -> tuple[str, str]:
    if "." not in text:
        raise ValueError(f"expected 'component.variable', got {text!r}")
    comp, var = text.split(".", 1)
    return comp, var


def check_structure(structure: SystemStructure, ports: dict[str, dict[str, PortSpec]]) -> list[Problem]:
    """Every problem of a structure whose components declare ``ports``."""
    check = _Checker(structure, ports)
    check.order()
    check.values()
    driven = check.connections()
    check.unconnected_inputs(driven)
    check.record_and_stop()
    check.times()
    return check.problems


def not_exchanged(kind: str, verb: str) -> str:
    """Why a variable of type ``kind`` is not connected, set or recorded (``verb``), with the mend."""
    if "[" in kind:
        return (f"is an array of shape [{kind.split('[', 1)[1]} ({kind.split('[')[0]}); teleop {verb} scalar variables "
                "only: leave it out of the scenario (an input keeps its start values)")
    return (f"is of type {kind}; teleop {verb} {', '.join(TYPES)} variables (FMI 3 Float64 and Int32 as Real and "
            "Integer): leave it out of the scenario (an input keeps its start value)")


def open_inputs(structure: SystemStructure, ports: dict[str, dict[str, PortSpec]],
                driven: dict[tuple[str, str], Connection] | None = None) -> list[tuple[str, str]]:
    """(component, input) of every input that is neither connected nor given a constant nor optional."""
    if driven is None:
        driven = {(c.dst, c.dst_var): c for c in structure.connections}
    return [(name, pname) for name, c in structure.components.items()
            for pname, p in ports.get(name, {}).items()
            if p.causality == "input" and not p.optional and (name, pname) not in driven and pname not in c.inputs]


class _Checker:
    """The checks of ``check_structure``, collecting their problems in one list."""

    def __init__(self, structure: SystemStructure, ports: dict[str, dict[str, PortSpec]]) -> None:
        self.s, self.ports, self.comps = structure, ports, structure.components
        self.problems: list[Problem] = []

    def add(self, where: str, message: str) -> None:
        self.problems.append(Problem(where, message))

    def port(self, comp: str, var: str, where: str, role: str) -> PortSpec | None:
        """The port ``comp.var``, or None after reporting why there is none (with the names it could be)."""
        if comp not in self.comps:
            self.add(where, f"unknown component '{comp}' in {role}; components are: {', '.join(self.comps)}")
            return None
        p = self.ports.get(comp, {}).get(var)
        if p is None:
            wanted = {"parameter": ("parameter",), "constant input": ("input",)}.get(
                role, ("input",) if role.startswith("target") else ("output",) if role.startswith("source")
                else ("output", "calculatedParameter"))
            names = [n for n, q in self.ports.get(comp, {}).items() if q.causality in wanted]
            near = difflib.get_close_matches(var, names, n=3, cutoff=0.6)
            hint = f"; did you mean {' or '.join(repr(n) for n in near)}?" if near else ""
            self.add(where, f"component '{comp}' has no {wanted[0]} '{var}' ({role}){hint} "
                            f"Its {wanted[0]}s: {', '.join(names)}")
        return p

    def order(self) -> None:
        """At least one component, each exactly once in the stepping order."""
        where = self.s.where.get("order", "")
        if not self.comps:
            # Nothing would step, exchange or be recorded: almost surely a file that lost its components.
            self.add(self.s.where.get("components", where), "the system has no components: name at least one "
                                                            "under 'components' (an FMU or an adapter)")
        seen: set[str] = set()
        for name in self.s.order:
            if name not in self.comps:
                self.add(where, f"order names unknown component '{name}'")
            elif name in seen:
                self.add(where, f"order names '{name}' twice")
            seen.add(name)
        for name in self.comps:
            if name not in seen:
                self.add(where, f"component '{name}' is missing from the stepping order")

    def values(self) -> None:
        """Parameters and constant inputs: ports of that causality, values of their type."""
        for c in self.comps.values():
            if c.every < 1:
                self.add(c.where, f"component '{c.name}': every must be a whole number >= 1")
            for kind, causality, given in (("parameter", "parameter", c.parameters),
                                           ("constant input", "input", c.inputs)):
                for name, value in given.items():
                    p = self.port(c.name, name, c.where_of(name), kind)
                    if p is None:
                        continue
                    if p.causality != causality:
                        self.add(c.where_of(name), f"'{c.name}.{name}' is {'an' if p.causality[0] in 'aeiou' else 'a'} {p.causality}, not "
                                                   f"{'a parameter' if causality == 'parameter' else 'an input'}")
                    else:
                        self.problems.extend(_value_problem(c, name, p, value))

    # radon grade D: every check one connection needs (ends exist, causalities, types, enumerations, units,
    # driven once, not also a constant), each its own message; one loop so each is said once per connection.
    def connections(self) -> dict[tuple[str, str], Connection]:
        """Output to input, same type and unit, each input driven once; returns what drives each input."""
        driven: dict[tuple[str, str], Connection] = {}
        for conn in self.s.connections:
            sp = self.port(conn.src, conn.src_var, conn.where, f"source of {conn}")
            dp = self.port(conn.dst, conn.dst_var, conn.where, f"target of {conn}")
            if sp is not None and sp.causality not in ("output", "calculatedParameter"):
                self.add(conn.where, f"{conn}: '{conn.src}.{conn.src_var}' is a {sp.causality}, not an output")
            if dp is not None and dp.causality != "input":
                self.add(conn.where, f"{conn}: '{conn.dst}.{conn.dst_var}' is a {dp.causality}, not an input")
            for p, end in ((sp, conn.src_var), (dp, conn.dst_var)):
                if p is not None and p.type not in TYPES:
                    self.add(conn.where, f"{conn}: '{end}' {not_exchanged(p.type, 'connects')}")
            if sp is not None and dp is not None:
                if sp.type != dp.type:
                    self.add(conn.where, f"{conn}: type mismatch, '{conn.src}.{conn.src_var}' is {sp.type} and "
                                         f"'{conn.dst}.{conn.dst_var}' is {dp.type}; connect ports of one type "
                                         "(teleop converts no values)")
                elif sp.type == "Enumeration" and sp.declared_type != dp.declared_type and sp.declared_type \
                        and dp.declared_type:
                    self.add(conn.where, f"{conn}: enumeration mismatch, '{conn.src}.{conn.src_var}' is "
                                         f"{sp.declared_type} and '{conn.dst}.{conn.dst_var}' is {dp.declared_type}")
                if sp.unit and dp.unit and sp.unit != dp.unit:   # no unit declared: nothing to compare
                    self.add(conn.where, f"{conn}: unit mismatch, '{sp.unit}' -> '{dp.unit}' (teleop does no "
                                         "unit conversion)")
            key = (conn.dst, conn.dst_var)
            if key in driven:
                self.add(conn.where, f"input '{conn.dst}.{conn.dst_var}' is driven twice: by {driven[key]} and "
                                     f"by {conn}")
            else:
                driven[key] = conn
            if conn.dst in self.comps and conn.dst_var in self.comps[conn.dst].inputs:
                self.add(conn.where, f"input '{conn.dst}.{conn.dst_var}' is connected and also given a "
                                     "constant value")
        return driven

    def unconnected_inputs(self, driven: dict[tuple[str, str], Connection]) -> None:
        for name, pname in open_inputs(self.s, self.ports, driven):
            if name not in self.s.keeps_start:
                self.add(self.comps[name].where, f"input '{name}.{pname}' is not connected; connect it or give "
                                                 f"it a constant under components.{name}.inputs")

    def record_and_stop(self) -> None:
        for comp, var in self.s.record:
            p = self.port(comp, var, self.s.where.get("record", ""), "record")
            if p is not None and p.type not in TYPES:
                self.add(self.s.where.get("record", ""), f"record: '{comp}.{var}' {not_exchanged(p.type, 'records')}")
        for rule in self.s.stop:
            p = self.port(rule.component, rule.variable, rule.where, "stop condition")
            if p is None:
                continue
            if rule.threshold and p.type not in ("Real", "Integer", "Enumeration"):
                self.add(rule.where, f"stop condition '{rule}': 'below'/'above' need a Real or Integer output, "
                                     f"'{rule.component}.{rule.variable}' is {p.type}")
            elif not rule.threshold and p.type != "Boolean":
                self.add(rule.where, f"stop condition '{rule.component}.{rule.variable}' must be a Boolean "
                                     f"output, it is {p.type}; for a {p.type} give a threshold ('below: X' or "
                                     "'above: X')")

    def times(self) -> None:
        s = self.s
        finite = all(isinstance(v, (int, float)) and math.isfinite(v) for v in (s.step, s.stop_time, s.start_time))
        if not finite:
            self.add(s.where.get("step", "") or s.where.get("stop_time", ""),
                     f"start_time, step and stop_time must be finite numbers of seconds, got {s.start_time!r}, "
                     f"{s.step!r}, {s.stop_time!r}")
            return
        if not MIN_STEP <= s.step <= MAX_STEP:
            self.add(s.where.get("step", ""), f"step is {s.step!r} s: give a step from {MIN_STEP!r} s to "
                                              f"{MAX_STEP!r} s")
        if s.stop_time <= s.start_time:
            self.add(s.where.get("stop_time", ""), "stop_time must be after the start time")
        elif s.step > 0 and s.n_steps > MAX_STEPS:
            self.add(s.where.get("stop_time", "") or s.where.get("step", ""),
                     f"{s.n_steps} macro steps (stop_time {s.stop_time!r} s at step {s.step!r} s) is more than "
                     f"{MAX_STEPS}: shorten the run or take a longer step (give step, at most {MAX_STEP:g} s, or "
                     "stop_time in the scenario)")
        if s.record_every < 1:
            self.add(s.where.get("record_every", ""), "record_every must be >= 1")


def _value_problem(c: ComponentSpec, name: str, p: PortSpec, value: Any) -> list[Problem]:
    wrong = value_problem(p.type, value, p.unit, p.items, p.max_size)
    if wrong is None:
        wrong = range_problem(value, p.min, p.max, p.unit)
    return [] if wrong is None else [Problem(c.where_of(name), f"'{c.name}.{name}' {wrong}")]
