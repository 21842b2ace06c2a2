"""One trial, end to end: scenario -> components -> master -> result folder."""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

from .component import Component
from .master import Master, Observer, Pacer, RunResult
from .metrics import FORCE_COLUMN, TILT_COLUMN, max_normalized_force, max_tilt_deg
from .observers import FinalValues, Recorder, StopConditions
from .realtime import INTERRUPTED, live_setup
from .registry import make_components
from .results import package_versions, write_json, write_trace
from .scenario import Scenario, with_seed_parameters

OUTCOMES = ("completed", "timeout", "fell", "error", INTERRUPTED)


@dataclass
class TrialResult:
    summary: dict[str, Any]
    recorder: Recorder
    run: RunResult
    out_dir: Path | None


def _shared_or_param(scenario: Scenario, shared: str, component: str, param: str, default: float) -> float:
    if shared in scenario.shared:
        return float(scenario.shared[shared]["value"])
    spec = scenario.structure.components.get(component)
    if spec is not None and param in spec.parameters:
        return float(spec.parameters[param])
    return default


def prepare_components(scenario: Scenario) -> dict[str, Component]:
    """The scenario's components, with every parameter a run sets resolved (seeds included)."""
    structure = scenario.structure
    components = make_components(structure.components)
    with_seed_parameters(structure, scenario.seed,
                         {n: c.ports.get("seed") is not None and c.ports["seed"].causality == "parameter"
                          for n, c in components.items()})
    for name, spec in structure.components.items():
        scenario.resolved["components"][name]["parameters"] = dict(sorted(spec.parameters.items()))
    return components


def run_trial(scenario: Scenario, out_dir: Path | None, *, plot: bool = True,
              observers: Sequence[Observer] = (), pacer: Pacer | None = None) -> TrialResult:
    """Run one scenario; write trace.csv, summary.json (and plot.png) into ``out_dir`` when given."""
    structure = scenario.structure
    components = prepare_components(scenario)
    pacer, observers = live_setup(structure, components, pacer, observers)
    recorder = Recorder(structure.record)
    stops = StopConditions(structure.stop)
    finals = FinalValues([(c, v) for c, v in [("task", "completion_time")] if c in components
                          and v in components[c].ports])
    master = Master(structure, components, [recorder, stops, finals, *observers], pacer)
    recorder.prepare(master)
    result = master.run()
    if pacer is not None and hasattr(pacer, "summary"):
        result.extra.update(pacer.summary())

    human_height = _shared_or_param(scenario, "human_height", "human", "height", 1.0)
    human_mass = _shared_or_param(scenario, "human_mass", "human", "mass", 70.0)
    completion = finals.values.get("task.completion_time") if result.outcome == "completed" else None
    tilt = max_tilt_deg(recorder.column(TILT_COLUMN), human_height) if TILT_COLUMN in recorder.names else None
    force = (max_normalized_force(recorder.column(FORCE_COLUMN), human_mass)
             if FORCE_COLUMN in recorder.names else None)
    sim_time = result.end_time - structure.start_time
    units = {f"{c}.{v}": components[c].ports[v].unit for c, v in structure.record}
    summary: dict[str, Any] = {
        "scenario": structure.name,
        "outcome": result.outcome,
        "completion_time": completion,
        "max_tilt_deg": tilt,
        "max_normalized_lisa_force": force,
        "seed": scenario.seed,
        "steps": result.steps,
        "sim_time": sim_time,
        "loop_seconds": result.loop_seconds,
        "real_time_factor": sim_time / result.loop_seconds if result.loop_seconds > 0 else None,
        "master": structure.master,
        "stopped_by": str(stops.fired) if stops.fired else None,
        "error": None if result.error is None else {
            "component": result.error.component, "call": result.error.call, "time": result.error.time,
            "message": str(result.error)},
        "fmus": {n: c.identity()["sha256"] for n, c in components.items() if "sha256" in c.identity()},
        "components": {n: c.identity() for n, c in components.items()},
        "trace": {"file": "trace.csv", "rows": len(recorder.times), "columns": ["time", *recorder.names],
                  "rate_hz": 1.0 / (structure.step * structure.record_every)},
        "units": {"time": "s", **units},
        "resolved_scenario": scenario.resolved,
        "versions": package_versions(),
    }
    summary.update(result.extra)
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        write_trace(out_dir / "trace.csv", recorder)
        write_json(out_dir / "summary.json", summary)
        if plot and recorder.times and "robot.x" in recorder.names:   # the loop plot; rigs have none
            from .plots import plot_trial

            task = structure.components.get("task")
            width = float(task.parameters.get("width", 0.5)) if task else None
            countdown = float(task.parameters.get("countdown", 3.0)) if task else 0.0
            cols = {name: recorder.column(name) for name in recorder.names}
            plot_trial(out_dir / "plot.png", recorder.times, cols, human_height=human_height,
                       target_width=width, title=_title(summary, scenario), countdown=countdown)
    return TrialResult(summary, recorder, result, out_dir)


def _title(summary: dict[str, Any], scenario: Scenario) -> str:
    e = scenario.experiment
    parts = [summary["scenario"]]
    if "test" in e:
        parts.append(f"{e['test']} test")
    if "mapping" in e:
        parts.append(f"{e['mapping'].upper()} mapping, gain {e.get('gain', float('nan')):g}")
    if "lisa" in e:
        parts.append(f"LISA {e['lisa']}")
    return " | ".join(parts) + f"\n{one_line(summary)}"


def one_line(summary: dict[str, Any]) -> str:
    """The run in one line: outcome, the paper's metrics, cost."""
    out = summary["outcome"]
    if out == "completed" and summary.get("completion_time") is not None:
        text = f"completed in {summary['completion_time']:.3f} s"
    elif out == "error":
        text = "error"
    else:
        text = f"{out} at t = {summary['sim_time']:.3f} s"
    if summary.get("max_tilt_deg") is not None:
        text += f", max tilt {summary['max_tilt_deg']:.1f} deg"
    if summary.get("max_normalized_lisa_force") is not None:
        text += f", max LISA force {100 * summary['max_normalized_lisa_force']:.2f} % BW"
    rtf = summary.get("real_time_factor")
    text += f", {summary['steps']} steps" + (f", RTF {rtf:.1f}" if rtf and math.isfinite(rtf) else "")
    return text
