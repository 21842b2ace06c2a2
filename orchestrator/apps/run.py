"""One trial of any system, end to end: scenario -> components -> execution -> result folder.

The result folder: ``trace.csv`` and ``summary.json`` (``formats.results``) and, when the system's
experiment draws one, ``plot.png``. The runner names no component: what an experiment adds to a
trial (the paper's: its metrics, the words for them, its plot, the values read at the end) comes
through its ``apps.report.TrialReport``, found for the system by ``apps.experiments.report_for``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

from ..core.component import Component, PortSpec
from ..core.scenario import Scenario
from ..core.values import BINARY_ENCODING
from ..engine.assemble import prepare_components
from ..engine.algorithm import FixedStepAlgorithm
from ..engine.execution import Execution, Observer, ObserverError, Pacer, RunResult
from ..engine.interrupt import INTERRUPTED, Interrupted, InterruptStop
from ..engine.kernel import PROFILE_EVERY
from ..engine.observers import FinalValues, Recorder, StopConditions
from ..formats.results import OutputError, package_versions, write_result
from .experiments import report_for
from .fmu_export import fmu_export
from .isolate import track
from .live import WindowOpener, live_setup
from .report import NO_REPORT, TrialData, TrialReport


@dataclass
class TrialResult:
    summary: dict[str, Any]
    recorder: Recorder
    run: RunResult
    out_dir: Path | None
    components: dict[str, Component]
    """The run's components, closed (their ports and identity stay readable)."""
    report: TrialReport = NO_REPORT
    """The experiment's account of the trial that made the summary's metrics (``one_line`` says them)."""


def run_trial(scenario: Scenario, out_dir: Path | None, *, plot: bool = True, observers: Sequence[Observer] = (),
              pacer: Pacer | None = None, window: WindowOpener | None = None, kernel: str | None = None,
              profile_every: int = PROFILE_EVERY, report: TrialReport | None = None) -> TrialResult:
    """Run one scenario; write trace.csv, summary.json (and plot.png) into ``out_dir`` when given.

    ``window`` opens the task display's window in a live run (``ui.display.window_opener``);
    ``kernel`` is ``native`` or ``python`` (None: native where it was built, ``engine.kernel``);
    one macro step in ``profile_every`` is timed per component (0: none); ``report``: the experiment's
    account of the trial (None: the one that claims the system, ``apps.experiments.report_for``;
    ``apps.report.NO_REPORT``: none).
    """
    with InterruptStop() as interrupt:
        structure = scenario.structure
        try:
            components = prepare_components(scenario)
        except Exception:
            if interrupt.requested:      # a build or a device that the signal reached first: not its fault
                raise Interrupted(f"interrupted ({interrupt.requested}) while preparing the components; "
                                  "nothing ran") from None
            raise
        track(components)                # in an isolated trial's process: its breadcrumb (``apps.isolate``)
        if report is None:
            report = report_for(structure, components)
        pacer, observers = live_setup(structure, components, pacer, observers, window)
        recorder = Recorder(structure.record)
        stops = StopConditions(structure.stop)
        finals = FinalValues(report.final_values(components))
        execution = Execution(structure, components, [interrupt, recorder, stops, finals, *observers], pacer, kernel,
                              profile_every, algorithm=FixedStepAlgorithm(structure, components))
        recorder.prepare(execution)
        result = execution.run()
        if interrupt.requested:
            _interrupted(result, interrupt.requested)
            interrupt.handled = True
        if pacer is not None and hasattr(pacer, "summary"):
            result.extra.update(pacer.summary())
        trial = TrialData(scenario, components, recorder, result.outcome, finals.values)
        summary = trial_summary(scenario, components, result, recorder, stops, report.summary_metrics(trial))
        if out_dir is not None:
            write_result(out_dir, recorder, summary, components)
            if plot:
                try:
                    report.plot(out_dir / "plot.png", trial, one_line(summary, report))
                except OSError as e:
                    raise OutputError(f"trace.csv and summary.json are in {out_dir}, but plot.png could not be "
                                      f"written: {e.strerror or e}", exit_code=1) from None
        return TrialResult(summary, recorder, result, out_dir, components, report)


def _interrupted(result: RunResult, signal_name: str) -> None:
    """A run that a signal stopped ended 'interrupted', whatever failed after the signal came (a device
    whose emulator got the same Ctrl-C, an FMU that was told to stop): no component is blamed."""
    if result.error is not None:
        result.extra["after_interrupt"] = str(result.error)
        result.error = None
    result.outcome, result.stopped_by = INTERRUPTED, f"signal {signal_name}"
    result.extra["signal"] = signal_name


