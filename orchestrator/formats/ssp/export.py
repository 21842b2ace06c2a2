"""SSP export: a resolved scenario as an .ssp archive that libcosim, ecos, fmpy and OMSimulator run as it
is (what goes where, and why: the package's docstring)."""
from __future__ import annotations

import json
import os
import re
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lxml import etree


from ...core.component import PortSpec
from ...core.errors import Problem
from ...core.scenario import Scenario
from ...core.seeds import derive_seed
from ...core.structure import StructureError, check_structure
from ...core.values import item_name, to_text, typed
from ...engine.assemble import prepare_components
from ...engine.fmu_component import FmuComponent
from ..scenario_yaml import ScenarioError
from .common import (
    BASE_UNITS,
    FMU_TYPE,
    NS_OMS,
    NS_OSP,
    NS_SSC,
    NS_SSD,
    NS_SSV,
    NS_TELEOP,
    NSMAP,
    OMS_ANNOTATION,
    OSP_ANNOTATION,
    PARAMETER_SET,
    SSD_NAME,
    TELEOP_ANNOTATION,
    ZIP_DATE,
    qname,
)


@dataclass
class ExportReport:
    """What went into an .ssp archive."""

    path: Path
    components: int
    connections: int
    parameters: int
    fmus: dict[str, str]
    """FMU file in resources/ -> sha256."""
    notes: list[str] = field(default_factory=list)
    """What other tools will do differently (said once, at export)."""
    changes: list[str] = field(default_factory=list)
    """What the portable form wrote otherwise than SSP 1.0's own types would (one line per change)."""


@dataclass
class _Layout:
    """How the archive is written, and what the portable form changed on the way (``export_ssp``)."""

    portable: bool
    read: set[tuple[str, str]] = field(default_factory=set)
    """(component, output) that a connection reads."""
    changes: list[str] = field(default_factory=list)
    enumerations: dict[str, tuple[tuple[str, int], ...]] = field(default_factory=dict)
    """Enumeration type -> items, for ssd:Enumerations (SSP's form) or teleop's annotation (portable)."""
    as_integers: dict[str, list[str]] = field(default_factory=dict)
    """Portable: Enumeration type -> the component.variable written as Integers."""

    def enumeration(self, where: str, port: PortSpec, written: bool = True) -> None:
        """An Enumeration port's type and items collected (and, portable, the variable when it is written)."""
        if not port.declared_type and not self.portable:
            return      # SSP's ssd:Enumerations names each type: one without a name has no entry
        type_name = port.declared_type or where
        self.enumerations.setdefault(type_name, port.items)
        if self.portable and written and where not in self.as_integers.setdefault(type_name, []):
            self.as_integers[type_name].append(where)


# --- export ------------------------------------------------------------------------------------------
def export_ssp(scenario: Scenario, out: Path, *, portable: bool = True) -> ExportReport:
    """Write ``scenario`` (resolved as a run resolves it) as an SSP 1.0 archive at ``out``.

    ``portable`` (the default) writes what libcosim, ecos, fmpy and OMSimulator take: Enumerations as
    Integers (connectors and values; the items in teleop's annotation, which import checks against the FMUs)
    and no connector for a String output that no connection reads; ``report.changes`` says each change.
    Without it, SSP 1.0's own Enumeration type and every String output connector are written."""
    structure = scenario.structure
    adapters = [c for c in structure.components.values() if c.kind != "fmu"]
    if adapters:
        raise ScenarioError([Problem(c.where, f"component '{c.name}' is the hardware adapter '{c.ref}'; an SSP "
                                              "carries FMUs only: give it an FMU (components.<name>.fmu) to export")
                             for c in adapters])
    components = prepare_components(scenario)
    try:
        problems = check_structure(structure, {n: c.ports for n, c in components.items()}) \
            or _without_ssp_type(structure, components)
        if problems:
            raise StructureError(problems)
        fmus = {n: c for n, c in components.items() if isinstance(c, FmuComponent)}
        files = _resource_names(fmus)
        layout = _Layout(portable, {(c.src, c.src_var) for c in structure.connections})
        _write_zip(out, _entries(scenario, fmus, files, layout))
        notes = _notes(scenario, fmus, portable)
    finally:
        for c in components.values():
            c.close()
    n_params = sum(len(s.parameters) + len(s.inputs) for s in structure.components.values())
    return ExportReport(out, len(structure.components), len(structure.connections), n_params,
                        {file_name: sha for sha, (file_name, _) in files.items()}, notes, sorted(layout.changes))


