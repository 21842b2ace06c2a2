"""Build the test FMUs of tests/fmus/: every FMI 2 type and status, made by us.

    Types        pythonfmu  Real, Integer, Boolean, String, Enumeration parameters, inputs, outputs
    Chatty       pythonfmu  log messages (OK, Warning, Error statuses); a raising step (fmi2Fatal)
    Terminator   pythonfmu  ends the simulation itself: fmi2Discard + fmi2GetBooleanStatus(fmi2Terminated)
    Types3       pythonfmu3 FMI 3.0: Float64, Int32, Boolean, String parameters, inputs, outputs;
                            terminateSimulation at stop_at (needs `pip install pythonfmu3`)
    Warner       C          fmi2DoStep returns fmi2Warning every warn_every steps (and logs why);
                            fmi2Error from the step at error_at (pythonfmu has only fmi2Fatal)
    CTerminator  C          Terminator's behaviour without Python inside (a host calls it GIL-free;
                            fmu-env has nothing to preload for it)
    Crash        C          fmi2DoStep crashes (SIGSEGV) from crash_at, or never returns from hang_at
    Faulty       C          every FMI call answers the status its instance name asks for (``c/faulty.c``);
                            inputs of every type with non-zero starts, bounds, a unit from a declared type

pythonfmu 0.7.0 cannot return fmi2Warning from any call (a true do_step is fmi2OK,
a false one fmi2Discard with Terminated), so Warner is C (``c/status.c``), compiled
at test time against the FMI 2 headers FMPy ships (``fmpy/c-code``). The compiler is ``$CC``, else
``cc``, ``gcc`` or ``clang`` on PATH, else ``python -m ziglang cc`` when the
PyPI package ziglang is installed. Without one, ``build_c`` raises
``NoCompiler``, whose message says so; tests turn it into a skip (as
``NoPythonFMU3`` for the FMI 3 ones without pythonfmu3).

Our own slaves as FMI 3 FMUs: ``fmus.build.build_fmu3`` (``teleop build --fmi 3``).

This folder has no ``__init__.py`` on purpose: ``tests/`` is on sys.path
during the tests, and a package named ``fmus`` there would hide the real one.
Import this module by path (``load_testfmus()`` in the tests) or put this folder on sys.path.

Command line: ``python tests/fmus/testfmus.py DEST`` builds all of them into DEST.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable
from xml.sax.saxutils import quoteattr

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
PYTHON_FMUS = {"Types": HERE / "types_fmu.py", "Chatty": HERE / "chatty_fmu.py",
               "Terminator": HERE / "terminator_fmu.py"}
FMI3_FMUS = {"Types3": HERE / "types3_fmu.py"}
C_SOURCE = HERE / "c" / "status.c"
C3_SOURCE = HERE / "c" / "types3.c"
CRASH_SOURCE = HERE / "c" / "crash.c"
CRASH_FMUS = ("Crash",)
"""C test FMUs that crash or hang (``c/crash.c``): what containment of a trial is tested with."""
FAULTY_SOURCE = HERE / "c" / "faulty.c"
FAULTY = "Faulty"
"""An FMI 2 test FMU in C (``c/faulty.c``) whose every FMI call answers the status its instance name asks for."""
C3_FMUS = ("Feedthrough3",)
"""FMI 3 test FMUs in C (``c/types3.c``): every FMI 3 scalar type, Binary (``Binary_in`` of at most 8 bytes,
``Binary_stamp``: its bytes and the step count, ``Binary_sum``: their sum), an Enumeration, an array."""
FMI3_SCALARS = ("Float64", "Float32", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64",
                "Boolean", "Enumeration", "Binary")
"""The types of Feedthrough3's <T>_in (value reference 2k+1) and <T>_out (2k+2) ports, in that order."""
ZIP_DATE = (1980, 1, 1, 0, 0, 0)
_GUID_NAMESPACE = uuid.UUID("0e5bb7d2-3f55-4a5f-9c0c-3b1f4f6f1a13")


class CannotBuild(RuntimeError):
    """A test FMU that needs something this machine lacks; the message says what (tests skip on it)."""


class NoCompiler(CannotBuild):
    """No C compiler here: the C test FMUs cannot be built."""


