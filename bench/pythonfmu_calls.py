"""pythonfmu's C++ layer per FMI call, one library build against another, in one run.

The same FMUs are repacked with each given ``libpythonfmu-export.so`` (the released one from
the installed pythonfmu; ``built``, the patched library our FMUs carry where this machine built it,
fmus/export_library.py; and any builds given with ``--lib NAME=PATH``), then:

1. per call into a slave whose Python side does nothing (``get_real`` returns a list,
   ``set_real`` and ``do_step`` return at once): the C++ layer alone, for 1 and 8 values, with
   preallocated ctypes arguments through a PyDLL handle (as FmuComponent calls);
2. the shipped trial with the seven FMUs repacked with each library, with the Python master and
   with the native kernel: loop time per macro step.

Every variant is loaded in this one process (each FMU's library is its own file, loaded
apart); rounds alternate the variants.

    python bench/pythonfmu_calls.py [--lib NAME=PATH ...] [--rounds N] [--calls N]
"""
from __future__ import annotations

import argparse
import ctypes
import gc
import os
import statistics
import sys
import tempfile
import time
import zipfile
from ctypes import c_double, c_int, c_size_t, c_uint, c_void_p
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

SCENARIO = ROOT / "scenarios" / "position-fb-lisa-off.yaml"

IDLE_SLAVE = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class IdleSlave(Fmi2Slave):
    """Eight Real inputs and outputs, and a Python side that does nothing: the C++ layer's cost."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for i in range(8):
            setattr(self, f"u{i}", 0.0)
            setattr(self, f"y{i}", 0.0)
            self.register_variable(Real(f"u{i}", causality=Fmi2Causality.input, start=0.0))
        for i in range(8):
            self.register_variable(Real(f"y{i}", causality=Fmi2Causality.output))
        self._zeros = {n: [0.0] * n for n in range(1, 9)}

    def get_real(self, vrs):
        return self._zeros[len(vrs)][:]

    def set_real(self, vrs, values):
        pass

    def do_step(self, current_time, step_size):
        return True
'''


def repack(fmu: Path, lib: Path, dest: Path) -> Path:
    """``fmu`` with its Linux binary replaced by ``lib``."""
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as out:
        for info in src.infolist():
            data = src.read(info)
            if info.filename.startswith("binaries/linux64/") and info.filename.endswith(".so"):
                data = lib.read_bytes()
            out.writestr(info, data)
    return dest


def idle_calls(fmus: dict[str, Path], rounds: int, calls: int) -> dict[str, dict[str, list[float]]]:
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    handles = {}
    for name, path in fmus.items():
        md = read_model_description(str(path))
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        lib = ctypes.PyDLL(fmu.dll._name)
        for f in ("fmi2DoStep", "fmi2GetReal", "fmi2SetReal"):
            getattr(lib, f).restype = c_int
        handles[name] = (fmu, lib, c_void_p(fmu.component))
    vr_in = {n: (c_uint * n)(*range(n)) for n in (1, 8)}
    vr_out = {n: (c_uint * n)(*range(8, 8 + n)) for n in (1, 8)}
    vals = {n: (c_double * n)() for n in (1, 8)}
    sizes = {n: c_size_t(n) for n in (1, 8)}
    t_arg, h_arg = c_double(0.0), c_double(1e-3)
    out: dict[str, dict[str, list[float]]] = {n: {} for n in fmus}

    def timed(fn, *args) -> float:   # thread CPU time: other processes' load falls out
        t0 = time.thread_time()
        for _ in range(calls):
            fn(*args)
        return (time.thread_time() - t0) / calls

    empty = statistics.median(timed(lambda: None) for _ in range(3))
    gc.disable()
    for r in range(rounds):
        names = list(fmus)[r % len(fmus):] + list(fmus)[:r % len(fmus)]
        for name in names:
            _, lib, c = handles[name]
            res = out[name]
            for n in (1, 8):
                res.setdefault(f"set {n}", []).append(timed(lib.fmi2SetReal, c, vr_in[n], sizes[n], vals[n]) - empty)
                res.setdefault(f"get {n}", []).append(timed(lib.fmi2GetReal, c, vr_out[n], sizes[n], vals[n]) - empty)
            res.setdefault("doStep", []).append(timed(lib.fmi2DoStep, c, t_arg, h_arg, 1) - empty)
    gc.enable()
    for fmu, _, _ in handles.values():
        fmu.terminate()
        fmu.freeInstance()
    return out


def trials(variant_fmus: dict[str, dict[str, Path]], rounds: int) -> dict[str, dict[str, list[float]]]:
    from kernel_speed import timed_trial

    from orchestrator.apps.paper import load_scenario

    out: dict[str, dict[str, list[float]]] = {v: {"python": [], "native": []} for v in variant_fmus}
    traces: dict[str, set] = {v: set() for v in variant_fmus}
    for r in range(rounds):
        variants = list(variant_fmus)[r % len(variant_fmus):] + list(variant_fmus)[:r % len(variant_fmus)]
        for v in variants:
            for kernel in ("python", "native"):
                scenario = load_scenario(SCENARIO)
                for name, spec in scenario.structure.components.items():
                    spec.ref = str(variant_fmus[v][spec.ref])
                result, ex = timed_trial(SCENARIO, kernel, scenario)
                out[v][kernel].append(ex.loop_cpu / result.steps)
                traces[v].add(hash(bytes(ex.recorder.values)))
    assert len({t for ts in traces.values() for t in ts}) == 1, "the libraries gave different traces"
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lib", action="append", default=[], metavar="NAME=PATH")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--calls", type=int, default=20000)
    parser.add_argument("--no-trials", action="store_true")
    args = parser.parse_args()
    from fmus.build import ensure_fmus
    from fmus.export_library import export_library, released_library
    from pythonfmu import FmuBuilder

    libs = {"released": released_library().path}
    if export_library().built:
        libs["built"] = export_library().path
    for item in args.lib:
        name, _, path = item.partition("=")
        libs[name] = Path(path)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "idle_slave.py").write_text(IDLE_SLAVE)
        idle = Path(FmuBuilder.build_FMU(tmp / "idle_slave.py", dest=tmp))
        idle_fmus = {name: repack(idle, lib, tmp / f"idle-{name}.fmu") for name, lib in libs.items()}
        shipped = ensure_fmus()
        variant_fmus = {name: {fmu: repack(path, lib, (tmp / name).joinpath(f"{fmu}.fmu"))
                               for fmu, path in shipped.items() if (tmp / name).mkdir(exist_ok=True) or True}
                        for name, lib in libs.items()}
        print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
        calls = idle_calls(idle_fmus, args.rounds, args.calls)
        trial = None if args.no_trials else trials(variant_fmus, args.rounds)
        print(f"load average after:  {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    base = "released"
    print(f"1. per call into an idle pythonfmu slave, us (median of {args.rounds} rounds of {args.calls} calls; "
          f"an empty Python call subtracted; thread CPU time)")
    keys = list(calls[base])
    print(f"   {'library':12s} " + " ".join(f"{k:>8s}" for k in keys) + f" {'set+step+get(8)':>16s}")
    for name, res in calls.items():
        med = {k: statistics.median(v) for k, v in res.items()}
        triple = med["set 8"] + med["doStep"] + med["get 8"]
        print(f"   {name:12s} " + " ".join(f"{1e6 * med[k]:8.3f}" for k in keys) + f" {1e6 * triple:16.3f}")
    if trial:
        print(f"2. shipped trial, thread CPU us per macro step of the loop: median [range] of {args.rounds} rounds; "
              f"ratio to '{base}' within a round: median (range), then each round's")
        for name, res in trial.items():
            for kernel in ("python", "native"):
                xs = res[kernel]
                ratios = [x / b for x, b in zip(xs, trial[base][kernel])]
                print(f"   {name:12s} {kernel:6s} {1e6 * statistics.median(xs):6.2f} [{1e6 * min(xs):.2f}-"
                      f"{1e6 * max(xs):.2f}]  ratio {statistics.median(ratios):.3f} ({min(ratios):.3f}-"
                      f"{max(ratios):.3f}): {' '.join(f'{r:.3f}' for r in ratios)}")
        print("   (the trace is the same with every library)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
