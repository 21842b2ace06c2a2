"""The numbers of docs/foreign-tools-table.md: FMUs and tools this project did not write, against teleop.

    python bench/foreign_tools_table.py reference DIR [DIR ...]   Reference FMUs: teleop against fmpy
    python bench/foreign_tools_table.py exports [SYSTEM ...]      the exports in libcosimpy, ecospy, fmpy
    python bench/foreign_tools_table.py fmusim FMUSIM             our FMI 2 and FMI 3 builds in fmusim
    python bench/foreign_tools_table.py fmucheck FMUCHECK         our FMI 2 builds in fmuCheck

reference: each FMU in each DIR (Reference-FMUs' `fmus/` build folders, one per FMI version) alone in a
scenario that names it by path and nothing else (teleop takes its DefaultExperiment), run by `teleop
run`, and by fmpy.simulate_fmu as CoSimulation at the step, start and stop teleop resolved, a row every
step; the largest difference over every output column both record (fmpy records no String or Binary).

exports: the loop (scenarios/position-fb-lisa-off.yaml), chains of FMI 2 Reference FMUs (REFERENCE_FMI2,
default /tmp/rb2/fmus) and two Types test FMUs (tests/fmus/types_fmu.py), each exported with `export-ssp`
(the portable default) and stepped STEPS macro steps by tests/foreign_hosts.py in each tool, every tool
in its own process; the largest difference of every Real output against teleop's Jacobi run.

fmusim / fmucheck: `teleop build` (and `--fmi 3`) into the FMU cache, then each FMU run alone by the
program to its DefaultExperiment stop time (1 s: ours declare none), with what `teleop fmu-env` says a C
host must set; counted when it exits 0 with its last row at the stop time (fmusim) or the checker reports
no error (fmuCheck).
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests"), str(ROOT / "tests" / "fmus")]


def teleop(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.ui.cli", *args], capture_output=True, text=True,
                          cwd=ROOT)


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def compare_with_fmpy(fmu: Path, out: Path) -> str:
    """teleop's trace in ``out`` against fmpy.simulate_fmu at the same step, start and stop."""
    from fmpy import simulate_fmu

    summary = json.loads((out / "summary.json").read_text())
    resolved = summary["resolved_scenario"]
    rows = list(csv.DictReader(open(out / "trace.csv")))
    columns = [c for c in summary["trace"]["columns"] if c != "time"]
    try:
        ref = simulate_fmu(str(fmu), fmi_type="CoSimulation", start_time=resolved.get("start_time") or 0.0,
                           stop_time=resolved["stop_time"], step_size=resolved["step"],
                           output_interval=resolved["step"], output=[c.split(".", 1)[1] for c in columns] or None)
    except Exception as e:  # noqa: BLE001 -- what fmpy says is the measurement
        return f"fmpy: {e}"
    shared = [c for c in columns if c.split(".", 1)[1] in ref.dtype.names]
    worst, where = 0.0, ""
    for r, w in zip(rows, ref):
        for c in shared:
            a, b = _number(r[c]), w[c.split(".", 1)[1]]
            d = abs(a - float(b)) if a is not None else math.inf
            if d > worst:
                worst, where = d, c
    times = max(abs(float(r["time"]) - float(w["time"])) for r, w in zip(rows, ref))
    left = sorted(set(columns) - set(shared))
    return (f"{summary['outcome']} at {rows[-1]['time']} s; rows teleop {len(rows)}, fmpy {len(ref)}; "
            f"{len(shared)} columns compared{' (not ' + ', '.join(left) + ')' if left else ''}; "
            f"max |time| {times:g}; max abs {worst:g}{' (' + where + ')' if where else ''}")