class NoPythonFMU3(CannotBuild):
    """pythonfmu3 is not installed: the FMI 3 test FMUs cannot be built."""


@dataclass(frozen=True)
class CModel:
    name: str
    description: str
    stop_at: float
    warn_every: int


C_MODELS = {
    "Warner": CModel("Warner", "Returns fmi2Warning from every warn_every-th fmi2DoStep and logs why", -1.0, 10),
    "CTerminator": CModel("CTerminator", "Ends the simulation itself: the step starting at stop_at returns "
                                         "fmi2Discard and fmi2GetBooleanStatus(fmi2Terminated) is true", 0.5, 0),
}
ALL = (*PYTHON_FMUS, *FMI3_FMUS, *C_MODELS, FAULTY, *C3_FMUS, *CRASH_FMUS)


def build_python(name: str, dest_dir: Path) -> Path:
    """A pythonfmu test FMU, built like ours (fmus.build: deterministic, the fmus package bundled)."""
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    from fmus.build import build_slave_fmu

    return build_slave_fmu(PYTHON_FMUS[name], Path(dest_dir) / f"{name}.fmu")


def c_compiler() -> list[str] | None:
    """The command that compiles C here, or None."""
    if os.environ.get("CC"):
        return os.environ["CC"].split()
    for cc in ("cc", "gcc", "clang"):
        path = shutil.which(cc)
        if path:
            return [path]
    try:
        import ziglang  # noqa: F401  (PyPI's ziglang carries a C compiler: zig cc)
    except ImportError:
        return None
    return [sys.executable, "-m", "ziglang", "cc"]


def fmi_headers() -> Path:
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"


def _platform() -> tuple[str, str]:
    """FMI 2 binaries folder and library suffix for this machine."""
    import fmpy

    if fmpy.system not in ("linux", "darwin"):
        raise NoCompiler(f"the C test FMUs are built on Linux and macOS only, not on {fmpy.system}")
    return fmpy.platform, fmpy.sharedLibraryExtension


def build_c(name: str, dest_dir: Path) -> Path:
    """A C test FMU (Warner, CTerminator, Feedthrough3) compiled here; raises NoCompiler when there is no
    compiler."""
    if name in C3_FMUS:
        return _build_c_fmu(name, dest_dir, C3_SOURCE, [], c3_model_description(name))
    if name in CRASH_FMUS:
        return _build_c_fmu(name, dest_dir, CRASH_SOURCE, [], crash_model_description(name))
    if name == FAULTY:
        return _build_c_fmu(name, dest_dir, FAULTY_SOURCE, [], faulty_model_description())
    model = C_MODELS[name]
    return _build_c_fmu(name, dest_dir, C_SOURCE, [f"-DSTOP_AT_DEFAULT={model.stop_at!r}",
                                                   f"-DWARN_EVERY_DEFAULT={model.warn_every}"],
                        c_model_description(model))


def _build_c_fmu(name: str, dest_dir: Path, source: Path, defines: list[str], description: str) -> Path:
    cc = c_compiler()
    if cc is None:
        raise NoCompiler("no C compiler found (set CC, install gcc or clang, or `pip install ziglang`): "
                         f"the C test FMU {name} cannot be built")
    platform, suffix = _platform()
    dest = Path(dest_dir) / f"{name}.fmu"
    dest.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"teleop-cfmu-{name}-") as tmp:
        lib = Path(tmp) / f"{name}{suffix}"
        cmd = [*cc, "-shared", "-fPIC", "-O2", "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-Wall", "-Wextra",
               "-fvisibility=hidden", f"-I{fmi_headers()}", *defines, "-o", str(lib), str(source)]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"compiling {source.name} for {name} failed:\n{' '.join(cmd)}\n{proc.stderr}")
        folder = _fmi3_platform(platform) if source == C3_SOURCE else platform
        entries = {
            "modelDescription.xml": description.encode("utf-8"),
            f"binaries/{folder}/{name}{suffix}": lib.read_bytes(),
            f"sources/{source.name}": source.read_bytes(),
        }
        part = dest.with_name(f".{dest.name}.{os.getpid()}.part")
        with zipfile.ZipFile(part, "w") as z:
            for entry in sorted(entries):
                info = zipfile.ZipInfo(entry, date_time=ZIP_DATE)
                info.external_attr = (0o755 if entry.startswith("binaries/") else 0o644) << 16
                info.create_system = 3
                z.writestr(info, entries[entry], compress_type=zipfile.ZIP_DEFLATED, compresslevel=9)
        os.replace(part, dest)
    return dest


