"""The master algorithm: fixed-step co-simulation of Components.

* Time is ``start + n * step`` from an integer tick, never a float sum.
* Gauss-Seidel (default): components step one after another in the
  structure's ``order``; each takes its inputs from the latest outputs, so a
  connection from a component earlier in the order carries the value at the
  end of this step, and one from a later component (a loop broken there)
  the value at its start. ``SystemStructure.delayed_connections`` lists them.
* Jacobi: every component takes its inputs from the outputs at the start of
  the step, then all step. This is what libcosim, ecos and fmpy's SSP runner do.
* Decimation: a component with ``every = k`` steps every k ticks with a
  k-times longer step; its outputs hold in between.
* Initialisation: all enter initialisation mode, initial outputs flow to
  inputs in stepping order (two passes), all exit; then the initial outputs
  (time = start) are read and observed.
* Observers (recorder, stop conditions, progress, display) run every
  ``observe_every`` ticks, outside the components' calls; a stop condition
  ends the run at the tick it sees.
* Errors: the component that failed, the call and the simulation time end
  the run as ``outcome = "error"``; observers still finish (the trace up to
  that point is written) and every component is closed.
"""
from __future__ import annotations

import gc
import time as _time
from dataclasses import dataclass, field
from typing import Any, Protocol, Sequence

from .component import Component, ComponentError
from .structure import StructureError, SystemStructure, check_structure


class Observer(Protocol):
    """Watches the loop; never steps anything."""

    def start(self, master: "Master") -> None: ...

    def observe(self, tick: int, time: float) -> str | None:
        """Look at the state after ``tick``; return an outcome to stop the run, else None."""

    def finish(self, outcome: str, tick: int, time: float) -> None: ...


class Pacer(Protocol):
    """Holds the loop to the wall clock (real-time runs)."""

    def start(self, step: float) -> None: ...

    def wait(self, tick: int) -> None:
        """Return when macro step ``tick`` may begin."""

    def stop(self) -> None: ...


@dataclass
class RunResult:
    outcome: str
    steps: int
    end_time: float
    loop_seconds: float
    error: ComponentError | None = None
    stopped_by: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass
class _Slot:
    """One component's place in the loop, with everything the hot path needs."""

    component: Component
    feeds: list[tuple[Sequence[float], int, int]]
    slow_links: list[tuple[Component, list[str], list[str]]]
    every: int
    step: float