def reference(dirs: list[Path]) -> int:
    with tempfile.TemporaryDirectory(prefix="teleop-reference-") as tmp:
        for folder in dirs:
            for fmu in sorted(folder.glob("*.fmu")):
                work = Path(tmp) / f"{folder.parent.name}-{fmu.stem}"
                work.mkdir()
                scenario = work / "s.yaml"
                scenario.write_text(f"name: {fmu.stem}\ncomponents:\n  m: {{fmu: {fmu}}}\n")
                proc = teleop("run", str(scenario), "--out", str(work / "out"))
                if proc.returncode != 0:
                    print(f"{fmu}: teleop exit {proc.returncode}: {' '.join(proc.stderr.split())}")
                    continue
                print(f"{fmu}: {compare_with_fmpy(fmu, work / 'out')}")
    return 0


REFERENCE_CHAIN = """name: reference-chain
step: 0.01
stop_time: 5
master: jacobi
components:
  dq: {{fmu: {d}/Dahlquist.fmu, parameters: {{k: 2}}}}
  ball: {{fmu: {d}/BouncingBall.fmu, parameters: {{e: 0.8}}}}
  stair: {{fmu: {d}/Stair.fmu}}
  fa: {{fmu: {d}/Feedthrough.fmu, inputs: {{Boolean_input: true}}}}
  fb: {{fmu: {d}/Feedthrough.fmu}}
connections:
  - dq.x -> fa.Float64_continuous_input
  - ball.h -> fa.Float64_discrete_input
  - stair.counter -> fa.Int32_input
  - fa.Float64_continuous_output -> fb.Float64_continuous_input
  - fa.Float64_discrete_output -> fb.Float64_discrete_input
  - fa.Int32_output -> fb.Int32_input
  - fa.Boolean_output -> fb.Boolean_input
"""
"""Every FMI 2 Reference FMU but Resource (no input to feed) and VanDerPol, which has Stair's GUID in
v0.0.41 ({BD403596-...}): libcosim loads FMUs by GUID and then finds no vdp.x0 (WITH_VANDERPOL below)."""
WITH_VANDERPOL = REFERENCE_CHAIN.replace("name: reference-chain", "name: reference-chain-vdp").replace(
    "components:\n", "components:\n  vdp: {{fmu: {d}/VanDerPol.fmu, parameters: {{mu: 1.5}}}}\n").replace(
    "  - dq.x -> fa.Float64_continuous_input", "  - vdp.x0 -> fa.Float64_continuous_input")
STEPS = {"loop": 5000, "foreign": 500, "foreign, VanDerPol beside Stair": 500, "typed": 200,
         "typed, enumerations used": 200}
"""Macro steps per system: 5 s of the loop (1 ms) and of the Reference chain (10 ms), 2 s of the Types pair."""


def export_systems(tmp: Path) -> dict[str, Path]:
    """The three systems as exported .ssp files (export-ssp's default, portable form)."""
    import testfmus

    from test_export_portable import system

    fmi2 = Path(os.environ.get("REFERENCE_FMI2", "/tmp/rb2/fmus"))
    (tmp / "reference-chain.yaml").write_text(REFERENCE_CHAIN.format(d=fmi2))
    (tmp / "reference-chain-vdp.yaml").write_text(WITH_VANDERPOL.format(d=fmi2))
    types = testfmus.build("Types", tmp)
    sources = {"loop": ROOT / "scenarios" / "position-fb-lisa-off.yaml", "foreign": tmp / "reference-chain.yaml",
               "foreign, VanDerPol beside Stair": tmp / "reference-chain-vdp.yaml",
               "typed": system(tmp, types, enumerations=False),
               "typed, enumerations used": system(tmp, types, enumerations=True)}
    out = {}
    for label, source in sources.items():
        ssp = tmp / f"{label.replace(', ', '-').replace(' ', '-')}.ssp"
        proc = teleop("export-ssp", str(source), str(ssp))
        if proc.returncode != 0:
            raise SystemExit(f"export-ssp {source}: {proc.stderr}")
        out[label] = ssp
    return out