def c_model_description(model: CModel) -> str:
    """modelDescription.xml of a C test FMU (value references as in status.c), deterministic GUID."""
    variables = [
        ("u", "input", "continuous", None, '<Real start="0.0"/>', "Real input; y = u + time"),
        ("y", "output", "continuous", "calculated", "<Real/>", "Real output: u + time at the end of the step"),
        ("stop_at", "parameter", "fixed", None, f'<Real start="{model.stop_at!r}" unit="s"/>',
         "The step starting at t >= stop_at returns fmi2Discard and ends the simulation (<0: never)"),
        ("warn_every", "parameter", "fixed", None, f'<Integer start="{model.warn_every}"/>',
         "Every warn_every-th step returns fmi2Warning (0: never)"),
        ("steps", "output", "discrete", "calculated", "<Integer/>", "Steps completed"),
        ("terminated", "output", "discrete", "calculated", "<Boolean/>", "True once the FMU ended the simulation"),
        ("phase", "output", "discrete", "calculated", "<String/>", "running, warned or terminated"),
        ("error_at", "parameter", "fixed", None, '<Real start="-1.0" unit="s"/>',
         "The step starting at t >= error_at returns fmi2Error (<0: never)"),
    ]
    rows = []
    for vr, (name, causality, variability, initial, typed, description) in enumerate(variables):
        init = f' initial="{initial}"' if initial else ""
        rows.append(f'    <ScalarVariable name="{name}" valueReference="{vr}" causality="{causality}" '
                    f'variability="{variability}"{init} description={quoteattr(description)}>{typed}'
                    "</ScalarVariable>")
    outputs = [i + 1 for i, v in enumerate(variables) if v[1] == "output"]
    body = "\n".join(rows)
    # y = u + time: direct feedthrough from u (index 1); the others depend on nothing.
    deps = {i: ("1" if variables[i - 1][0] == "y" else "") for i in outputs}
    unknowns = "\n".join(f'      <Unknown index="{i}" dependencies="{deps[i]}"/>' for i in outputs)
    initial = unknowns
    template = f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{model.name}" guid="{{GUID}}" description={quoteattr(model.description)}
  generationTool="teleop-cosim tests/fmus (C)" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{model.name}" canHandleVariableCommunicationStepSize="true"
    canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true"/>
  <UnitDefinitions><Unit name="s"><BaseUnit s="1"/></Unit></UnitDefinitions>
  <LogCategories>
    <Category name="logAll" description="Life-cycle messages"/>
    <Category name="logStatusWarning" description="Why a step returned fmi2Warning"/>
    <Category name="logStatusDiscard" description="Why a step returned fmi2Discard"/>
    <Category name="logStatusError" description="Why a call returned fmi2Error"/>
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="1.0" stepSize="0.01"/>
  <ModelVariables>
{body}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{unknowns}
    </Outputs>
    <InitialUnknowns>
{initial}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""
    guid = uuid.uuid5(_GUID_NAMESPACE, hashlib.sha256(template.encode() + C_SOURCE.read_bytes()).hexdigest())
    return template.replace("{GUID}", "{%s}" % guid)