def _entries(scenario: Scenario, fmus: dict[str, FmuComponent], files: dict[str, tuple[str, Path]],
             layout: _Layout) -> dict[str, bytes | Path]:
    """The archive's files: the SSD, a parameter set per component that has values, the FMUs."""
    ssvs = {name: _ssv_xml(name, fmus[name], {**spec.inputs, **spec.parameters}, layout)
            for name, spec in scenario.structure.components.items() if spec.parameters or spec.inputs}
    entries: dict[str, bytes | Path] = {SSD_NAME: _xml_bytes(_ssd_xml(scenario, fmus, files, set(ssvs), layout))}
    for name, ssv in ssvs.items():
        entries[f"resources/{name}.ssv"] = _xml_bytes(ssv)
    for file_name, path in files.values():
        entries[f"resources/{file_name}"] = path
    return entries


def _notes(scenario: Scenario, fmus: dict[str, FmuComponent], portable: bool) -> list[str]:
    """What other tools will do differently with this system."""
    structure = scenario.structure
    notes = []
    strings = [str(c) for c in structure.connections if fmus[c.src].ports[c.src_var].type == "String"]
    if strings:
        notes.append(f"String connections ({', '.join(strings)}) are kept: fmpy has no String and OMSimulator "
                     "cannot import String connectors, so neither runs this system")
    if not portable and any(p.type == "Enumeration" for f in fmus.values() for p in f.ports.values()):
        notes.append("Enumerations are written as SSP's Enumeration type: libcosim aborts on them and ecos refuses "
                     "their values (without --no-portable they are written as Integers)")
    every = {n: c.every for n, c in structure.components.items() if c.every != 1}
    if every:
        notes.append("decimation (" + ", ".join(f"{n} every {k}" for n, k in every.items()) + ") is an OSP "
                     "StepSizeHint: libcosim passes a decimated component's outputs on when its long step ends "
                     "(teleop: as soon as it is taken); ecos and fmpy step every component at the base step")
    if structure.stop:
        notes.append("stop rules (" + ", ".join(f"{r.component}.{r.variable}" for r in structure.stop) + ") are "
                     "teleop's: other tools run to the stop time")
    return notes


def _resource_names(fmus: dict[str, FmuComponent]) -> dict[str, tuple[str, Path]]:
    """sha256 -> (file name in resources/, path): one file per distinct FMU, names made unique."""
    out: dict[str, tuple[str, Path]] = {}
    taken: set[str] = set()
    for comp in fmus.values():
        if comp.sha256 in out:
            continue
        name, stem, n = comp.path.name, comp.path.stem, 1
        while name in taken:
            n += 1
            name = f"{stem}-{n}.fmu"
        taken.add(name)
        out[comp.sha256] = (name, comp.path)
    return out


def identifier(name: str) -> str:
    """A name OMSimulator takes for a model or system: letters, digits and '_', not starting with a digit."""
    out = re.sub(r"[^A-Za-z0-9_]", "_", name)
    return out if out and not out[0].isdigit() else f"_{out}"


def _ssd_xml(scenario: Scenario, fmus: dict[str, FmuComponent], files: dict[str, tuple[str, Path]],
             bound: set[str], layout: _Layout) -> Any:
    s = scenario.structure
    # Every namespace on the root: libcosim reads an xmlns attribute on osp:Algorithm as an unknown algorithm.
    root = etree.Element(qname(NS_SSD, "SystemStructureDescription"),
                         nsmap={**NSMAP, "osp": NS_OSP, "oms": NS_OMS, "teleop": NS_TELEOP}, version="1.0",
                         name=identifier(s.name))
    system = etree.SubElement(root, qname(NS_SSD, "System"), name=identifier(s.name))
    description = scenario.description
    if description:
        system.set("description", description)
    connected = {(c.dst, c.dst_var) for c in s.connections}
    elements = etree.SubElement(system, qname(NS_SSD, "Elements"))
    units: dict[str, Any] = {}
    for name in s.order:
        comp = etree.SubElement(elements, qname(NS_SSD, "Component"), name=name, type=FMU_TYPE,
                                source=f"resources/{files[fmus[name].sha256][0]}")
        connectors = etree.SubElement(comp, qname(NS_SSD, "Connectors"))
        for port in fmus[name].ports.values():
            if port.causality != "input" or (name, port.name) in connected:
                _connector(connectors, name, fmus[name], port, units, layout)
            # else a constant input: a value in the parameter set, not a connector
        if len(connectors) == 0:     # the SSP 1.0 schema refuses an empty element; an absent one is none
            comp.remove(connectors)
        _component_extras(comp, name, name in bound, s.components[name].every, s.step)
    if s.connections:
        connections = etree.SubElement(system, qname(NS_SSD, "Connections"))
        for c in s.connections:
            etree.SubElement(connections, qname(NS_SSD, "Connection"), startElement=c.src, startConnector=c.src_var,
                             endElement=c.dst, endConnector=c.dst_var)
    _system_annotations(system, scenario, layout)
    _type_tables(root, {} if layout.portable else layout.enumerations, units)
    _default_experiment(root, s.start_time, s.stop_time, s.step)
    return root


