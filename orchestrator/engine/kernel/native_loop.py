"""The native kernel's loop: the algorithm's schedule and the observers' plans as a C program.

``build_program`` turns ``FixedStepAlgorithm.schedule`` into the kernel's step ops, in the same
order the compiled Python step makes its calls:

* ``Keep``: KEEP (a whole numeric buffer copied at the start of the step; a String buffer through Python);
* ``Copy``: COPY between double buffers, or a COPY_* op through the sequence protocol when a
  buffer is not one (an adapter's list);
  the connections of another type (int32 Integer/Boolean buffers, String arrays) likewise, item by item;
* ``Advance``: SET / STEP / GET with the component's ``native_handle`` (SET without inputs and GET
  without outputs left out, as the Python path leaves those calls out), its Integer and Boolean ports'
  fmi2Set/Get calls as TCALL ops before and after them, or CALL_ADV of its
  ``advance`` when it offers none (hardware adapters, test doubles, wrapped FMUs);

and a pacer's ``wait(tick)`` first. The observers become observation ops in their order: a
``RecordPlan`` (the recorder's row into a preallocated array), a ``StopPlan`` (reads and rules),
and for any observer without ``native_plan`` a PYOBS op calling the execution's own observe step.

The kernel returns on any FMI status but fmi2OK; the component's ``check`` (the one function
both kernels call) decides: a Warning resumes the kernel after the call, anything else raises
as in the Python loop.
"""
from __future__ import annotations

import time as _time
from array import array
from typing import Any, Callable

from ..algorithm import Advance, Copy, Keep
from ..calls import CALLS, CallRecord, current
from ..fast_path import native_handle_of, native_reads_of
from . import _native
from .plans import RecordPlan, StopPlan, Unsupported
from .profile import summarise

_N = _native
_STEP_LABELS = {} if _N is None else {_N.OP_SET: "set", _N.OP_STEP: "do_step", _N.OP_GET: "get",
                                      _N.OP_CALL_ADV: "advance", _N.OP_CALL_TICK: "python"}
_CALLS = {1: "fmi2SetReal", 2: "fmi2DoStep", 3: "fmi2GetReal"}
_KINDS = {"Real": 0, "Integer": 1, "Boolean": 2}


def _is_flat_buffer(seq: Any) -> bool:
    """A writable C-contiguous buffer of numbers (KEEP copies its bytes)."""
    try:
        view = memoryview(seq)
    except TypeError:
        return False
    return not view.readonly and view.c_contiguous and view.format.lstrip("<=@") in ("d", "i", "l")


def _is_double_buffer(seq: Any) -> bool:
    try:
        view = memoryview(seq)
    except TypeError:
        return False
    return view.itemsize == 8 and view.format in ("d", "<d", "=d") and not view.readonly and view.c_contiguous


class Program:
    """The kernel's op lists, with what the loop needs to explain a return."""

    def __init__(self) -> None:
        self.fmus: list[tuple] = []
        self.step_ops: list[tuple] = []
        self.obs_ops: list[tuple] = []
        self.owners: list[str | None] = []     # op index -> component (or observer) name
        self.checks: dict[int, tuple[Callable[[int, str], None], str]] = {}   # op index -> (check, call)
        self.every: list[int] = []
        self.n_vals = 0
        self.recorder: RecordPlan | None = None
        self.ncols = 0

    def step(self, op: tuple, owner: str | None, check: Any = None, call: str = "") -> None:
        if check is not None:
            self.checks[len(self.step_ops)] = (check, call)
        self.step_ops.append(op)
        self.owners.append(owner)
        self.every.append(op[1])

    def obs(self, op: tuple, owner: str, check: Any = None, call: str = "") -> None:
        if check is not None:
            self.checks[len(self.step_ops) + len(self.obs_ops)] = (check, call)
        self.obs_ops.append(op)
        self.owners.append(owner)

    def vals(self, n: int) -> int:
        base = self.n_vals
        self.n_vals += n
        return base