def worst(ours: dict[str, list[float]], theirs: dict[str, list[float]], first: int = 0) -> tuple[float, str, int]:
    out = (0.0, "", -1)
    for v, xs in ours.items():
        for i, (a, b) in enumerate(zip(xs[first:], theirs[v][first:], strict=True)):
            d = abs(a - b) if math.isfinite(a) and math.isfinite(b) else (0.0 if a == b else math.inf)
            if d > out[0]:
                out = (d, v, i + first + 1)
    return out


def read_one_transfer_later(ours: dict[str, list[float]], theirs: dict[str, list[float]]) -> list[str]:
    """The variables that differ as read, and equal teleop's value one row later in the tool: an output that
    follows its input at once (Feedthrough) read after the tool has set the next step's inputs (ecos)."""
    out = []
    for v, xs in ours.items():
        if xs != theirs[v] and theirs[v][:-1] == xs[1:]:
            out.append(v)
    return out


def equal_from(ours: dict[str, list[float]], theirs: dict[str, list[float]]) -> int | None:
    """The first step after which every variable is equal to teleop's to the end, or None."""
    last = -1
    for v, xs in ours.items():
        for i, (a, b) in enumerate(zip(xs, theirs[v])):
            if a != b and not (math.isnan(a) and math.isnan(b)):
                last = max(last, i)
    steps = len(next(iter(ours.values()), []))
    return None if last == steps - 1 else last + 2


LIBCOSIM_REASON = """import sys
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy._internal import get_last_error_message
log_output_level(CosimLogLevel.FATAL)
try:
    CosimExecution.from_ssp_file(sys.argv[1])
except AssertionError:
    print(get_last_error_message())
"""


def libcosim_reason(ssp: Path) -> str:
    """What libcosim says when it cannot make an execution of ``ssp`` (libcosimpy asserts without it)."""
    proc = subprocess.run([sys.executable, "-c", LIBCOSIM_REASON, str(ssp)], capture_output=True, text=True)
    return proc.stdout.strip()


def exports(only: list[str]) -> int:
    from foreign_hosts import in_subprocess, real_outputs

    with tempfile.TemporaryDirectory(prefix="teleop-exports-") as tmp:
        for label, ssp in export_systems(Path(tmp)).items():
            if only and label not in only:
                continue
            steps = STEPS[label]
            variables = real_outputs(ssp)
            ours = in_subprocess("teleop", ssp, steps, variables, master="jacobi")
            print(f"== {label}: {ssp.name}, {len(variables)} Real outputs, {steps} steps")
            for tool in ("libcosim", "ecos", "fmpy"):
                try:
                    theirs = in_subprocess(tool, ssp, steps, variables)
                except RuntimeError as e:
                    last = [line for line in str(e).splitlines() if line.strip()][-1].strip()[:300]
                    if tool == "libcosim":
                        last += f" ({libcosim_reason(ssp)})"
                    print(f"  {tool:9s} fails: {str(e).splitlines()[0]} ... {last}")
                    continue
                d, where, row = worst(ours.rows, theirs.rows)
                d1, where1, row1 = worst(ours.rows, theirs.rows, first=1)
                later = read_one_transfer_later(ours.rows, theirs.rows)
                rest = worst({v: xs for v, xs in ours.rows.items() if v not in later}, theirs.rows)
                print(f"  {tool:9s} max abs {d:g} ({where or '-'}, after step {row}); "
                      f"from step 2 on: {d1:g} ({where1 or '-'}, after step {row1})"
                      + f"; equal to the end from step {equal_from(ours.rows, theirs.rows)} on"
                      + (f"; equal one row later: {', '.join(later)}; the others: max abs {rest[0]:g}"
                         if later else ""))
    return 0


def our_fmus() -> list[tuple[int, Path]]:
    from fmus import FMU_MODULES
    from fmus.build import cached_path

    for fmi in (2, 3):
        proc = teleop("build", "--fmi", str(fmi))
        if proc.returncode != 0:
            raise SystemExit(proc.stderr)
    return [(fmi, cached_path(name, fmi)) for fmi in (2, 3) for name in FMU_MODULES]


