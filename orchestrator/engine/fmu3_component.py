"""A Component backed by an FMI 3.0 co-simulation FMU, through fmpy (beside ``fmu_component``'s FMI 2 one).

fmpy reads the model description, loads the library and instantiates; the per-step calls
(``fmi3Set<Type>``, ``fmi3DoStep``, ``fmi3Get<Type>``) then go to the FMI functions with
preallocated ctypes arguments, as for FMI 2. Ports of the types FMI 2 has map onto FMI 2's
vocabulary, so an FMI 3 FMU connects to FMI 2 ones:

    Float64 -> Real     Int32 -> Integer     Boolean -> Boolean     String -> String
    Enumeration -> Enumeration (its items by name; an Int64 on the C API, kept in the Integer buffer)

Float32, Int8, UInt8, Int16, UInt16, UInt32, Int64 and UInt64 keep their names: each is connected to
its own type only, set with its range checked (``core.values``) and recorded. A Binary is ``bytes``:
its exchange buffer is a list of them, handed to fmi3SetBinary as pointers and sizes (the bytes held
until the next set) and copied out of fmi3GetBinary's pointers at once (valid only until the next call
into the FMU). Clock and arrays (the shape in the type name, ``Float64[3]``) are refused by
``check_structure`` where a scenario connects, sets or records them; left alone they keep their start
values.

``terminateSimulation`` from fmi3DoStep is the FMU ending the simulation after a completed step
(``ComponentTerminated(completed=True)`` at t + h, raised after that step's outputs are read);
fmi3Warning is counted like FMI 2's, Discard, Error and Fatal fail as there.
"""
from __future__ import annotations

import ctypes
from ctypes import (byref, c_bool, c_char_p, c_double, c_float, c_int, c_int8, c_int16, c_int32, c_int64, c_size_t,
                    c_uint, c_uint8, c_uint16, c_uint32, c_uint64, c_void_p, cast, string_at)
from pathlib import Path
from typing import Any, Callable, Sequence

from fmpy.fmi3 import fmi3Binary

from ..core.component import ComponentTerminated
from ..core.values import typed
from .fmu_component import FMI3_TYPES, FMI_WARNING, FmuComponent, _unpacked, typed_exchange

_CTYPE3: dict[str, tuple[Any, str]] = {
    "Float64": (c_double, "d"), "Float32": (c_float, "f"), "Int8": (c_int8, "b"), "UInt8": (c_uint8, "B"),
    "Int16": (c_int16, "h"), "UInt16": (c_uint16, "H"), "Int32": (c_int32, "i"), "UInt32": (c_uint32, "I"),
    "Int64": (c_int64, "q"), "UInt64": (c_uint64, "Q"), "Boolean": (c_bool, "?"), "String": (c_char_p, ""),
    "Enumeration": (c_int64, "q")}
"""Each FMI 3 type teleop exchanges: its C type and the memoryview format of a buffer of it."""
_KIND3 = {**FMI3_TYPES, "Enumeration": "Integer", **{t: t for t in _CTYPE3 if t not in FMI3_TYPES and t != "Enumeration"},
          "Binary": "Binary"}
"""FMI 3 type -> the exchange buffer kind its ports live in (``core.values.BUFFER_KIND`` of the port's type)."""
_CALL3 = {**{t: t for t in _CTYPE3}, "Enumeration": "Int64", "Binary": "Binary"}
"""FMI 3 type -> the type in the name of the call that gets and sets it (fmi3GetInt64 for an Enumeration)."""


def open_fmu(name: str, path: Path) -> FmuComponent:
    """The component for an FMU file: FMI 3.0 or 2.0, as its model description says."""
    component = FmuComponent(name, path)
    if str(component.md.fmiVersion).startswith("3"):
        return Fmu3Component(name, path)
    return component