SSP_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")
"""The value types of SSP 1.0 connectors and parameter values that teleop writes."""


def _without_ssp_type(structure: Any, components: dict[str, Any]) -> list[Problem]:
    """FMI 3 ports of a type SSP 1.0 has none for (Float32, Int8 .. UInt64), or one not written yet (Binary), that
    the scenario connects, sets or records: refused, rather than written as a file no tool reads."""
    used = {(c.src, c.src_var) for c in structure.connections} | {(c.dst, c.dst_var) for c in structure.connections}
    used |= {(n, v) for n, spec in structure.components.items() for v in (*spec.parameters, *spec.inputs)}
    used |= set(structure.record)
    return [Problem(structure.components[n].where or structure.where.get("record", ""),
                    f"'{n}.{v}' is of type {port.type}, which "
                    + (f"SSP 1.0 has but export-ssp does not write yet (it writes {', '.join(SSP_TYPES)})"
                       if port.type == "Binary" else f"SSP 1.0 has no value type for (it has {', '.join(SSP_TYPES)})")
                    + ": export-ssp cannot write it; run the scenario itself")
            for n, v in sorted(used) for port in [components[n].ports.get(v)] if n in components
            if port is not None and port.type not in SSP_TYPES]


def _connector(connectors: Any, component: str, fmu: FmuComponent, port: PortSpec, units: dict[str, Any],
               layout: _Layout) -> None:
    """A port's connector with its type (and the units and enumerations it names, collected)."""
    where = f"{component}.{port.name}"
    if port.causality == "parameter" and port.type in ("String", "Enumeration"):
        # A binding needs no connector; OMSimulator cannot import a String connector and libcosim
        # aborts on an Enumeration one. The value is in the .ssv.
        if port.type == "Enumeration":
            layout.enumeration(where, port, written=False)
        return
    kind = port.type
    if kind not in SSP_TYPES:
        return      # an FMI 3 type SSP 1.0 lacks, an array, Binary: unused (``_without_ssp_type``), no connector lost
    if layout.portable and kind == "String" and port.causality == "output" and (component, port.name) not in layout.read:
        layout.changes.append(f"{where}: a String output that no connection reads, left out of the connectors "
                              "(fmpy has no String; OMSimulator cannot import String connectors)")
        return
    if layout.portable and kind == "Enumeration":
        layout.enumeration(where, port)
        layout.changes.append(f"{where}: an Enumeration connector ({port.declared_type or 'no declared type'}) "
                              "written as Integer, its items in teleop's annotation (libcosim aborts on "
                              "Enumeration connectors)")
        kind = "Integer"
    conn = etree.SubElement(connectors, qname(NS_SSD, "Connector"), name=port.name, kind=port.causality)
    if port.description:
        conn.set("description", port.description)
    typ = etree.SubElement(conn, qname(NS_SSC, kind))
    if port.type == "Real" and port.unit:
        typ.set("unit", port.unit)
        units.setdefault(port.unit, _unit_definition(fmu, port.unit))
    if kind == "Enumeration":
        if port.declared_type:
            typ.set("name", port.declared_type)
        layout.enumeration(where, port)


