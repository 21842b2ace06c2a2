"""The base class of every teleop FMU: declared ports and a model description worth exchanging.

pythonfmu turns a slave class into an FMU but leaves three things that other
FMI tools and reproducible builds need:

* units: its ``Real`` has no ``unit``; here every port declares one, and the
  model description carries the matching ``UnitDefinitions``;
* ModelStructure: it lists the outputs but no dependencies and no
  ``InitialUnknowns``. Our outputs are computed only in ``do_step`` (and once
  when initialisation ends), so they have no direct feedthrough
  (``dependencies=""``) and their initial values depend on the parameters and
  inputs each output names in ``init_deps``;
* reproducibility: it stamps a fresh GUID and the build time. Here the GUID is
  a UUID5 of the description itself and no timestamp is written, so the same
  sources give the same ``modelDescription.xml`` byte for byte.

State lives on the instance: all pythonfmu FMUs hosted by one process share
its interpreter and module globals, so nothing mutable may live at module level.

get/set go through cached ``operator.attrgetter`` objects: the master calls
them once per FMU per step at 1 kHz, and the generic per-variable lambdas of
pythonfmu cost several times more.
"""
from __future__ import annotations

import math
import uuid
from dataclasses import dataclass, field
from operator import attrgetter
from typing import Any, ClassVar, Sequence
from xml.etree.ElementTree import Element, SubElement, tostring

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String

DEFAULT_STEP = 1e-3
"""Communication step the models are built for until the master's first step says otherwise, s."""

_GUID_NAMESPACE = uuid.UUID("5b0d7d36-0f3e-4d8a-9a57-6f2b1f6c7e10")

# SI exponents (kg, m, s, A, rad) and factor of every unit a port may use.
UNITS: dict[str, tuple[dict[str, int], float]] = {
    "m": ({"m": 1}, 1.0),
    "s": ({"s": 1}, 1.0),
    "kg": ({"kg": 1}, 1.0),
    "A": ({"A": 1}, 1.0),
    "N": ({"kg": 1, "m": 1, "s": -2}, 1.0),
    "m/s": ({"m": 1, "s": -1}, 1.0),
    "m/s2": ({"m": 1, "s": -2}, 1.0),
    "1/s": ({"s": -1}, 1.0),
    "1/s2": ({"s": -2}, 1.0),
    "N/m": ({"kg": 1, "s": -2}, 1.0),
    "N.s/m": ({"kg": 1, "s": -1}, 1.0),
    "N/A": ({"kg": 1, "m": 1, "s": -2, "A": -1}, 1.0),
    "N.m": ({"kg": 1, "m": 2, "s": -2}, 1.0),
    "rad": ({"rad": 1}, 1.0),
    "deg": ({"rad": 1}, math.pi / 180.0),
    "rad/m": ({"rad": 1, "m": -1}, 1.0),
    "rad/s": ({"rad": 1, "s": -1}, 1.0),
    "1": ({}, 1.0),
}

_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
_CAUSALITY = {
    "parameter": Fmi2Causality.parameter,
    "calculatedParameter": Fmi2Causality.calculatedParameter,
    "input": Fmi2Causality.input,
    "output": Fmi2Causality.output,
}


@dataclass
class Port:
    """One declared FMU variable."""

    name: str
    causality: str
    type: str
    unit: str | None
    description: str
    start: Any = None
    variability: str = "continuous"
    init_deps: tuple[str, ...] = field(default_factory=tuple)