def crash_model_description(name: str) -> str:
    """modelDescription.xml of Crash (value references as in crash.c), deterministic GUID."""
    variables = [("u", "input", "continuous", "", '<Real start="0.0"/>'),
                 ("y", "output", "continuous", ' initial="calculated"', "<Real/>"),
                 ("crash_at", "parameter", "fixed", "", '<Real start="-1.0" unit="s"/>'),
                 ("hang_at", "parameter", "fixed", "", '<Real start="-1.0" unit="s"/>')]
    body = "\n".join(f'    <ScalarVariable name="{n}" valueReference="{vr}" causality="{c}" variability="{v}"{i}>'
                     f"{t}</ScalarVariable>" for vr, (n, c, v, i, t) in enumerate(variables))
    template = f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{name}" guid="{{GUID}}"
  description="fmi2DoStep crashes (SIGSEGV) from crash_at or never returns from hang_at"
  generationTool="teleop-cosim tests/fmus (C)" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{name}" canHandleVariableCommunicationStepSize="true"
    canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true"/>
  <UnitDefinitions><Unit name="s"><BaseUnit s="1"/></Unit></UnitDefinitions>
  <DefaultExperiment startTime="0.0" stopTime="1.0" stepSize="0.01"/>
  <ModelVariables>
{body}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies="1"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="2" dependencies="1"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""
    guid = uuid.uuid5(_GUID_NAMESPACE, hashlib.sha256(template.encode() + CRASH_SOURCE.read_bytes()).hexdigest())
    return template.replace("{GUID}", "{%s}" % guid)


def faulty_model_description() -> str:
    """modelDescription.xml of Faulty (value references as in faulty.c), deterministic GUID: starts that are not
    zero, bounds, a unit given by a declared type only."""
    variables = [
        ("u", "input", "continuous", None, '<Real declaredType="Speed" start="1.5" min="-8" max="8"/>', "Real input"),
        ("y", "output", "continuous", "calculated", "<Real/>", "gain * u + time at the end of the step"),
        ("k", "input", "discrete", None, '<Integer start="3" min="-100" max="100"/>', "Integer input"),
        ("n", "output", "discrete", "calculated", "<Integer/>", "k + steps completed"),
        ("b", "input", "discrete", None, '<Boolean start="true"/>', "Boolean input"),
        ("b_out", "output", "discrete", "calculated", "<Boolean/>", "not b"),
        ("s", "input", "discrete", None, '<String start="hi"/>', "String input"),
        ("s_out", "output", "discrete", "calculated", "<String/>", "s, then !"),
        ("gain", "parameter", "fixed", None, '<Real start="2.0" min="0.5" max="4"/>', "y = gain * u + time"),
        ("prior", "output", "discrete", "calculated", "<Integer/>",
         "the last fmi2DoStep's noSetFMUStatePriorToCurrentPoint"),
        ("scratch", "local", "continuous", "calculated", "<Real/>", "set and got as it is"),
    ]
    rows = []
    for vr, (name, causality, variability, initial, typed, description) in enumerate(variables):
        init = f' initial="{initial}"' if initial else ""
        rows.append(f'    <ScalarVariable name="{name}" valueReference="{vr}" causality="{causality}" '
                    f'variability="{variability}"{init} description={quoteattr(description)}>{typed}'
                    "</ScalarVariable>")
    outputs = [i + 1 for i, v in enumerate(variables) if v[1] == "output"]
    # each output but prior (10) depends on the input before it (index = its own - 1)
    unknowns = "\n".join(f'      <Unknown index="{i}" dependencies="{i - 1 if i < 10 else ""}"/>' for i in outputs)
    template = f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{FAULTY}" guid="{{GUID}}"
  description="Every FMI call answers the status its instance name asks for (faulty.c)"
  generationTool="teleop-cosim tests/fmus (C)" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{FAULTY}" canHandleVariableCommunicationStepSize="true"
    canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true"/>
  <UnitDefinitions><Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit></UnitDefinitions>
  <TypeDefinitions><SimpleType name="Speed"><Real unit="m/s"/></SimpleType></TypeDefinitions>
  <LogCategories>
    <Category name="logStatusWarning" description="Why a call answered fmi2Warning"/>
    <Category name="logStatusError" description="Why a call answered fmi2Discard, fmi2Error or fmi2Fatal"/>
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="1.0" stepSize="0.125"/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{unknowns}
    </Outputs>
    <InitialUnknowns>
{unknowns}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""
    guid = uuid.uuid5(_GUID_NAMESPACE, hashlib.sha256(template.encode() + FAULTY_SOURCE.read_bytes()).hexdigest())
    return template.replace("{GUID}", "{%s}" % guid)


def _fmi3_platform(fmi2_platform: str) -> str:
    """FMI 3's binaries folder (x86_64-linux) for FMI 2's (linux64)."""
    import platform

    machine = {"amd64": "x86_64", "arm64": "aarch64"}.get(platform.machine().lower(), platform.machine().lower())
    return f"{machine}-{'darwin' if fmi2_platform.startswith('darwin') else 'linux'}"