def build_program(execution: Any, observe_one: Callable[[Any, int], bool],
                  verdict: Callable[[str, str], None]) -> Program:
    """The program of ``execution`` (bound, compiled, observers started); ``observe_one(observer, tick)``
    observes in Python and says whether the run stops; ``verdict(outcome, observer)`` records a stop."""
    algorithm, p = execution.algorithm, Program()
    if not all(hasattr(algorithm, a) for a in ("schedule", "kept", "bound_outputs")):
        raise Unsupported(f"the master algorithm {type(algorithm).__name__} gives no schedule of operations")
    slots = algorithm.slots
    handles = {k: native_handle_of(slot.component) for k, slot in enumerate(slots)}
    fmu_index: dict[int, int] = {}
    for k, handle in handles.items():
        if handle is not None:
            fmu_index[k] = len(p.fmus)
            p.fmus.append((handle.set_real, handle.do_step, handle.get_real, handle.instance, handle.vr_in,
                           handle.inputs, handle.vr_out, handle.outputs, handle.time_arg, handle.step,
                           handle.release_gil))
    if execution.pacer is not None:
        wait = execution.pacer.wait
        p.step((_N.OP_CALL_TICK, 1, -1, lambda tick, t: wait(tick)), None)   # not a component's turn
    for op in algorithm.schedule:
        slot = slots[op.slot]
        if isinstance(op, Keep):
            out, kept = algorithm.kept[(op.slot, op.kind)]
            if _is_flat_buffer(out) and _is_flat_buffer(kept) and memoryview(out).nbytes == memoryview(kept).nbytes:
                p.step((_N.OP_KEEP, op.every, op.slot, kept, out), slot.name)
            else:
                p.step((_N.OP_CALL_TICK, op.every, op.slot, lambda tick, t, o=out, k=kept: k.__setitem__(
                    slice(None), o[:])), slot.name)
        elif isinstance(op, Copy):
            _copy(p, op, slot, slots[op.source].component)
        elif isinstance(op, Advance):
            _advance(p, op, slot, handles[op.slot], fmu_index.get(op.slot))
        else:
            raise Unsupported(f"the native kernel has no op for {op!r}")
    for obs in execution.observers:
        plan = getattr(obs, "native_plan", None)
        if plan is None:
            p.obs((_N.OP_PYOBS, 1, -1, lambda tick, t, o=obs: observe_one(o, tick)), type(obs).__name__)
            continue
        for item in plan(execution):
            if isinstance(item, RecordPlan):
                _record_ops(p, execution, item)
            elif isinstance(item, StopPlan):
                _stop_ops(p, execution, item, lambda outcome, name=type(obs).__name__: verdict(outcome, name))
            else:
                raise Unsupported(f"{type(obs).__name__}.native_plan: no op for {item!r}")
    return p


def _copy(p: Program, op: Copy, slot: Any, source: Any) -> None:
    """One connection; of another type than Real (int32 or String buffers) through the sequence protocol."""
    if op.kind == "Real":
        dst, src = slot.component.inputs, source.outputs
    else:
        dst, src = slot.component.buffer(op.kind, False), source.buffer(op.kind, True)
    d, s = _is_double_buffer(dst), _is_double_buffer(src)
    code = _N.OP_COPY if d and s else _N.OP_COPY_S2P if d else _N.OP_COPY_P2S if s else _N.OP_COPY_S2S
    p.step((code, op.every, op.slot, dst, op.index, src, op.source_index), slot.name)