def _component_extras(comp: Any, name: str, bound: bool, every: int, step: float) -> None:
    """A component's parameter binding (its .ssv) and, decimated, its OSP step size hint."""
    if bound:
        etree.SubElement(etree.SubElement(comp, qname(NS_SSD, "ParameterBindings")), qname(NS_SSD, "ParameterBinding"),
                         source=f"resources/{name}.ssv")
    if every != 1:
        ann = etree.SubElement(etree.SubElement(comp, qname(NS_SSD, "Annotations")), qname(NS_SSC, "Annotation"),
                               type=OSP_ANNOTATION)
        etree.SubElement(ann, qname(NS_OSP, "StepSizeHint"), value=repr(every * step))


def _system_annotations(system: Any, scenario: Scenario, layout: _Layout) -> None:
    """OMSimulator's FixedStepMaster and teleop's own annotation, on the System."""
    annotations = etree.SubElement(system, qname(NS_SSD, "Annotations"))
    oms = etree.SubElement(etree.SubElement(etree.SubElement(annotations, qname(NS_SSC, "Annotation"), type=OMS_ANNOTATION),
                                            qname(NS_OMS, "Annotations")), qname(NS_OMS, "SimulationInformation"))
    etree.SubElement(oms, qname(NS_OMS, "FixedStepMaster"), description="oms-ma",
                     stepSize=repr(float(scenario.structure.step)), relativeTolerance="0.0001")
    _teleop_annotation(etree.SubElement(annotations, qname(NS_SSC, "Annotation"), type=TELEOP_ANNOTATION), scenario,
                       layout)


def _type_tables(root: Any, enumerations: dict[str, tuple[tuple[str, int], ...]], units: dict[str, Any]) -> None:
    """The root's ssd:Enumerations and ssd:Units, each sorted by name."""
    if enumerations:
        table = etree.SubElement(root, qname(NS_SSD, "Enumerations"))
        for type_name in sorted(enumerations):
            enum = etree.SubElement(table, qname(NS_SSC, "Enumeration"), name=type_name)
            for item, value in enumerations[type_name]:
                etree.SubElement(enum, qname(NS_SSC, "Item"), name=item, value=str(value))
    if units:
        units_el = etree.SubElement(root, qname(NS_SSD, "Units"))
        for unit_name in sorted(units):
            unit = etree.SubElement(units_el, qname(NS_SSC, "Unit"), name=unit_name)
            unit.append(units[unit_name])


def _default_experiment(root: Any, start: float, stop: float, step: float) -> None:
    """DefaultExperiment with the step as OSP's FixedStepAlgorithm annotation."""
    experiment = etree.SubElement(root, qname(NS_SSD, "DefaultExperiment"), startTime=repr(float(start)),
                                  stopTime=repr(float(stop)))
    ann = etree.SubElement(etree.SubElement(experiment, qname(NS_SSD, "Annotations")), qname(NS_SSC, "Annotation"),
                           type=OSP_ANNOTATION)
    algorithm = etree.SubElement(ann, qname(NS_OSP, "Algorithm"))
    etree.SubElement(algorithm, qname(NS_OSP, "FixedStepAlgorithm"), baseStepSize=repr(float(step)))


def _unit_definition(fmu: FmuComponent, unit: str) -> Any:
    base = etree.Element(qname(NS_SSC, "BaseUnit"))
    for u in fmu.md.unitDefinitions:
        if u.name == unit and u.baseUnit is not None:
            for key in BASE_UNITS:
                if getattr(u.baseUnit, key):
                    base.set(key, str(getattr(u.baseUnit, key)))
            if u.baseUnit.factor != 1.0:
                base.set("factor", repr(float(u.baseUnit.factor)))
            if u.baseUnit.offset:
                base.set("offset", repr(float(u.baseUnit.offset)))
    return base