def c3_model_description(name: str) -> str:
    """modelDescription.xml of Feedthrough3 (value references as in types3.c), deterministic token."""
    rows = ['    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>']
    for k, kind in enumerate(FMI3_SCALARS):
        for vr, causality in ((2 * k + 1, "input"), (2 * k + 2, "output")):
            variability = "continuous" if kind.startswith("Float") else "discrete"
            extra = ' declaredType="Option"' if kind == "Enumeration" else ""
            start = {"Enumeration": ' start="1"', "Boolean": ' start="false"', "Binary": ""}.get(kind, ' start="0"')
            # Binary_in: at most 8 bytes (the C FMU takes 64: the host must check the declared maxSize)
            body = ' maxSize="8"><Start value="0102"/></Binary>' if kind == "Binary" and causality == "input" else "/>"
            rows.append(f'    <{kind} name="{kind}_{causality[:-3] if causality == "input" else "out"}" '
                        f'valueReference="{vr}" causality="{causality}" variability="{variability}"{extra}'
                        f'{start if causality == "input" else ""}{body}')
    rows.append('    <UInt64 name="steps" valueReference="30" causality="output" variability="discrete"/>')
    rows.append('    <Float64 name="vec" valueReference="31" causality="output" variability="continuous">'
                '<Dimension start="3"/></Float64>')
    rows.append('    <Binary name="Binary_stamp" valueReference="32" causality="output" variability="discrete"/>')
    rows.append('    <Int32 name="Binary_sum" valueReference="34" causality="output" variability="discrete"/>')
    outputs = [2 * k + 2 for k in range(len(FMI3_SCALARS))] + [30, 31, 32, 34]
    template = f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="{name}" instantiationToken="{{TOKEN}}"
  description="Every FMI 3 scalar type, a Binary, an Enumeration and an array: each output is its input"
  generationTool="teleop-cosim tests/fmus (C)" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="{name}" canHandleVariableCommunicationStepSize="true"
    canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUState="false" canSerializeFMUState="false"/>
  <TypeDefinitions>
    <EnumerationType name="Option"><Item name="Option 1" value="1"/><Item name="Option 2" value="2"/></EnumerationType>
  </TypeDefinitions>
  <LogCategories>
    <Category name="logAll" description="Life-cycle messages"/>
    <Category name="logStatusError" description="Why a call returned fmi3Error"/>
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="1.0" stepSize="0.1"/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
{chr(10).join(f'    <Output valueReference="{vr}"/>' for vr in outputs)}
{chr(10).join(f'    <InitialUnknown valueReference="{vr}"/>' for vr in outputs)}
  </ModelStructure>
