"""The one interface the master steps, whatever is behind it (an FMU, a hardware adapter): a life cycle
and typed get/set, as libcosim's slave interface and FMI's co-simulation are.

Life cycle, in this order (the master never calls out of it; each method below names the stages it may
be called in):

1. *created*: the constructor has checked what it can without starting anything (an FMU's archive and
   model description, an adapter's options); ``ports``, ``name`` and the identity methods are valid.
2. ``setup(start_time, step_size)``: instantiate, connect; nothing moves yet. -> *set up*
3. ``set_parameters(values)``; ``set_values`` for constant inputs.
4. ``enter_initialization()``. -> *initialising*
5. Initial exchange: ``get_values`` / ``set_values`` any number of times.
6. ``exit_initialization()``. -> *initialised*
7. ``bind(inputs, outputs)``: the ports the master exchanges every step, in order. -> *bound*. After it,
   ``inputs`` and ``outputs`` are the exchange buffers of the Real ones (indexable sequences of floats
   in that order); the ports of another type are in ``buffer(kind, output)``
   (``core.values.BUFFER_KIND``: Integer and Enumeration share one), in the order ``bind`` listed them.
8. Each step (*bound*): the master writes ``inputs[i]``, calls ``advance(t, dt)`` (``push_inputs()``,
   ``do_step(t, dt)``, ``pull_outputs()`` in one call) and reads ``outputs[j]``. Observers may call
   ``get_values`` or a ``reader`` between steps.
9. ``terminate()`` at the end of a run that went well; ``close()`` always, in any stage. -> *closed*

Errors: a call that fails raises ``ComponentError`` (the component, the call, the simulation time
when there is one, what failed); ``ComponentTerminated`` from ``advance``/``do_step`` is the component
ending the simulation itself, a normal end of the run (only a component with ``may_terminate`` raises
it). After any other exception the component is *broken*: the master calls only ``close()``, which
must not raise and must leave a device safe.

The engine may use more than this contract where a component offers it (a compiled kernel's fast
path: ``engine.fast_path``), never less; a component that offers nothing more runs all the same.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Callable, Literal, MutableSequence, Sequence

from .errors import TeleopError

Causality = Literal["parameter", "calculatedParameter", "input", "output", "local"]
ValueType = Literal["Real", "Integer", "Boolean", "String", "Enumeration"]


class ComponentError(TeleopError):
    """A component failed during a call; names the component, the call and the simulation time."""

    def __init__(self, component: str, call: str, time: float | None, detail: str) -> None:
        self.component, self.call, self.time, self.detail = component, call, time, detail
        when = "" if time is None else f" at t = {time:.3f} s"
        super().__init__(f"component '{component}': {call} failed{when}: {detail}")


class ComponentTerminated(TeleopError):
    """A component ended the simulation itself (FMI 2: fmi2Discard with fmi2Terminated true; FMI 3:
    terminateSimulation): a normal end of the run, not a failure.

    ``time`` is the last time the component's state is valid at (FMI 2: fmi2LastSuccessfulTime, the
    start of the refused step); ``completed`` says whether the step that asked it was taken (FMI 3).
    """

    def __init__(self, component: str, time: float, detail: str = "", completed: bool = False) -> None:
        self.component, self.time, self.detail, self.completed = component, time, detail, completed
        super().__init__(f"component '{component}' ended the simulation at t = {time:.6g} s"
                         + (f": {detail}" if detail else ""))


@dataclass(frozen=True)
class PortSpec:
    """A declared port of a component: same names and units for an FMU and the adapter replacing it."""

    name: str
    causality: Causality
    type: ValueType
    unit: str | None = None
    description: str = ""
    start: Any = None
    optional: bool = False
    """An input the component can do without: a device senses it itself when nothing drives it."""
    min: float | None = None
    max: float | None = None
    """FMI's inclusive bounds of a Real or Integer variable (None: unbounded)."""
    declared_type: str | None = None
    """An Enumeration's type name (two Enumerations connect only when it is the same)."""
    items: tuple[tuple[str, int], ...] = ()
    """An Enumeration's items: (name, value), in declared order."""
    max_size: int | None = None
    """An FMI 3 Binary's declared maxSize in bytes (None: none declared)."""


@dataclass(frozen=True)
class DefaultExperiment:
    """What a component proposes for a run it takes part in (an FMU's DefaultExperiment): None where it
    proposes nothing. The engine takes the smallest step and stop time proposed when the scenario sets
    none (``engine.assemble.complete_structure``)."""

    source: str
    """Who proposes it, for the notes of a resolved scenario (an FMU's file name)."""
    start_time: float | None = None
    stop_time: float | None = None
    step_size: float | None = None
    tolerance: float | None = None