def _teleop_annotation(parent: Any, scenario: Scenario, layout: _Layout) -> None:
    """What only teleop reads back: everything a run needs that SSP 1.0 has no place for."""
    s = scenario.structure
    t = etree.SubElement(parent, qname(NS_TELEOP, "Scenario"), name=s.name, step=repr(float(s.step)),
                      record_every=str(s.record_every), master=s.master, realtime=to_text("Boolean", s.realtime),
                      seed=str(scenario.seed))
    etree.SubElement(t, qname(NS_TELEOP, "Order")).text = " ".join(s.order)
    etree.SubElement(t, qname(NS_TELEOP, "Record")).text = " ".join(f"{c}.{v}" for c, v in s.record)
    for rule in s.stop:
        bounds = {k: repr(v) for k, v in (("below", rule.below), ("above", rule.above),
                                          ("after", rule.after or None)) if v is not None}
        etree.SubElement(t, qname(NS_TELEOP, "Stop"), when=f"{rule.component}.{rule.variable}", outcome=rule.outcome,
                         **bounds)
    for name in s.order:
        spec = s.components[name]
        derived = "seed" in spec.parameters and spec.parameters["seed"] == derive_seed(scenario.seed, name)
        etree.SubElement(t, qname(NS_TELEOP, "Component"), name=name, every=str(spec.every),
                         derivedSeed=to_text("Boolean", derived))
    etree.SubElement(t, qname(NS_TELEOP, "Experiment")).text = json.dumps(scenario.experiment, sort_keys=True)
    for type_name in sorted(layout.as_integers):     # portable: the Enumerations written as Integers
        enum = etree.SubElement(t, qname(NS_TELEOP, "Enumeration"), name=type_name,
                                variables=" ".join(layout.as_integers[type_name]))
        for item, value in layout.enumerations[type_name]:
            etree.SubElement(enum, qname(NS_TELEOP, "Item"), name=item, value=str(value))


def _ssv_xml(component: str, fmu: FmuComponent, values: dict[str, Any], layout: _Layout) -> Any:
    root = etree.Element(qname(NS_SSV, "ParameterSet"), nsmap={"ssv": NS_SSV, "ssc": NS_SSC}, version="1.0",
                         name=PARAMETER_SET)
    params = etree.SubElement(root, qname(NS_SSV, "Parameters"))
    units: dict[str, Any] = {}
    for name in [p for p in fmu.ports if p in values]:     # FMU order: the same bytes for the same values
        port = fmu.ports[name]
        p = etree.SubElement(params, qname(NS_SSV, "Parameter"), name=name)
        if port.description:
            p.set("description", port.description)
        kind, text = _ssv_value(component, port, values[name], layout)
        v = etree.SubElement(p, qname(NS_SSV, kind), value=text)
        if kind == "Enumeration" and port.declared_type:
            v.set("name", port.declared_type)
        if port.type == "Real" and port.unit:
            v.set("unit", port.unit)
            units.setdefault(port.unit, _unit_definition(fmu, port.unit))
    if units:
        units_el = etree.SubElement(root, qname(NS_SSV, "Units"))
        for unit_name in sorted(units):
            etree.SubElement(units_el, qname(NS_SSC, "Unit"), name=unit_name).append(units[unit_name])
    return root


def _ssv_value(component: str, port: PortSpec, value: Any, layout: _Layout) -> tuple[str, str]:
    """The value type and text of a parameter value: SSP names an Enumeration's value by its item; the
    portable form writes its number as an Integer (ecos refuses an Enumeration value)."""
    if port.type != "Enumeration":
        return port.type, to_text(port.type, value)
    number = typed(port.type, value, port.items)
    item = item_name(number, port.items)
    if not layout.portable:
        return "Enumeration", item or str(number)
    layout.enumeration(f"{component}.{port.name}", port)
    layout.changes.append(f"{component}.{port.name} = {item or number}: an Enumeration value written as Integer "
                          f"{number} in resources/{component}.ssv (ecos refuses an Enumeration value)")
    return "Integer", str(number)


def _xml_bytes(root: Any) -> bytes:
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def _write_zip(out: Path, entries: dict[str, bytes | Path]) -> None:
    """Sorted entries, fixed dates: the same system gives the same bytes. Written to .part, then moved."""
    out.parent.mkdir(parents=True, exist_ok=True)
    part = out.with_name(out.name + ".part")
    try:
        with zipfile.ZipFile(part, "w") as z:
            for name in sorted(entries):
                data = entries[name]
                info = zipfile.ZipInfo(name, date_time=ZIP_DATE)
                info.external_attr = 0o644 << 16
                info.create_system = 3
                payload = data.read_bytes() if isinstance(data, Path) else data
                z.writestr(info, payload, compress_type=zipfile.ZIP_DEFLATED, compresslevel=9)
        os.replace(part, out)
    except OSError as e:
        if e.filename is None:      # a write that failed (a full disk) names no file: the archive is the place
            e.filename = str(out)
        raise
    finally:
        part.unlink(missing_ok=True)