# radon grade D: summary.json as one dict literal, the file's fields in the order they are written; its count
# comes from the conditional expressions of optional fields (real-time factor, stopped_by, counts).
def trial_summary(scenario: Scenario, components: dict[str, Component], result: RunResult, recorder: Recorder,
                  stops: StopConditions, metrics: dict[str, Any]) -> dict[str, Any]:
    """summary.json: the outcome, the experiment's ``metrics``, what ran and how fast (README, "Running
    trials")."""
    structure = scenario.structure
    sim_time = result.end_time - structure.start_time
    units = {f"{c}.{v}": components[c].ports[v].unit for c, v in structure.record}
    ports = {f"{c}.{v}": components[c].ports[v] for c, v in structure.record}
    enumerations = {name: {str(value): item for item, value in p.items} for name, p in ports.items() if p.items}
    summary: dict[str, Any] = {
        "scenario": structure.name,
        "outcome": result.outcome,
        **metrics,
        "seed": scenario.seed,
        "steps": result.steps,
        "sim_time": sim_time,
        "loop_seconds": result.loop_seconds,
        "real_time_factor": sim_time / result.loop_seconds if result.loop_seconds > 0 else None,
        "master": structure.master,
        "stopped_by": str(stops.fired) if stops.fired else result.stopped_by if result.outcome == "terminated" else None,
        "error": _error_record(result),
        "fmus": {n: c.identity()["sha256"] for n, c in components.items() if "sha256" in c.identity()},
        "fmu_export": fmu_export(components),
        "components": {n: c.identity() for n, c in components.items()},
        "trace": {"file": "trace.csv", "rows": len(recorder.times), "columns": ["time", *recorder.names],
                  "rate_hz": 1.0 / (structure.step * structure.record_every)},
        "units": {"time": "s", **units},
        "types": {"time": "Real", **{name: p.type for name, p in ports.items()}},
        "enumerations": enumerations,
        **_encodings(ports),
        "fmu_messages": {n: dict(sorted(counts.items())) for n, c in components.items()
                         for counts in [c.message_counts()] if counts},
        "fmu_statuses": {n: {f"{call} {status}": k for (call, status), k in sorted(counts.items())}
                         for n, c in components.items() for counts in [c.status_counts()] if counts},
        "resolved_scenario": scenario.resolved(),
        "versions": package_versions(),
    }
    summary["init_passes"] = result.init_passes
    if result.later_errors:
        summary["later_errors"] = list(result.later_errors)
    summary.update(result.extra)
    return summary


def _encodings(ports: dict[str, PortSpec]) -> dict[str, Any]:
    """summary.json's ``encodings``: how each Binary column is written in trace.csv; nothing where there is none
    (a summary without Binary keeps its bytes)."""
    binary = {name: BINARY_ENCODING for name, p in ports.items() if p.type == "Binary"}
    return {"encodings": binary} if binary else {}


def _error_record(result: RunResult) -> dict[str, Any] | None:
    e = result.error
    if e is None:
        return None
    who = {"observer": e.observer} if isinstance(e, ObserverError) else {"component": e.component}
    return {**who, "call": e.call, "time": e.time, "message": str(e)}


def one_line(summary: dict[str, Any], report: TrialReport = NO_REPORT) -> str:
    """The run in one line: outcome, the experiment's metrics (in ``report``'s words), cost."""
    text = report.outcome_words(summary) or _outcome_words(summary)
    for words in report.metric_words(summary):
        text += f", {words}"
    warnings = sum(k for calls in summary.get("fmu_statuses", {}).values() for k in calls.values())
    if warnings:
        text += f", {warnings} fmi2Warning{'s' if warnings != 1 else ''}"
    rtf = summary.get("real_time_factor")
    text += f", {summary['steps']} steps" + (f", RTF {rtf:.1f}" if rtf and math.isfinite(rtf) else "")
    return text


def _outcome_words(summary: dict[str, Any]) -> str:
    out = summary["outcome"]
    if out == "error":
        return "error"
    if out == "terminated":
        return f"terminated by {summary.get('stopped_by')} at t = {summary['sim_time']:.3f} s"
    return f"{out} at t = {summary['sim_time']:.3f} s"