class Fmu3Component(FmuComponent):
    """One instance of an FMI 3.0 co-simulation FMU."""

    _KIND_OF = _KIND3
    _CALL_TYPE = _CALL3

    def __init__(self, name: str, path: Path) -> None:
        super().__init__(name, path)
        self._api = "fmi3"

    # --- life cycle ----------------------------------------------------------------------------
    def setup(self, start_time: float, step_size: float) -> None:
        from fmpy.fmi3 import FMU3Slave

        unzipped = _unpacked(self.path, self.sha256)
        self._fmu = self._guarded("load library", lambda: FMU3Slave(
            guid=self.md.guid, unzipDirectory=unzipped, modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=self.name))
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
        sets, gets, staged_in, staged_out, copies = [], [], [], [], []
        self._typed_in, self._typed_out = {}, {}
        binary: dict[bool, list[tuple[Any, tuple[Any, ...], str]]] = {False: [], True: []}
        for kinds, calls, staged, target, output in ((self._kinds_of(inputs), sets, staged_in, self._typed_in, False),
                                                     (self._kinds_of(outputs), gets, staged_out, self._typed_out, True)):
            for kind, names in kinds.items():
                if kind == "Binary":
                    target[kind] = self._binary_of(names, output, binary[output])
                else:
                    target[kind] = self._buffer_of(kind, names, output, calls, staged, copies)
        self.inputs, self.outputs = self._typed_in.pop("Real", ()), self._typed_out.pop("Real", ())
        self.fmi3_in_args, self.fmi3_out_args = sets, gets
        do_step, t_arg, h_arg = self._lib.fmi3DoStep, self._time, self._step
        no_set_state = c_bool(True)
        event, terminate, early, last = c_bool(), c_bool(), c_bool(), c_double()
        flags = (byref(event), byref(terminate), byref(early), byref(last))
        set_calls = [*((fn, (vrs, size, values, size), call) for _, fn, vrs, values, size, call in sets), *binary[False]]
        get_calls = [*((fn, (vrs, size, values, size), call) for _, fn, vrs, values, size, call in gets), *binary[True]]

        push, pull = typed_exchange(c, set_calls, (), check), typed_exchange(c, get_calls, copies, check)
        if staged_in or staged_out:      # one buffer over two calls (Int32 and Enumeration ports): copied
            push, pull = _staged(push, pull, staged_in, staged_out)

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

    def _buffer_of(self, kind: str, names: list[str], output: bool, calls: list[tuple[Any, ...]],
                   staged: list[tuple[Any, Any, list[int]]], copies: list[tuple[Any, Any, range]]) -> Any:
        """The buffer of ``kind`` for ``names``; their calls appended to ``calls``. Names of one FMI type: the
        call's own values are the buffer; of two (Int32 and Enumeration): an int64 buffer copied to and from
        each call's values (``staged``)."""
        by_type: dict[str, list[int]] = {}
        for i, n in enumerate(names):
            by_type.setdefault(self.variables[n].type, []).append(i)
        if len(by_type) == 1:
            fmi3 = next(iter(by_type))
            call = self._args(fmi3, names, output)
            calls.append(call)
            values = call[3]
            if kind == "String":
                if not output:
                    return values
                view = (c_char_p * len(values))()
                copies.append((values, view, range(len(values))))
                return view
            return memoryview(values).cast("B").cast(_CTYPE3[fmi3][1])
        buffer = memoryview((c_int64 * len(names))()).cast("B").cast("q")
        for fmi3, positions in by_type.items():
            call = self._args(fmi3, [names[i] for i in positions], output)
            calls.append(call)
            for j, i in enumerate(positions):
                buffer[i] = call[3][j]
            staged.append((call[3], buffer, positions))
        return buffer

    def _binary_of(self, names: list[str], output: bool, calls: list[tuple[Any, tuple[Any, ...], str]]) -> list[bytes]:
        """The exchange buffer of Binary ports ``names`` (a list of bytes; inputs at their start values) and their
        fmi3Set/GetBinary call appended to ``calls``, wrapped so that it stages or copies the values itself."""
        call = f"fmi3{'Get' if output else 'Set'}Binary"
        raw = getattr(self._lib, call)
        raw.restype = c_int
        n = len(names)
        vrs, size, sizes = (c_uint * n)(*(self.variables[v].valueReference for v in names)), c_size_t(n), (c_size_t * n)()
        pointers = (fmi3Binary * n)()       # fmpy's argtypes for these calls want its own pointer type
        if output:
            values = [b""] * n

            def get_binary(c: Any, *args: Any) -> int:
                status = raw(c, *args)
                if status <= FMI_WARNING:    # the pointers hold until the next call into the FMU: copied now
                    for i in range(n):
                        values[i] = string_at(pointers[i], sizes[i]) if pointers[i] else b""
                return status

            calls.append((get_binary, (vrs, size, sizes, pointers, size), call))
            return values
        values = [_start_bytes(self.ports[v].start) for v in names]
        held = list(values)

        def set_binary(c: Any, *args: Any) -> int:
            # The bytes passed are held until the next set replaces them (the buffer's items may change before).
            for i, value in enumerate(values):
                held[i] = value
                pointers[i], sizes[i] = cast(value, fmi3Binary), len(value)
            return raw(c, *args)

        calls.append((set_binary, (vrs, size, sizes, pointers, size), call))
        return values

    def _args(self, fmi3: str, names: list[str], output: bool) -> tuple[Any, ...]:
        """(FMI 3 type, fmi3Set/Get<Type>, value references, values, count, call name)."""
        call = f"fmi3{'Get' if output else 'Set'}{_CALL3[fmi3]}"
        fn, vrs, values = self._call_arrays(call, _CTYPE3[fmi3][0], names, output)
        return fmi3, fn, vrs, values, c_size_t(len(names)), call


def _start_bytes(start: Any) -> bytes:
    """A Binary input's start value (hex text in the model description) as bytes; none, or text that is not
    hex, as no bytes (only connected inputs are bound: each macro step copies into them before the set)."""
    try:
        return typed("Binary", start) if start is not None else b""
    except ValueError:
        return b""


def _staged(push: Callable[[], None], pull: Callable[[], None], staged_in: list[tuple[Any, Any, list[int]]],
            staged_out: list[tuple[Any, Any, list[int]]]) -> tuple[Callable[[], None], Callable[[], None]]:
    """``push`` after copying the shared input buffers into each call's values; ``pull`` and then the reverse."""
    def staged_push() -> None:
        for values, buffer, positions in staged_in:
            for j, i in enumerate(positions):
                values[j] = buffer[i]
        push()

    def staged_pull() -> None:
        pull()
        for values, buffer, positions in staged_out:
            for j, i in enumerate(positions):
                buffer[i] = values[j]

    return staged_push, staged_pull