def host_env(fmu: Path) -> dict[str, str]:
    """What `teleop fmu-env` says a C host must set to load ``fmu`` (libpython preloaded, PYTHONHOME, ...)."""
    proc = teleop("fmu-env", "--json", str(fmu))
    if proc.returncode != 0:
        raise SystemExit(proc.stderr)
    return {**os.environ, **json.loads(proc.stdout)["variables"]}


def stop_time(fmu: Path) -> float:
    from fmpy import read_model_description

    experiment = read_model_description(str(fmu)).defaultExperiment
    return float(experiment.stopTime) if experiment and experiment.stopTime else 1.0   # ours declare none


def fmusim(program: Path) -> int:
    with tempfile.TemporaryDirectory(prefix="teleop-fmusim-") as tmp:
        ran = {2: 0, 3: 0}
        fmus = our_fmus()
        for fmi, fmu in fmus:
            csv_out = Path(tmp) / f"{fmi}-{fmu.stem}.csv"
            proc = subprocess.run([str(program), "--interface-type", "cs", "--stop-time", str(stop_time(fmu)),
                                   "--output-file", str(csv_out), str(fmu)],
                                  capture_output=True, text=True, timeout=600, env=host_env(fmu))
            rows = list(csv.reader(open(csv_out))) if csv_out.exists() else []
            last = rows[-1][0] if len(rows) > 1 else "-"
            ok = proc.returncode == 0 and last != "-" and math.isclose(float(last), stop_time(fmu), abs_tol=1e-9)
            ran[fmi] += ok
            said = " ".join((proc.stdout + proc.stderr).split())[:300]
            print(f"FMI {fmi} {fmu.stem:10s} exit {proc.returncode}, last row t = {last}"
                  f"{'' if ok else ': ' + said}")
        for fmi, n in ran.items():
            print(f"FMI {fmi}: {n} of {sum(1 for f, _ in fmus if f == fmi)} run to their stop time")
    return 0


def fmucheck(program: Path) -> int:
    fmus = [fmu for fmi, fmu in our_fmus() if fmi == 2]
    clean = 0
    with tempfile.TemporaryDirectory(prefix="teleop-fmucheck-") as tmp:
        for fmu in fmus:
            proc = subprocess.run([str(program), "-h", "1e-3", "-s", str(stop_time(fmu)), "-o",
                                   str(Path(tmp) / f"{fmu.stem}.csv"), "-f", str(fmu)],
                                  capture_output=True, text=True, timeout=600, env=host_env(fmu))
            text = proc.stdout + proc.stderr
            counts = {k: re.search(rf"Checker reported:.*?(\d+) {k}\(s\)", text, re.S) for k in ("Warning", "Error")}
            warnings, errors = (int(m[1]) if m else -1 for m in counts.values())
            fatal = re.search(r"(\d+) Fatal error", text)
            fmu_said = re.search(r"FMU reported:\s*(\d+) warning\(s\) and error\(s\)", text)
            clean += errors == 0 and not fatal
            print(f"{fmu.stem:10s} exit {proc.returncode}: checker {errors} errors, {warnings} warnings"
                  f"{', ' + fatal[1] + ' fatal' if fatal else ''}; FMU reported "
                  f"{fmu_said[1] if fmu_said else '?'} warnings and errors")
    print(f"{clean} of {len(fmus)} FMI 2 FMUs without an error")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    sub.add_parser("reference").add_argument("dirs", nargs="+", type=Path)
    sub.add_parser("exports").add_argument("only", nargs="*", help=f"of {', '.join(STEPS)} (default: all)")
    sub.add_parser("fmusim").add_argument("program", type=Path)
    sub.add_parser("fmucheck").add_argument("program", type=Path)
    args = parser.parse_args(argv)
    jobs: dict[str, Any] = {"reference": lambda: reference(args.dirs), "exports": lambda: exports(args.only),
                            "fmusim": lambda: fmusim(args.program), "fmucheck": lambda: fmucheck(args.program)}
    return jobs[args.what]()


if __name__ == "__main__":
    raise SystemExit(main())
