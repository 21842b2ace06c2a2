"""The co-simulation algorithm: how one fixed macro step of the system is computed.

The execution (``execution.py``) owns time and the life cycle; this module owns data transfer
and the order of the components' steps, as libcosim's algorithm does. Macro step ``n`` takes
the system from ``t_n = start + n * h`` to ``t_(n+1)``.

* **Gauss-Seidel** (default): components step one after another in the structure's
  ``order``; each first takes its inputs from the latest outputs. A connection from a
  component earlier in the order carries the value at ``t_(n+1)`` (that component has
  already stepped), one from a later component (a loop broken there) the value at ``t_n``.
  ``SystemStructure.delayed_connections`` lists the second kind.
* **Jacobi**: every input takes the outputs at ``t_n``, then all components step. This is what
  libcosim and ecos do (fmpy's SSP runner too, except that it passes nothing on from the
  initialisation: its inputs are 0 in the first step).
* **Decimation** (``every = k``): the component steps only in macro steps ``n`` with
  ``n % k == 0``, by ``k * h`` at once, from ``t_n`` to ``t_(n+k)``. Its inputs are taken at those
  steps only (as the rule above gives them at that step); its outputs, the values at
  ``t_(n+k)``, are visible as soon as it has stepped and hold until its next step. Under
  Gauss-Seidel a component after it in the order sees them in the same macro step ``n``, one
  before it from step ``n + 1`` on; under Jacobi everyone from step ``n + 1`` on.

Every connection is exchanged every step through the components' bound buffers (``bind``): Real
ports through ``inputs``/``outputs``, the other types through ``buffer(kind, output)`` (one per
buffer kind: Integer and Enumeration share one, Boolean, String), copied element by element like
the Real ones.

The macro step is laid out once as a **schedule** (``schedule``): a flat list of ``Keep``,
``Copy`` and ``Advance`` operations, each with its component's ``every``. Both kernels consume
that one list, so they cannot order the calls differently: ``compile`` turns it into one
straight-line Python function (``step_source`` is its text: looping over a plan costs more than
the data transfer itself at 1 kHz), and the native kernel (``engine.kernel``) into its program.

**A component that ends the simulation** (``ComponentTerminated``) does so in the middle of a macro
step, after the components before it have stepped. When a component of the system may do that
(``may_terminate``: any FMU not built by teleop), the macro step first keeps a copy of every output
buffer, and ``restore_outputs`` puts the values at the start of the step back, so that the last row
is the system at one time. Teleop's own loop never pays for it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Sequence

from ..core.component import Component
from ..core.structure import SystemStructure
from ..core.values import BUFFER_KIND
from .calls import CALLS, current
from .fast_path import native_handle_of

MACRO_STEP_FILE = "<teleop macro step>"
"""The file name of the compiled macro step in tracebacks (``owner_of`` reads it)."""
TIMED_STEP_FILE = "<teleop macro step, timed>"

MacroStep = Callable[[int, float], None]
"""``macro_step(n, t_n)``: advance the system by one macro step."""


@dataclass
class Slot:
    """One component's place in the macro step, with everything the hot path needs."""

    name: str
    component: Component
    feeds: list[tuple[int, int, int]]
    """(source slot, index in its outputs, index in this component's inputs), Real ports."""
    typed_feeds: list[tuple[str, int, int, int]]
    """(buffer kind, source slot, index in its buffer of that kind, index in this component's): the other types."""
    every: int
    step: float
    typed_kinds: tuple[set[str], set[str]] = (set(), set())
    """Buffer kinds other than Real bound as inputs, as outputs."""


@dataclass(frozen=True)
class Keep:
    """Keep a copy of ``slot``'s output buffer of ``kind`` at the start of the step (``restore_outputs``)."""

    slot: int
    kind: str
    every: int = 1