</fmiModelDescription>
"""
    token = uuid.uuid5(_GUID_NAMESPACE, hashlib.sha256(template.encode() + C3_SOURCE.read_bytes()).hexdigest())
    return template.replace("{TOKEN}", "{%s}" % token)


def _pythonfmu3_build(script: Path, stage: Path, dest: Path, project_files: list[Path]) -> Path:
    """pythonfmu3's builder in a fresh interpreter (the host has the FMI 2 ``fmus`` package imported), then
    the zip rewritten with sorted entries and fixed dates."""
    try:
        import pythonfmu3  # noqa: F401
    except ImportError:
        raise NoPythonFMU3(f"pythonfmu3 is not installed (`pip install pythonfmu3`): {dest.name} cannot be built") \
            from None
    raw = stage / "raw"
    code = ("import sys; sys.path.insert(0, sys.argv[1]); from pythonfmu3 import FmuBuilder; "
            "print(FmuBuilder.build_FMU(sys.argv[2], dest=sys.argv[3], project_files=sys.argv[4:]))")
    proc = subprocess.run([sys.executable, "-c", code, str(stage), str(script), str(raw), *map(str, project_files)],
                          capture_output=True, text=True, cwd=stage)
    if proc.returncode != 0:
        raise RuntimeError(f"pythonfmu3 could not build {script.name}:\n{proc.stderr}")
    built = Path(proc.stdout.strip().splitlines()[-1])
    dest.parent.mkdir(parents=True, exist_ok=True)
    part = dest.with_name(f".{dest.name}.{os.getpid()}.part")
    with zipfile.ZipFile(built) as zin, zipfile.ZipFile(part, "w") as zout:
        for info in sorted(zin.infolist(), key=lambda i: i.filename):
            if info.is_dir():
                continue
            out = zipfile.ZipInfo(info.filename, date_time=ZIP_DATE)
            out.external_attr = (0o755 if info.filename.startswith("binaries/") else 0o644) << 16
            out.create_system = 3
            zout.writestr(out, zin.read(info.filename), compress_type=zipfile.ZIP_DEFLATED, compresslevel=9)
    os.replace(part, dest)
    return dest


def build_fmi3(name: str, dest_dir: Path) -> Path:
    """An FMI 3 test FMU (Types3) made with pythonfmu3; raises NoPythonFMU3 without it."""
    with tempfile.TemporaryDirectory(prefix=f"teleop-fmi3-{name}-") as tmp:
        stage = Path(tmp)
        shutil.copy2(FMI3_FMUS[name], stage / FMI3_FMUS[name].name)
        return _pythonfmu3_build(stage / FMI3_FMUS[name].name, stage, Path(dest_dir) / f"{name}.fmu", [])


FOREIGN_SSPS = {p.name: p for p in sorted((HERE / "ssp").iterdir()) if (p / "SystemStructure.ssd").is_file()}
"""Hand-written SSPs in the styles of other tools (tests/fmus/ssp/<name>/): the import side of the exchange."""


def build_foreign_ssp(name: str, dest_dir: Path, fmus: dict[str, Path] | None = None) -> Path:
    """tests/fmus/ssp/<name>/ packed as <dest_dir>/<name>.ssp with the test FMUs its SSD names
    (``source="resources/X.fmu"``), built into dest_dir unless given in ``fmus``."""
    import re

    folder = FOREIGN_SSPS[name]
    ssd = (folder / "SystemStructure.ssd").read_text(encoding="utf-8")
    entries: dict[str, bytes] = {}
    for path in sorted(folder.rglob("*")):
        if path.is_file():
            entries[path.relative_to(folder).as_posix()] = path.read_bytes()
    for fmu in sorted(set(re.findall(r'source="resources/([A-Za-z0-9_]+)\.fmu"', ssd))):
        path = (fmus or {}).get(fmu) or build(fmu, dest_dir)
        entries[f"resources/{fmu}.fmu"] = Path(path).read_bytes()
    dest = Path(dest_dir) / f"{name}.ssp"
    with zipfile.ZipFile(dest, "w") as z:
        for entry in sorted(entries):
            info = zipfile.ZipInfo(entry, date_time=ZIP_DATE)
            info.external_attr = 0o644 << 16
            z.writestr(info, entries[entry], compress_type=zipfile.ZIP_DEFLATED)
    return dest


def build(name: str, dest_dir: Path) -> Path:
    """Any test FMU by name."""
    if name in PYTHON_FMUS:
        return build_python(name, dest_dir)
    if name in FMI3_FMUS:
        return build_fmi3(name, dest_dir)
    return build_c(name, dest_dir)


def build_all(dest_dir: Path) -> tuple[dict[str, Path], dict[str, str]]:
    """Every test FMU that can be built here, and why the others could not."""
    built, missing = {}, {}
    for name in ALL:
        try:
            built[name] = build(name, dest_dir)
        except CannotBuild as e:
            missing[name] = str(e)
    return built, missing


if __name__ == "__main__":
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "test-fmus")
    fmus, skipped = build_all(out)
    for n, p in fmus.items():
        print(f"built {n:<10} {p}")
    for n, why in skipped.items():
        print(f"skip  {n:<10} {why}")


def edited_zip(source: Path, target: Path, edit: Callable[[str, bytes], bytes]) -> Path:
    """A copy of the archive ``source`` at ``target`` with every entry's bytes passed through ``edit(name, data)``
    (the tests' way to make a broken SSP from a good one)."""
    with zipfile.ZipFile(source) as zin, zipfile.ZipFile(target, "w") as zout:
        for entry in zin.namelist():
            zout.writestr(entry, edit(entry, zin.read(entry)))
    return target