class Component(ABC):
    """What the master steps; see the module docstring for the stages named below."""

    name: str
    ports: dict[str, PortSpec]
    """Every port the component declares, by name (valid from *created* on)."""
    realtime: bool = False
    """True for live hardware: the master then paces the loop to the wall clock."""
    may_terminate: bool = False
    """True when the component may end the simulation itself (``ComponentTerminated`` from a step): the
    master then keeps a copy of the outputs at the start of each step, to hand on the last valid state."""
    inputs: MutableSequence[float]
    outputs: Sequence[float]
    """*bound*: the exchange buffers of the Real ports ``bind`` listed."""

    # --- what is behind the ports (any stage, never raises) -----------------------------------------
    @property
    def implementation(self) -> str:
        """What is behind the ports, for the run summary (an FMU file, an adapter and its device)."""
        return type(self).__name__

    def identity(self) -> dict[str, Any]:
        """Facts that pin down the implementation (e.g. an FMU's sha256), for the run summary."""
        return {"implementation": self.implementation}

    def default_experiment(self) -> DefaultExperiment | None:
        """The run the component proposes (an FMU's DefaultExperiment), or None (the default)."""
        return None

    def message_counts(self) -> dict[str, int]:
        """Any stage: status name -> how many messages the component logged with it (default: none)."""
        return {}

    def status_counts(self) -> dict[tuple[str, str], int]:
        """Any stage: (call, status name) -> how often a call returned a status other than OK and the run
        went on (an FMI Warning); default: none."""
        return {}

    # --- life cycle ------------------------------------------------------------------------------------
    @abstractmethod
    def setup(self, start_time: float, step_size: float) -> None:
        """*created* -> *set up*: instantiate and connect for a run from ``start_time`` in steps of
        ``step_size`` (fixed for the run). Raises ComponentError (e.g. a device not answering)."""

    @abstractmethod
    def set_parameters(self, values: dict[str, Any]) -> None:
        """*set up*: give parameters (name -> value, converted to each port's type). Raises ComponentError
        for a name that is not a parameter (or input) of the component, a value of the wrong type, or a
        value the component refuses."""

    @abstractmethod
    def enter_initialization(self) -> None:
        """*set up* -> *initialising*. Raises ComponentError."""

    @abstractmethod
    def exit_initialization(self) -> None:
        """*initialising* -> *initialised*. Raises ComponentError."""

    @abstractmethod
    def get_values(self, names: Sequence[str]) -> list[Any]:
        """*initialising* and later (not *closed*): the current values of ``names``, in order, each of its
        port's type (Real float, Integer and Enumeration int, Boolean bool, String str). Raises
        ComponentError for an unknown name or a failed read."""

    @abstractmethod
    def set_values(self, names: Sequence[str], values: Sequence[Any]) -> None:
        """*set up* (constant inputs), *initialising* (the initial exchange), or between steps: set
        ``names`` to ``values`` (converted to each port's type). Raises ComponentError for an unknown name,
        a value that does not convert, or a value the component refuses."""

    @abstractmethod
    def bind(self, inputs: Sequence[str], outputs: Sequence[str]) -> None:
        """*initialised* -> *bound*: fix the ports exchanged every step, in order, and make ``inputs``,
        ``outputs`` and ``buffer`` their buffers. Raises ComponentError for a port it cannot exchange."""

    def buffer(self, kind: str, output: bool) -> Any:
        """*bound*: the exchange buffer of the bound ports of buffer kind ``kind`` (Real: ``inputs`` /
        ``outputs``), indexed in the order ``bind`` listed them. The default exchanges Real ports only and
        raises ComponentError for another kind; components with non-Real ports (FMUs) override it."""
        if kind == "Real":
            return self.outputs if output else self.inputs
        raise ComponentError(self.name, "bind", None, f"{self.implementation} exchanges Real ports only, not {kind}")

    def reader(self, names: Sequence[str]) -> Callable[[], list[Any]]:
        """*bound*: a function reading ``names`` again and again, as ``get_values`` does (observers, at the
        observation rate); override to make it fast. Raises ComponentError for an unknown name, now or
        when called."""
        return lambda: self.get_values(names)

    @abstractmethod
    def push_inputs(self) -> None:
        """*bound*: send ``inputs`` (and the other kinds' input buffers) to what is behind the ports. Raises
        ComponentError."""

    @abstractmethod
    def do_step(self, time: float, step_size: float) -> None:
        """*bound*: advance from ``time`` by ``step_size`` (the size given to ``setup``). Raises
        ComponentError, or ComponentTerminated when the component ends the simulation itself."""

    @abstractmethod
    def pull_outputs(self) -> None:
        """*bound*: fetch the outputs into ``outputs`` (and the other kinds' output buffers). Raises
        ComponentError."""

    def advance(self, time: float, step_size: float) -> None:
        """*bound*: push_inputs, do_step, pull_outputs: what the master calls every step (one call, at
        1 kHz); raises what they raise."""
        self.push_inputs()
        self.do_step(time, step_size)
        self.pull_outputs()

    @abstractmethod
    def terminate(self) -> None:
        """*initialised* or *bound*, after a run that went well: end the run (FMI's Terminate; a device
        goes to rest). Raises ComponentError."""

    @abstractmethod
    def close(self) -> None:
        """Any stage, once or more, also after an error: release everything and leave a device safe.
        Must not raise."""