def _advance(p: Program, op: Advance, slot: Any, handle: Any, f: int | None) -> None:
    if handle is None:
        p.step((_N.OP_CALL_ADV, op.every, op.slot, slot.component.advance, float(slot.step)), slot.name)
        return
    for fn, vrs, values, call in handle.typed_in:
        p.step((_N.OP_TCALL, op.every, op.slot, fn, handle.instance, vrs, values, handle.release_gil), slot.name,
               handle.check, call)
    if len(handle.vr_in):
        p.step((_N.OP_SET, op.every, op.slot, f), slot.name, handle.check, "fmi2SetReal")
    p.step((_N.OP_STEP, op.every, op.slot, f), slot.name, handle.check, "fmi2DoStep")
    if len(handle.vr_out):
        p.step((_N.OP_GET, op.every, op.slot, f), slot.name, handle.check, "fmi2GetReal")
    for fn, vrs, values, call in handle.typed_out:
        p.step((_N.OP_TCALL, op.every, op.slot, fn, handle.instance, vrs, values, handle.release_gil), slot.name,
               handle.check, call)


def _reads(p: Program, execution: Any, comp_name: str, names: list[str]) -> list[int]:
    """Observation ops reading ``names`` as the component's ``reader(names)`` does; their places in vals."""
    comp = execution.components[comp_name]
    base = p.vals(len(names))
    reads = native_reads_of(comp, names)
    if reads is None:
        p.obs((_N.OP_PYREAD, 1, -1, comp.reader(list(names)), tuple(range(base, base + len(names)))), comp_name)
    else:
        for r in reads:
            p.obs((_N.OP_READ, 1, -1, _KINDS[r.kind], r.function, r.instance, r.vrs,
                   tuple(base + i for i in r.positions)), comp_name, r.check, r.call)
    return list(range(base, base + len(names)))


def _record_ops(p: Program, execution: Any, plan: RecordPlan) -> None:
    if p.recorder is not None:
        raise Unsupported("the native kernel records for one recorder")
    p.obs((_N.OP_ROW_BEGIN, 1, -1), "recorder")
    for comp, indices, names, read in plan.groups:
        if read is not None:       # values from Python (a typed exchange buffer's items)
            n = len(read())
            base = p.vals(n)
            p.obs((_N.OP_PYREAD, 1, -1, read, tuple(range(base, base + n))), comp)
            for v in range(base, base + n):
                p.obs((_N.OP_REC, 1, -1, None, v), comp)
                p.ncols += 1
            continue
        if indices is not None and _is_double_buffer(execution.components[comp].outputs):
            buf = execution.components[comp].outputs
            for j in indices:
                p.obs((_N.OP_REC, 1, -1, buf, j), comp)
                p.ncols += 1
            continue
        if indices is not None:    # a Real output buffer that is not doubles (an adapter's list): read them
            algorithm = execution.algorithm
            real = [n for n in algorithm.bound_outputs[comp] if algorithm.output_slot(comp, n)[0] == "Real"]
            names = [real[j] for j in indices]
        for v in _reads(p, execution, comp, list(names)):
            p.obs((_N.OP_REC, 1, -1, None, v), comp)
            p.ncols += 1
    p.obs((_N.OP_ROW_END, 1, -1), "recorder")
    p.recorder = plan


def _stop_ops(p: Program, execution: Any, plan: StopPlan, verdict: Callable[[str], None]) -> None:
    rule_ops: list[int] = []
    for comp, names, indices in plan.groups:
        for v, i in zip(_reads(p, execution, comp, list(names)), indices):
            rule = plan.rules[i]
            kind, thr = (1, rule.below) if rule.below is not None else (2, rule.above) if rule.above is not None \
                else (0, 0.0)
            rule_ops.append(len(p.obs_ops))
            p.obs((_N.OP_RULE, 1, -1, i, kind, float(thr), float(rule.after), v,
                   lambda index: verdict(plan.fire(index)), 0), comp)
    end = len(p.obs_ops)
    for k in rule_ops:     # a rule that fires skips the rest of its observer, as StopConditions.observe returns
        p.obs_ops[k] = (*p.obs_ops[k][:-1], end)


