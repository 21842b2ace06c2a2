"""A Component backed by an FMI 3.0 co-simulation FMU, through fmpy (beside ``fmu_component``'s FMI 2 one).

fmpy reads the model description, loads the library and instantiates; the per-step calls
(``fmi3Set<Type>``, ``fmi3DoStep``, ``fmi3Get<Type>``) then go to the FMI functions with
preallocated ctypes arguments, as for FMI 2. Ports of the types teleop exchanges map onto
FMI 2's vocabulary, so an FMI 3 FMU connects to FMI 2 ones:

    Float64 -> Real     Int32 -> Integer     Boolean -> Boolean     String -> String

Other FMI 3 types (Float32, Int8 .. UInt64, Enumeration on Int64, Binary, Clock) and arrays keep
their own type name: ``check_structure`` refuses to connect, set or record them with a message.

``terminateSimulation`` from fmi3DoStep is the FMU ending the simulation after a completed step
(``ComponentTerminated(completed=True)`` at t + h, raised after that step's outputs are read);
fmi3Warning is counted like FMI 2's, Discard, Error and Fatal fail as there.
"""
from __future__ import annotations

import ctypes
from ctypes import byref, c_bool, c_char_p, c_double, c_int, c_int32, c_size_t, c_void_p
from pathlib import Path
from typing import Any, Callable, Sequence

from ..core.component import ComponentTerminated
from .fmu_component import FMI3_TYPES, FmuComponent, _unpacked, typed_exchange

_FMI3_OF = {ours: fmi3 for fmi3, ours in FMI3_TYPES.items()}
_CTYPE3 = {"Real": c_double, "Integer": c_int32, "Boolean": c_bool, "String": c_char_p}


def open_fmu(name: str, path: Path) -> FmuComponent:
    """The component for an FMU file: FMI 3.0 or 2.0, as its model description says."""
    component = FmuComponent(name, path)
    if str(component.md.fmiVersion).startswith("3"):
        return Fmu3Component(name, path)
    return component


class Fmu3Component(FmuComponent):
    """One instance of an FMI 3.0 co-simulation FMU."""

    _KIND_OF = FMI3_TYPES
    _CALL_TYPE = {t: t for t in FMI3_TYPES}

    def __init__(self, name: str, path: Path) -> None:
        super().__init__(name, path)
        self._api = "fmi3"

    # --- life cycle ----------------------------------------------------------------------------
    def setup(self, start_time: float, step_size: float) -> None:
        from fmpy.fmi3 import FMU3Slave

        unzipped = _unpacked(self.path, self.sha256)
        self._fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=unzipped,
                              modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=self.name)
        self._start_time = start_time

        def log(env: Any, status: int, category: bytes, message: bytes) -> None:
            self._log(env, self.name.encode(), status, category, message)

        self._guarded("fmi3InstantiateCoSimulation",
                      lambda: self._fmu.instantiate(loggingOn=True, logMessage=log))
        self._step.value = step_size
        self._time.value = start_time
        self._lib = ctypes.PyDLL(self._fmu.dll._name) if self.made_by_pythonfmu else self._fmu.dll
        self._c = c_void_p(self._fmu.component)
        self._lib.fmi3DoStep.restype = c_int

    def enter_initialization(self) -> None:
        self._guarded("fmi3EnterInitializationMode",
                      lambda: self._fmu.enterInitializationMode(startTime=self._start_time))

    def exit_initialization(self) -> None:
        self._guarded("fmi3ExitInitializationMode", self._fmu.exitInitializationMode)

    def terminate(self) -> None:
        self._guarded("fmi3Terminate", self._fmu.terminate)

    # --- values --------------------------------------------------------------------------------
    def reader(self, names: Sequence[str]) -> Callable[[], list[Any]]:
        self._vrs_by_type(names)
        return lambda: self.get_values(names)

    # --- the per-step exchange -------------------------------------------------------------------
    def bind(self, inputs: Sequence[str], outputs: Sequence[str]) -> None:
        """Preallocated arguments; one closure: fmi3Set<Type> per input type, fmi3DoStep, fmi3Get<Type> per
        output type, then ``terminateSimulation``."""
        c, check, name = self._c, self._check, self.name
        sets = [self._args(kind, names, False) for kind, names in self._kinds_of(inputs).items()]
        gets = [self._args(kind, names, True) for kind, names in self._kinds_of(outputs).items()]
        self._typed_in, self._typed_out = {}, {}
        self.inputs, self.outputs = (), ()
        copies = []
        for (kind, _, _, values, _), target in [(a[:5], self._typed_in) for a in sets] + \
                                               [(a[:5], self._typed_out) for a in gets]:
            if kind == "String":
                view = values
                if target is self._typed_out:
                    view = (c_char_p * len(values))()
                    copies.append((values, view, range(len(values))))
            else:
                view = memoryview(values).cast("B").cast({"Real": "d", "Integer": "i", "Boolean": "?"}[kind])
            target[kind] = view
        self.inputs, self.outputs = self._typed_in.pop("Real", ()), self._typed_out.pop("Real", ())
        self.fmi3_in_args, self.fmi3_out_args = sets, gets
        do_step, t_arg, h_arg = self._lib.fmi3DoStep, self._time, self._step
        no_set_state = c_bool(True)
        event, terminate, early, last = c_bool(), c_bool(), c_bool(), c_double()
        flags = (byref(event), byref(terminate), byref(early), byref(last))
        set_calls = [(fn, (vrs, size, values, size), call) for _, fn, vrs, values, size, call in sets]
        get_calls = [(fn, (vrs, size, values, size), call) for _, fn, vrs, values, size, call in gets]

        push, pull = typed_exchange(c, set_calls, (), check), typed_exchange(c, get_calls, copies, check)

        def advance(time: float, step_size: float) -> None:
            push()
            t_arg.value = time
            if step_size != h_arg.value:
                h_arg.value = step_size
            status = do_step(c, t_arg, h_arg, no_set_state, *flags)
            if status:
                check(status, "fmi3DoStep")
            pull()
            if terminate.value:
                raise ComponentTerminated(name, time + step_size, "fmi3DoStep set terminateSimulation",
                                          completed=True)

        def step(time: float, step_size: float) -> None:
            t_arg.value, h_arg.value = time, step_size
            status = do_step(c, t_arg, h_arg, no_set_state, *flags)
            if status:
                check(status, "fmi3DoStep")
            if terminate.value:
                raise ComponentTerminated(name, time + step_size, "fmi3DoStep set terminateSimulation",
                                          completed=True)

        self.push_inputs, self.do_step, self.pull_outputs, self.advance = push, step, pull, advance

    def _args(self, kind: str, names: list[str], output: bool) -> tuple[Any, ...]:
        """(kind, fmi3Set/Get<Type>, value references, values, count, call name)."""
        call = f"fmi3{'Get' if output else 'Set'}{_FMI3_OF[kind]}"
        fn, vrs, values = self._call_arrays(call, _CTYPE3[kind], names, output)
        return kind, fn, vrs, values, c_size_t(len(names)), call
