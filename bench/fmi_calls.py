"""What one FMI call into a pythonfmu FMU costs on this machine, called four ways.

Builds an FMU whose slave does nothing (one Real input, one Real output) and
times, per call: fmpy's list-based ``getReal``/``setReal``/``doStep``; the raw
FMI functions with ``argtypes`` (fmpy's own function objects); the raw
functions with preallocated ctypes arguments and no ``argtypes`` (what
``FmuComponent`` does); and the same through a ``ctypes.PyDLL`` handle that
keeps the GIL. Ratios are to fmpy's wrappers, all measured in one run.

The floor it shows bounds every pythonfmu co-simulation: with seven FMUs and
three calls each per macro step, 21 calls a step.

    python bench/fmi_calls.py [--calls N]
"""
from __future__ import annotations

import argparse
import ctypes
import os
import statistics
import tempfile
import time
from ctypes import c_double, c_int, c_size_t, c_uint, c_void_p
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

NULL_SLAVE = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class NullSlave(Fmi2Slave):
    """Does nothing: the cost of the FMI plumbing alone."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input, start=0.0))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        return True
'''


def timed(fn, n: int) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n * 1e6


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=50000)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()

    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from pythonfmu import FmuBuilder

    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "null_slave.py"
        src.write_text(NULL_SLAVE)
        fmu_path = FmuBuilder.build_FMU(src, dest=tmp)
        md = read_model_description(str(fmu_path))
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu_path)),
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName="null")
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()

        c = c_void_p(fmu.component)
        vr, val, n1 = (c_uint * 1)(1), (c_double * 1)(), c_size_t(1)
        vr_in = (c_uint * 1)(0)
        t_arg, h_arg = c_double(0.0), c_double(1e-3)
        cdll = ctypes.CDLL(fmu.dll._name)
        pydll = ctypes.PyDLL(fmu.dll._name)
        for lib in (cdll, pydll):
            for name in ("fmi2DoStep", "fmi2GetReal", "fmi2SetReal"):
                getattr(lib, name).restype = c_int
        raw = fmu._functions  # fmpy's function objects, with argtypes

        ways = {
            "fmpy wrappers (lists)": (lambda: fmu.setReal([0], [0.0]), lambda: fmu.doStep(0.0, 1e-3),
                                      lambda: fmu.getReal([1])),
            "raw FMI, argtypes": (lambda: raw["fmi2SetReal"](fmu.component, vr_in, 1, val),
                                  lambda: raw["fmi2DoStep"](fmu.component, 0.0, 1e-3, 1),
                                  lambda: raw["fmi2GetReal"](fmu.component, vr, 1, val)),
            "raw FMI, prebuilt args (CDLL)": (lambda: cdll.fmi2SetReal(c, vr_in, n1, val),
                                              lambda: cdll.fmi2DoStep(c, t_arg, h_arg, 1),
                                              lambda: cdll.fmi2GetReal(c, vr, n1, val)),
            "raw FMI, prebuilt args (PyDLL)": (lambda: pydll.fmi2SetReal(c, vr_in, n1, val),
                                               lambda: pydll.fmi2DoStep(c, t_arg, h_arg, 1),
                                               lambda: pydll.fmi2GetReal(c, vr, n1, val)),
        }
        empty = statistics.median(timed(lambda: None, args.calls) for _ in range(args.rounds))
        results = {}
        for label, (set_, step, get) in ways.items():
            results[label] = [statistics.median(timed(f, args.calls) for _ in range(args.rounds)) - empty
                              for f in (set_, step, get)]
        fmu.terminate()
        fmu.freeInstance()

    base = sum(results["fmpy wrappers (lists)"])
    print(f"per call, us (an empty Python lambda, {empty:.2f} us, subtracted); {args.calls} calls x "
          f"{args.rounds} rounds")
    print(f"{'':34s} {'setReal':>8s} {'doStep':>8s} {'getReal':>8s} {'3 calls':>8s} {'vs fmpy':>8s}")
    for label, (s, d, g) in results.items():
        print(f"{label:34s} {s:8.2f} {d:8.2f} {g:8.2f} {s + d + g:8.2f} {(s + d + g) / base:8.2f}")
    best = sum(results["raw FMI, prebuilt args (PyDLL)"])
    print(f"floor of a macro step with 7 FMUs x (set, doStep, get): {7 * best:.1f} us "
          f"-> real-time factor at most {1e3 / (7 * best):.1f} at 1 kHz with models that do nothing")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