class TeleopSlave(Fmi2Slave):
    """Base of the seven teleop slaves; subclasses declare ports in ``__init__``."""

    author = "teleop-cosim developers"
    license = "MIT"
    model_version: ClassVar[str] = "1.0"
    step_size: ClassVar[float] = DEFAULT_STEP

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.ports: dict[str, Port] = {}
        self._names: list[str] = []
        self._kinds: list[str] = []
        # Per value type: a cached getter / the names, for each tuple of value references seen.
        self._getters: dict[str, dict[tuple[int, ...], Any]] = {k: {} for k in _TYPES}
        self._setters: dict[str, dict[tuple[int, ...], tuple[str, ...]]] = {k: {} for k in _TYPES}
        self._real_getters, self._real_setters = self._getters["Real"], self._setters["Real"]
        self._dt: float | None = None
        self._initializing = False

    # --- declaring ports -------------------------------------------------------------------
    def _declare(self, port: Port) -> None:
        if port.unit is not None and port.unit not in UNITS:
            raise ValueError(f"{type(self).__name__}.{port.name}: unit {port.unit!r} is not in fmus.base.UNITS")
        self.ports[port.name] = port
        if port.causality == "output":
            setattr(self, port.name, {"Real": 0.0, "Integer": 0, "Boolean": False, "String": ""}[port.type])
        else:
            setattr(self, port.name, port.start)
        variability = {
            "parameter": Fmi2Variability.fixed,
            "calculatedParameter": Fmi2Variability.fixed,
        }.get(port.causality, Fmi2Variability[port.variability])
        self.register_variable(_TYPES[port.type](port.name, causality=_CAUSALITY[port.causality],
                                                 variability=variability, description=port.description))
        self._names.append(port.name)
        self._kinds.append(port.type)

    def parameter(self, name: str, start: Any, unit: str | None, description: str) -> None:
        kind = {bool: "Boolean", int: "Integer", float: "Real", str: "String"}[type(start)]
        self._declare(Port(name, "parameter", kind, unit if kind == "Real" else None, description,
                           start, "fixed"))

    def calculated_parameter(self, name: str, unit: str, description: str, init_deps: Sequence[str]) -> None:
        self._declare(Port(name, "calculatedParameter", "Real", unit, description, None, "fixed",
                           tuple(init_deps)))

    def input(self, name: str, start: Any, unit: str | None, description: str) -> None:
        kind = {bool: "Boolean", float: "Real"}[type(start)]
        self._declare(Port(name, "input", kind, unit if kind == "Real" else None, description, start,
                           "continuous" if kind == "Real" else "discrete"))

    def output(self, name: str, unit: str | None, description: str, init_deps: Sequence[str] = (),
               kind: str = "Real") -> None:
        self._declare(Port(name, "output", kind, unit if kind == "Real" else None, description, None,
                           "continuous" if kind == "Real" else "discrete", tuple(init_deps)))

    # --- the model's life cycle ----------------------------------------------------------------
    def build_model(self, dt: float) -> None:
        """Create the plain-Python model from the parameters, for step ``dt``."""
        raise NotImplementedError

    def publish(self) -> None:
        """Copy the model's state to the output attributes."""
        raise NotImplementedError

    def step(self, current_time: float, step_size: float) -> bool:
        """Step the model once with the current inputs and publish its outputs."""
        raise NotImplementedError

    def enter_initialization_mode(self) -> None:
        self._initializing = True

    def exit_initialization_mode(self) -> None:
        self._refresh_initial_outputs()
        self._initializing = False

    def _refresh_initial_outputs(self) -> None:
        # InitialUnknowns are f(parameters, inputs): recompute them from what is set now.
        self.build_model(self.step_size)
        self._dt = self.step_size
        self.publish()

    def do_step(self, current_time: float, step_size: float) -> bool:
        if step_size != self._dt:
            self.build_model(step_size)   # no step taken yet: rebuild for the master's step
            self._dt = step_size
        # The step size is fixed from now on, so later calls go straight to the subclass's
        # ``step`` (an instance attribute shadows the method): one Python frame less at 1 kHz.
        self.do_step = self._checked_step if self.check_step_size else self.step
        return self.step(current_time, step_size)

    check_step_size: ClassVar[bool] = False
    """FMI gives the step with every call; set True to refuse a changed one (costs a comparison)."""

    def _checked_step(self, current_time: float, step_size: float) -> bool:
        if step_size != self._dt:
            raise ValueError(f"{self.modelName} runs at a fixed step of {self._dt} s; got {step_size} s")
        return self.step(current_time, step_size)

    # --- fast value access ----------------------------------------------------------------------
    def _checked_names(self, key: tuple[int, ...], kind: str) -> tuple[str, ...]:
        """Names of these value references, refusing any that is not of type ``kind``."""
        for vr in key:
            if self._kinds[vr] != kind:
                raise TypeError(f"{self.modelName}: variable {self._names[vr]!r} (valueReference={vr}) "
                                f"is {self._kinds[vr]}, not {kind}")
        return tuple(self._names[vr] for vr in key)

    def _getter(self, vrs: Sequence[int], kind: str) -> Any:
        """attrgetter for these value references (a scalar comes back for one name)."""
        key = tuple(vrs)
        getter = self._getters[kind].get(key)
        if getter is None:
            getter = self._getters[kind][key] = attrgetter(*self._checked_names(key, kind))
        return getter

    def _get(self, vrs: Sequence[int], kind: str) -> list[Any]:
        if self._initializing:
            self._refresh_initial_outputs()
        value = self._getter(vrs, kind)(self)
        return list(value) if len(vrs) > 1 else [value]

    def _names_for(self, vrs: Sequence[int], kind: str) -> tuple[str, ...]:
        key = tuple(vrs)
        names = self._setters[kind].get(key)
        if names is None:
            names = self._setters[kind][key] = self._checked_names(key, kind)
        return names

    def get_real(self, vrs: list[int]) -> list[float]:
        # The 1 kHz path: one dict lookup and one C-level attrgetter.
        getter = self._real_getters.get(tuple(vrs))
        if getter is None or self._initializing:
            return self._get(vrs, "Real")
        return list(getter(self)) if len(vrs) > 1 else [getter(self)]

    def get_integer(self, vrs: list[int]) -> list[int]:
        return self._get(vrs, "Integer")

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        return self._get(vrs, "Boolean")

    def get_string(self, vrs: list[int]) -> list[str]:
        return self._get(vrs, "String")

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        names = self._real_setters.get(tuple(vrs)) or self._names_for(vrs, "Real")
        self.__dict__.update(zip(names, values))

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self.__dict__.update(zip(self._names_for(vrs, "Integer"), values))

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self.__dict__.update(zip(self._names_for(vrs, "Boolean"), map(bool, values)))

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        self.__dict__.update(zip(self._names_for(vrs, "String"), values))

    # --- the model description --------------------------------------------------------------
    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        """The whole modelDescription, deterministic; see the module docstring."""
        root = self._description_xml("00000000-0000-0000-0000-000000000000")
        digest = tostring(root, encoding="unicode")
        root.set("guid", "{%s}" % uuid.uuid5(_GUID_NAMESPACE, digest))
        return root

    def _description_xml(self, guid: str) -> Element:
        from pythonfmu import __version__ as pythonfmu_version

        root = Element("fmiModelDescription", {
            "fmiVersion": "2.0",
            "modelName": self.modelName,
            "guid": guid,
            "description": " ".join((type(self).__doc__ or "").split()),
            "author": type(self).author,
            "version": self.model_version,
            "license": type(self).license,
            "generationTool": f"teleop-cosim on PythonFMU {pythonfmu_version}",
            "variableNamingConvention": "structured",
            "numberOfEventIndicators": "0",
        })
        SubElement(root, "CoSimulation", {
            "modelIdentifier": self.modelName,
            "needsExecutionTool": "true",
            "canHandleVariableCommunicationStepSize": "false",
            "canInterpolateInputs": "false",
            "canBeInstantiatedOnlyOncePerProcess": "false",
            "canGetAndSetFMUstate": "false",
            "canSerializeFMUstate": "false",
            "canNotUseMemoryManagementFunctions": "true",
        })
        units = SubElement(root, "UnitDefinitions")
        for unit in sorted({p.unit for p in self.ports.values() if p.unit}):
            exponents, factor = UNITS[unit]
            u = SubElement(units, "Unit", {"name": unit})
            base = {k: str(v) for k, v in exponents.items()}
            if factor != 1.0:
                base["factor"] = repr(factor)
            SubElement(u, "BaseUnit", base)
        cats = SubElement(root, "LogCategories")
        for category, text in self.log_categories.items():
            SubElement(cats, "Category", {"name": category, "description": text})
        SubElement(root, "DefaultExperiment", {"startTime": "0.0", "stepSize": repr(self.step_size)})

        variables = SubElement(root, "ModelVariables")
        index = {}
        for i, name in enumerate(self._names):
            p = self.ports[name]
            index[name] = i + 1
            attrs = {"name": name, "valueReference": str(i), "description": p.description,
                     "causality": p.causality, "variability": p.variability}
            if p.causality in ("output", "calculatedParameter"):
                attrs["initial"] = "calculated"
            sv = SubElement(variables, "ScalarVariable", attrs)
            type_attrs = {}
            if p.unit:
                type_attrs["unit"] = p.unit
            if p.start is not None:
                type_attrs["start"] = _xml_value(p.start)
            SubElement(sv, p.type, type_attrs)

        structure = SubElement(root, "ModelStructure")
        outputs = [n for n in self._names if self.ports[n].causality == "output"]
        if outputs:
            out = SubElement(structure, "Outputs")
            for n in outputs:
                SubElement(out, "Unknown", {"index": str(index[n]), "dependencies": ""})
        initial = [n for n in self._names if self.ports[n].causality in ("output", "calculatedParameter")]
        if initial:
            init = SubElement(structure, "InitialUnknowns")
            for n in initial:
                for dep in self.ports[n].init_deps:
                    if dep not in self.ports or self.ports[dep].causality not in ("parameter", "input"):
                        raise ValueError(f"{self.modelName}.{n}: init_deps names {dep!r}, "
                                         "which is not a parameter or input")
                deps = sorted(index[d] for d in self.ports[n].init_deps)
                SubElement(init, "Unknown", {"index": str(index[n]), "dependencies": " ".join(map(str, deps))})
        return root


def _xml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)