@dataclass(frozen=True)
class Copy:
    """``in_slot[index] = out_source[source_index]``: one connection, in the buffers of ``kind``."""

    slot: int
    index: int
    source: int
    source_index: int
    every: int
    kind: str = "Real"


@dataclass(frozen=True)
class Advance:
    """``advance(t, step)`` of ``slot``'s component: its inputs in, one step, its outputs out."""

    slot: int
    every: int


ScheduleOp = Keep | Copy | Advance


class FixedStepAlgorithm:
    """Gauss-Seidel or Jacobi fixed-step data transfer over a structure's components."""

    def __init__(self, structure: SystemStructure, components: dict[str, Component]) -> None:
        self.structure = structure
        self.components = components
        self.jacobi = structure.master == "jacobi"
        self.bound_outputs: dict[str, list[str]] = {}
        self._output_slots: dict[str, dict[str, tuple[str, int]]] = {}   # output_slot's, laid out after bind
        self.extra_outputs: dict[str, set[str]] = {}
        self.slots: list[Slot] = []
        self.schedule: list[ScheduleOp] = []
        """The macro step's operations in order (after ``bind``); see the module docstring."""
        self.step_source = ""
        self._owner: dict[str, dict[int, str]] = {}   # file name -> line -> component
        self.kept: dict[tuple[int, str], tuple[Any, Any]] = {}
        """(slot, buffer kind) -> (output buffer, its copy at the start of the step): the Keep operations'."""

    def want_outputs(self, component: str, names: Sequence[str]) -> None:
        """Ask for outputs to be read every step (the recorder does), before ``bind``."""
        self.extra_outputs.setdefault(component, set()).update(names)

    def output_index(self, component: str, name: str) -> int | None:
        """Where a Real output sits in a component's bound ``outputs`` buffer, if it is read every step."""
        slot = self.output_slot(component, name)
        return slot[1] if slot is not None and slot[0] == "Real" else None

    def output_slot(self, component: str, name: str) -> tuple[str, int] | None:
        """(buffer kind, index in that buffer) of an output read every step; None when it is not."""
        # Laid out once per component: asked for every recorded output, a search of the bound outputs
        # each time made setup quadratic in them (an FMU of 100000 outputs never got to its first step).
        slots = self._output_slots.get(component)
        if slots is None:
            slots = self._output_slots[component] = {}
            counts: dict[str, int] = {}
            for n in self.bound_outputs.get(component, []):
                kind = self._kind(component, n)
                slots.setdefault(n, (kind, counts.get(kind, 0)))
                counts[kind] = counts.get(kind, 0) + 1
        return slots.get(name)

    def _kind(self, component: str, name: str) -> str:
        return BUFFER_KIND.get(self.components[component].ports[name].type, "Real")

    # radon grade D: the layout of the macro step in one place (buffers per component, then each connection filed
    # as a Real feed or a typed one by position); its branches are those two kinds and the wanted extra outputs,
    # and splitting it would scatter the indices that must agree between components.
    def bind(self) -> list[Slot]:
        """Bind every component's exchange buffers and lay out the macro step (after initialisation)."""
        s, comps = self.structure, self.components
        inputs: dict[str, list[str]] = {n: [] for n in comps}
        outputs: dict[str, list[str]] = {n: [] for n in comps}
        connections = sorted(s.connections, key=lambda c: (c.dst, c.src, c.dst_var))
        for conn in connections:
            inputs[conn.dst].append(conn.dst_var)
            if conn.src_var not in outputs[conn.src]:
                outputs[conn.src].append(conn.src_var)
        for name, extra in self.extra_outputs.items():
            ports = comps[name].ports
            outputs[name] += [v for v in sorted(extra) if v in ports and ports[v].type in BUFFER_KIND
                              and v not in outputs[name]]
        self._output_slots = {}
        for name, comp in comps.items():
            comp.bind(inputs[name], outputs[name])
            self.bound_outputs[name] = outputs[name]
        rank = {name: k for k, name in enumerate(s.order)}

        def index(comp: str, names: list[str], var: str) -> int:
            kind = self._kind(comp, var)
            return [n for n in names if self._kind(comp, n) == kind].index(var)

        self.slots = []
        for name in s.order:
            feeds, typed = [], []
            for c in s.connections:
                if c.dst != name:
                    continue
                kind = self._kind(c.dst, c.dst_var)
                where = (rank[c.src], index(c.src, outputs[c.src], c.src_var), index(name, inputs[name], c.dst_var))
                if kind == "Real":
                    feeds.append(where)
                else:
                    typed.append((kind, *where))
            kinds = ({self._kind(name, v) for v in inputs[name]} - {"Real"},
                     {self._kind(name, v) for v in outputs[name]} - {"Real"})
            every = s.components[name].every
            self.slots.append(Slot(name, comps[name], feeds, typed, every, s.step * every, kinds))
        self.schedule = self._schedule()
        self.kept = {(op.slot, op.kind): (out, _copy_of(out)) for op in self.schedule if isinstance(op, Keep)
                     for out in [self._out(self.slots[op.slot], op.kind)]}
        return self.slots

    def _schedule(self) -> list[ScheduleOp]:
        """Keeps first (when a component may end the simulation), then Gauss-Seidel: per slot in order, its
        transfers then its step; or Jacobi: every transfer, then every step."""
        keeps: list[ScheduleOp] = []
        if any(getattr(slot.component, "may_terminate", False) for slot in self.slots):
            keeps = [Keep(k, kind) for k, slot in enumerate(self.slots)
                     for kind in ("Real", *sorted(slot.typed_kinds[1])) if len(self._out(slot, kind))]

        def transfers(k: int, slot: Slot) -> list[ScheduleOp]:
            return [*(Copy(k, i, src_k, j, slot.every) for src_k, j, i in slot.feeds),
                    *(Copy(k, i, src_k, j, slot.every, kind) for kind, src_k, j, i in slot.typed_feeds)]

        if self.jacobi:
            return [*keeps, *(op for k, slot in enumerate(self.slots) for op in transfers(k, slot)),
                    *(Advance(k, slot.every) for k, slot in enumerate(self.slots))]
        return [*keeps, *(op for k, slot in enumerate(self.slots) for op in (*transfers(k, slot),
                                                                           Advance(k, slot.every)))]

    @staticmethod
    def _out(slot: Slot, kind: str) -> Any:
        return slot.component.outputs if kind == "Real" else slot.component.buffer(kind, True)

    def restore_outputs(self) -> None:
        """Put back every output buffer as it was at the start of the macro step under way (only when a
        component may end the simulation; see the module docstring)."""
        for out, kept in self.kept.values():
            out[:] = kept[:]

    def last_in_step(self, component: str, tick: int) -> bool:
        """Whether ``component`` is the last to step in macro step ``tick`` (all others have stepped then)."""
        due = [slot.name for slot in self.slots if tick % slot.every == 0]
        return bool(due) and due[-1] == component

    def compile(self) -> MacroStep:
        """The schedule as one generated function (see the module docstring); sets ``step_source``."""
        code = self._code(_Code.op)
        function, self.step_source, self._owner[MACRO_STEP_FILE] = code.build(MACRO_STEP_FILE)
        return function

    def compile_timed(self, clock: Callable[[], int], sink: Callable[[str, str], Callable[[int], None]]) -> MacroStep:
        """The same macro step with ``clock()`` read after every call, each call's time (from the read
        before) given to ``sink(component, label)``: per-component timing of sampled steps. A component
        with a ``native_handle`` is timed as the native kernel times it, set / do_step / get apart."""
        code = self._code(lambda code, slots, op, indent: code.timed_op(slots, op, indent, sink))
        code.env["clock"] = clock
        code.lines.insert(1, "    mark = clock()")
        code.owner = {line + 1: comp for line, comp in code.owner.items()}
        function, _, self._owner[TIMED_STEP_FILE] = code.build(TIMED_STEP_FILE)
        return function

    def _code(self, emit_op: Callable[..., None]) -> "_Code":
        code = _Code()
        for k, slot in enumerate(self.slots):
            code.env[f"in{k}"], code.env[f"out{k}"] = slot.component.inputs, slot.component.outputs
            code.env[f"advance{k}"], code.env[f"comp{k}"] = slot.component.advance, slot.component
            for kind in slot.typed_kinds[0]:
                code.env[f"in{k}_{kind}"] = slot.component.buffer(kind, False)
            for kind in slot.typed_kinds[1]:
                code.env[f"out{k}_{kind}"] = slot.component.buffer(kind, True)
        for op in self.schedule:
            if isinstance(op, Keep):
                self._keep(code, op)
        record = current()
        if record is not None and self.slots:      # whose call is under way, for a crash report (``engine.calls``)
            code.env["notes"] = record.view
            code.emit(f"notes[1] = {float(CALLS.index('advance'))}; notes[3] = t; notes[4] = 1.0", self.slots[0].name, 1)
            emit_op = _noting(emit_op, {k: record.index(slot.name) for k, slot in enumerate(self.slots)})
        if self.jacobi and self.slots:
            code.emit("# Jacobi: every input from the outputs at the start of the step, then all step",
                      self.slots[0].name, 1)
        # Consecutive operations of one component form one block, under one decimation test (under
        # Jacobi, its transfers and its step are two blocks; the keeps stand alone, every step).
        def key(op: ScheduleOp) -> tuple[int, str]:
            return op.slot, "keep" if isinstance(op, Keep) else "step" if self.jacobi and isinstance(op, Advance) else ""

        blocks: list[list[ScheduleOp]] = []
        for op in self.schedule:
            if blocks and key(blocks[-1][0]) == key(op):
                blocks[-1].append(op)
            else:
                blocks.append([op])
        for block in blocks:
            slot = self.slots[block[0].slot]
            if isinstance(block[0], Keep):    # emitted above, before everything else
                continue
            if not self.jacobi:
                code.emit(f"# {slot.name}" + (f", every {slot.every} ticks" if slot.every > 1 else ""), slot.name, 1)
            code.when_due(slot, lambda indent, block=block: [emit_op(code, self.slots, op, indent) for op in block])
        if record is not None and self.slots:
            code.emit("notes[4] = 0.0", self.slots[-1].name, 1)
        return code

    def _keep(self, code: "_Code", op: Keep) -> None:
        """A copy of an output buffer at the start of the macro step (``restore_outputs``)."""
        k, slot = op.slot, self.slots[op.slot]
        suffix = "" if op.kind == "Real" else f"_{op.kind}"
        out, kept = self.kept[(op.slot, op.kind)]
        code.env[f"kept{k}{suffix}"] = kept
        code.emit(f"kept{k}{suffix}[:] = out{k}{suffix}[:]", slot.name, 1)
        code.env.setdefault(f"out{k}{suffix}", out)

    def owner_of(self, error: BaseException) -> str | None:
        """The component whose line of the compiled macro step raised ``error`` (None: not raised there)."""
        tb = error.__traceback__
        name = None
        while tb is not None:
            owners = self._owner.get(tb.tb_frame.f_code.co_filename)
            if owners is not None:
                name = owners.get(tb.tb_lineno, name)
            tb = tb.tb_next
        return name