class Master:
    def __init__(self, structure: SystemStructure, components: dict[str, Component],
                 observers: Sequence[Observer] = (), pacer: Pacer | None = None) -> None:
        self.structure = structure
        self.components = components
        self.observers = list(observers)
        self.pacer = pacer
        self.bound_outputs: dict[str, list[str]] = {}
        self.extra_outputs: dict[str, set[str]] = {}
        self.tick = 0

    # --- preparing ---------------------------------------------------------------------------------
    def check(self) -> None:
        problems = check_structure(self.structure, {n: c.ports for n, c in self.components.items()})
        if problems:
            raise StructureError(problems)

    def want_outputs(self, component: str, names: Sequence[str]) -> None:
        """Ask for outputs to be read every step (recorders use this for Real outputs)."""
        self.extra_outputs.setdefault(component, set()).update(names)

    def output_index(self, component: str, name: str) -> int | None:
        """Where an output sits in a component's bound ``outputs`` buffer, if it is read every step."""
        names = self.bound_outputs.get(component, [])
        return names.index(name) if name in names else None

    def _plan(self) -> list[_Slot]:
        s = self.structure
        comps = self.components
        real = {n: {p.name for p in c.ports.values() if p.type == "Real"} for n, c in comps.items()}
        inputs = {n: [] for n in comps}
        outputs = {n: [] for n in comps}
        slow: dict[str, dict[str, list[tuple[str, str]]]] = {n: {} for n in comps}
        for conn in sorted(s.connections, key=lambda c: (c.dst, c.src, c.dst_var)):
            if conn.src_var in real[conn.src] and conn.dst_var in real[conn.dst]:
                inputs[conn.dst].append(conn.dst_var)
                if conn.src_var not in outputs[conn.src]:
                    outputs[conn.src].append(conn.src_var)
            else:
                slow[conn.dst].setdefault(conn.src, []).append((conn.src_var, conn.dst_var))
        for name, extra in self.extra_outputs.items():
            for var in sorted(extra):
                if var in real[name] and var not in outputs[name]:
                    outputs[name].append(var)
        for name, comp in comps.items():
            comp.bind(inputs[name], outputs[name])
            self.bound_outputs[name] = outputs[name]
        slots = []
        for name in s.order:
            comp = comps[name]
            feeds = []
            for conn in s.connections:
                if conn.dst == name and conn.src_var in real[conn.src] and conn.dst_var in real[name]:
                    feeds.append((comps[conn.src].outputs, outputs[conn.src].index(conn.src_var),
                                  inputs[name].index(conn.dst_var)))
            links = [(comps[src], [a for a, _ in pairs], [b for _, b in pairs]) for src, pairs in slow[name].items()]
            every = s.components[name].every
            slots.append(_Slot(comp, feeds, links, every, s.step * every))
        return slots

    def _initialize(self) -> None:
        s = self.structure
        for name in s.order:
            c = self.components[name]
            c.setup(s.start_time, s.step * s.components[name].every)
        for name in s.order:
            spec = s.components[name]
            c = self.components[name]
            if spec.parameters:
                c.set_parameters(spec.parameters)
            if spec.inputs:
                c.set_values(list(spec.inputs), list(spec.inputs.values()))
        for name in s.order:
            self.components[name].enter_initialization()
        for _ in range(2):   # initial outputs -> inputs, in stepping order
            for name in s.order:
                conns = [c for c in s.connections if c.dst == name]
                by_src: dict[str, list] = {}
                for conn in conns:
                    by_src.setdefault(conn.src, []).append(conn)
                for src, group in by_src.items():
                    values = self.components[src].get_values([c.src_var for c in group])
                    self.components[name].set_values([c.dst_var for c in group], values)
        for name in s.order:
            self.components[name].exit_initialization()

    # --- the compiled macro step ---------------------------------------------------------------
    def _compile(self, slots: list[_Slot]) -> tuple[Any, str, dict[int, str]]:
        """One Python function doing a whole macro step, written out as straight-line code.

        Looping over a plan costs more than the data transfer itself at 1 kHz; the
        generated function has every buffer and call in a local. Returns the function,
        its source (``Master.step_source``, for reading) and which component each line serves.
        """
        env: dict[str, Any] = {}
        lines = ["def macro_step(tick, t):"]
        owner: dict[int, str] = {}

        def emit(text: str, comp: str, indent: int) -> None:
            lines.append("    " * indent + text)
            owner[len(lines)] = comp

        jacobi = self.structure.master == "jacobi"
        for k, slot in enumerate(slots):
            env[f"in{k}"], env[f"out{k}"] = slot.component.inputs, slot.component.outputs
            env[f"advance{k}"], env[f"comp{k}"] = slot.component.advance, slot.component
        index = {slot.component.name: k for k, slot in enumerate(slots)}

        def transfers(k: int, slot: _Slot, indent: int) -> None:
            name = slot.component.name
            for src, j, i in slot.feeds:
                src_k = next(kk for kk, sl in enumerate(slots) if sl.component.outputs is src)
                emit(f"in{k}[{i}] = out{src_k}[{j}]", name, indent)
            for n, (src_comp, src_vars, dst_vars) in enumerate(slot.slow_links):
                env[f"slow{k}_{n}"] = (src_comp, src_vars, dst_vars)
                emit(f"comp{k}.set_values(slow{k}_{n}[2], slow{k}_{n}[0].get_values(slow{k}_{n}[1]))", name, indent)

        def due(slot: _Slot) -> tuple[str | None, int]:
            return (None, 1) if slot.every == 1 else (f"if tick % {slot.every} == 0:", 2)

        if not jacobi:
            for k, slot in enumerate(slots):
                cond, indent = due(slot)
                emit(f"# {slot.component.name}" + (f", every {slot.every} ticks" if cond else ""),
                     slot.component.name, 1)
                if cond:
                    emit(cond, slot.component.name, 1)
                transfers(k, slot, indent)
                emit(f"advance{k}(t, {slot.step!r})", slot.component.name, indent)
        else:
            emit("# Jacobi: every input from the outputs at the start of the step, then all step",
                 slots[0].component.name, 1)
            for k, slot in enumerate(slots):
                cond, indent = due(slot)
                if cond:
                    emit(cond, slot.component.name, 1)
                transfers(k, slot, indent)
            for k, slot in enumerate(slots):
                cond, indent = due(slot)
                if cond:
                    emit(cond, slot.component.name, 1)
                emit(f"advance{k}(t, {slot.step!r})", slot.component.name, indent)
        del index
        if len(lines) == 1:
            lines.append("    pass")
        # Wrapped in a factory so that every buffer and call is a closure variable, which
        # Python reads as fast as a local (a module global costs a dict lookup each time).
        names = sorted(env)
        source = "\n".join(lines) + "\n"
        factory = (f"def _factory({', '.join(names)}):\n" + "".join(f"    {line}\n" for line in lines)
                   + "    return macro_step\n")
        owner = {line + 1: comp for line, comp in owner.items()}
        namespace: dict[str, Any] = {}
        exec(compile(factory, "<teleop macro step>", "exec"), namespace)
        return namespace["_factory"](**env), source, owner

    # --- running ------------------------------------------------------------------------------------
    def run(self) -> RunResult:
        """Check, initialise, step to a stop, finish observers, close everything."""
        self.check()
        s = self.structure
        start, h = s.start_time, s.step
        outcome, error, stopped_by = "timeout", None, None
        loop_seconds, tick = 0.0, 0
        try:
            try:
                self._initialize()
                slots = self._plan()
                for slot in slots:
                    slot.component.pull_outputs()
                macro_step, self.step_source, owner = self._compile(slots)
                for obs in self.observers:
                    obs.start(self)
                for obs in self.observers:
                    verdict = obs.observe(0, start)
                    if verdict and stopped_by is None:
                        outcome, stopped_by = verdict, type(obs).__name__
            except ComponentError as e:
                raise _Failed(e, 0) from e
            n_steps = 0 if stopped_by else s.n_steps
            t_loop = _time.perf_counter()
            try:
                tick, verdict = self._loop(macro_step, n_steps)
                if verdict is not None:
                    outcome, stopped_by = verdict
            except ComponentError as e:
                loop_seconds = _time.perf_counter() - t_loop
                raise _Failed(e, self.tick) from e
            except Exception as e:  # an adapter that did not follow the contract
                loop_seconds = _time.perf_counter() - t_loop
                name = _owner_of(e, owner)
                raise _Failed(ComponentError(name, "advance", start + self.tick * h, f"{type(e).__name__}: {e}"),
                              self.tick) from e
            loop_seconds = _time.perf_counter() - t_loop
            end_time = start + tick * h
            for obs in self.observers:
                obs.finish(outcome, tick, end_time)
            for name in s.order:
                self.components[name].terminate()
        except _Failed as f:
            error, tick = f.error, f.tick
            outcome = "error"
            for obs in self.observers:
                try:
                    obs.finish(outcome, tick, start + tick * h)
                except Exception:  # keep what can be kept; the component error is the story
                    pass
        finally:
            for name in reversed(s.order):
                self.components[name].close()
        return RunResult(outcome, tick, start + tick * h, loop_seconds, error, stopped_by)

    def _loop(self, macro_step: Any, n_steps: int) -> tuple[int, tuple[str, str] | None]:
        """Step until a stop; returns the ticks done and (outcome, observer) if one stopped the run."""
        s = self.structure
        start, h, observe_every = s.start_time, s.step, s.record_every
        observers, pacer = self.observers, self.pacer
        if pacer is not None:
            pacer.start(h)
        # No cyclic garbage is made in the loop; a collection pass would only add jitter
        # (and, in real-time runs, late steps).
        gc_was_enabled = gc.isenabled()
        gc.disable()
        tick = 0
        wait = pacer.wait if pacer is not None else None
        try:
            while tick < n_steps:
                # Step to the next observation tick without looking up anything else.
                end = min(tick + observe_every - tick % observe_every, n_steps)
                if wait is None:
                    while tick < end:
                        macro_step(tick, start + tick * h)
                        tick += 1
                else:
                    while tick < end:
                        wait(tick)
                        macro_step(tick, start + tick * h)
                        tick += 1
                self.tick = tick
                t_obs = start + tick * h
                stop = None
                for obs in observers:
                    verdict = obs.observe(tick, t_obs)
                    if verdict and stop is None:
                        stop = (verdict, type(obs).__name__)
                if stop is not None:
                    return tick, stop
            return tick, None
        except BaseException:
            self.tick = tick            # the tick whose step failed, for the error report
            raise
        finally:
            if gc_was_enabled:
                gc.enable()
            if pacer is not None:
                pacer.stop()


def _owner_of(error: BaseException, owner: dict[int, str]) -> str:
    """The component whose line of the compiled macro step raised ``error``."""
    tb = error.__traceback__
    name = "?"
    while tb is not None:
        if tb.tb_frame.f_code.co_filename == "<teleop macro step>":
            name = owner.get(tb.tb_lineno, name)
        tb = tb.tb_next
    return name


class _Failed(Exception):
    def __init__(self, error: ComponentError, tick: int) -> None:
        self.error, self.tick = error, tick