def _notes(p: Program, record: CallRecord) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Per op, whose call the kernel notes in ``record`` (-1: none, e.g. a copy) and which (``calls.CALLS``)."""
    calls = {_N.OP_SET: "push_inputs", _N.OP_STEP: "do_step", _N.OP_GET: "pull_outputs", _N.OP_CALL_ADV: "advance",
             _N.OP_READ: "get_values", _N.OP_PYREAD: "get_values"}
    who, what = [], []
    for i, op in enumerate([*p.step_ops, *p.obs_ops]):
        call = calls.get(op[0])
        if op[0] == _N.OP_TCALL:
            call = "push_inputs" if "Set" in p.checks[i][1] else "pull_outputs"
        k = record.index(p.owners[i]) if call is not None and p.owners[i] is not None else -1
        who.append(float(k))
        what.append(float(CALLS.index(call)) if k >= 0 else 0.0)
    return tuple(who), tuple(what)


class NativeLoop:
    """Runs the program to the end of the run or a stop; ``tick`` is where it is (see the module docstring)."""

    kernel = "native"

    def __init__(self, execution: Any, observe_one: Callable[[Any, int], bool], verdict: Callable[[str, str], None],
                 profile_every: int, record_capacity: int | None = None) -> None:
        s = execution.structure
        self.structure, self.components = s, execution.components
        self.program = p = build_program(execution, observe_one, verdict)
        cap = (record_capacity or s.n_steps // s.record_every + 2) if p.recorder is not None else 0
        self._rows, self._times = array("d", bytes(8 * cap * p.ncols)), array("d", bytes(8 * cap))
        self.kernel_obj = _N.Kernel(p.fmus, p.step_ops, p.obs_ops, s.start_time, s.step, s.record_every, p.n_vals,
                                    self._rows if p.recorder is not None else None, self._times, p.ncols)
        self.kernel_obj.profile_every = profile_every
        record = current()
        if record is not None:
            self.kernel_obj.note_into(record.buffer, *_notes(p, record))
        self.profile_every = profile_every
        self.tick = 0
        self.kernel_seconds = 0.0
        self._owner: str | None = None

    def run(self, n_steps: int) -> None:
        kernel, perf = self.kernel_obj, _time.perf_counter
        while True:
            t_in = perf()
            try:
                reason, tick = kernel.run(n_steps)
            except BaseException:
                state = kernel.state
                self.tick = state["tick"]
                op = state["status_op"]
                self._owner = self.program.owners[op] if 0 <= op < len(self.program.step_ops) else None
                self._flush(partial=True)
                raise
            finally:
                self.kernel_seconds += perf() - t_in
            self.tick = tick
            if reason == _N.R_STATUS:
                self._status(kernel.state)
                continue
            self._flush(partial=False)
            if reason != _N.R_FULL:     # done, or an observer stopped the run
                return

    def _status(self, state: dict[str, Any]) -> None:
        """A call returned other than fmi2OK: its component decides (a Warning returns, and the kernel resumes)."""
        check, call = self.program.checks[state["status_op"]]
        try:
            check(state["status"], call)
        except BaseException:
            self._flush(partial=True)
            raise

    def _flush(self, partial: bool) -> None:
        if self.program.recorder is None:
            return
        times, values = self.kernel_obj.take_rows(partial)
        if times:
            self.program.recorder.take(array("d", times).tolist(), values)

    def owner_of(self, error: BaseException) -> str | None:
        return self._owner

    def profile(self) -> dict[str, Any] | None:
        if not self.profile_every:
            return None
        p = self.program
        entries = []
        for op, (ns, calls, _, outliers) in enumerate(self.kernel_obj.profile()[:len(p.step_ops)]):
            label = _STEP_LABELS.get(p.step_ops[op][0])
            if label is None and op in p.checks:    # TCALL: a typed set before SET, a typed get after GET
                label = "set" if "Set" in p.checks[op][1] else "get"
            if label is not None and p.owners[op] is not None:
                entries.append((p.owners[op], label, ns, calls, outliers, len(range(0, self.tick, p.every[op]))))
        return summarise(entries, self.profile_every, self.kernel_seconds)