class _Code:
    """The text of the generated macro step, with the component each line serves."""

    def __init__(self) -> None:
        self.env: dict[str, Any] = {}
        self.lines = ["def macro_step(tick, t):"]
        self.owner: dict[int, str] = {}

    def emit(self, text: str, component: str, indent: int) -> None:
        self.lines.append("    " * indent + text)
        self.owner[len(self.lines)] = component

    def when_due(self, slot: Slot, body: Callable[[int], Any]) -> None:
        """``body(indent)``, guarded by the decimation test for a component that does not step every tick
        (no test when the body wrote nothing: a decimated component without inputs has no transfers)."""
        if slot.every == 1:
            body(1)
            return
        self.emit(f"if tick % {slot.every} == 0:", slot.name, 1)
        before = len(self.lines)
        body(2)
        if len(self.lines) == before:
            self.lines.pop()
            del self.owner[before]

    def op(self, slots: list[Slot], op: ScheduleOp, indent: int) -> None:
        k, slot = op.slot, slots[op.slot]
        if isinstance(op, Copy):
            suffix = "" if op.kind == "Real" else f"_{op.kind}"
            self.emit(f"in{k}{suffix}[{op.index}] = out{op.source}{suffix}[{op.source_index}]", slot.name, indent)
        else:
            self.emit(f"advance{k}(t, {slot.step!r})", slot.name, indent)

    def timed_op(self, slots: list[Slot], op: ScheduleOp, indent: int,
                 sink: Callable[[str, str], Callable[[int], None]]) -> None:
        k, slot = op.slot, slots[op.slot]

        def lap(label: str) -> None:
            name = f"lap{len(self.env)}"
            self.env[name] = sink(slot.name, label)
            self.emit(f"now = clock(); {name}(now - mark); mark = now", slot.name, indent)

        if not isinstance(op, Advance):
            self.op(slots, op, indent)
            return
        handle = native_handle_of(slot.component)
        if handle is None:
            self.op(slots, op, indent)
            lap("advance")
            return
        c = slot.component
        self.env[f"push{k}"], self.env[f"step{k}"], self.env[f"pull{k}"] = c.push_inputs, c.do_step, c.pull_outputs
        for call, label, present in ((f"push{k}()", "set", len(handle.vr_in) or handle.typed_in),
                                     (f"step{k}(t, {slot.step!r})", "do_step", True),
                                     (f"pull{k}()", "get", len(handle.vr_out) or handle.typed_out)):
            if present:
                self.emit(call, slot.name, indent)
                lap(label)

    def build(self, filename: str) -> tuple[MacroStep, str, dict[int, str]]:
        lines = self.lines if len(self.lines) > 1 else [*self.lines, "    pass"]
        # Wrapped in a factory so that every buffer and call is a closure variable, which
        # Python reads as fast as a local (a module global costs a dict lookup each time).
        names = sorted(self.env)
        factory = (f"def _factory({', '.join(names)}):\n" + "".join(f"    {line}\n" for line in lines)
                   + "    return macro_step\n")
        namespace: dict[str, Any] = {}
        exec(compile(factory, filename, "exec"), namespace)
        owner = {line + 1: comp for line, comp in self.owner.items()}   # the factory's def is line 1
        return namespace["_factory"](**self.env), "\n".join(lines) + "\n", owner


def _noting(emit_op: Callable[..., None], index: dict[int, int]) -> Callable[..., None]:
    """``emit_op`` with the call record's component index written before each component's step: one store
    per component and step (the step's time and call are written once, at its start)."""
    def emit(code: "_Code", slots: list[Slot], op: ScheduleOp, indent: int) -> None:
        if isinstance(op, Advance) and index[op.slot] >= 0:
            code.emit(f"notes[0] = {float(index[op.slot])}", slots[op.slot].name, indent)
        emit_op(code, slots, op, indent)
    return emit


def _copy_of(buffer: Any) -> Any:
    """A buffer of the same kind and length as ``buffer``, with memory of its own."""
    if isinstance(buffer, memoryview):
        return memoryview(bytearray(buffer.nbytes)).cast("B").cast(buffer.format)
    if hasattr(buffer, "_type_"):           # a ctypes array (String values)
        return type(buffer)()
    import copy

    return copy.copy(buffer)               # array('d') and other sequences
