"""What the crash report costs the loop: a trial with the call record noted (as ``teleop run`` runs it,
under ``engine.kernel.crash.crash_report``) against the same trial without, per kernel, in one run.

Each round runs both variants of each kernel on freshly made components, the order rotating from
round to round; the figure is the stepping loop's thread CPU time per macro step (kernel_speed.py's
``TimedExecution``), and the ratio noted / not noted is taken within a round, then its median and
range over rounds are printed.

    python bench/crash_notes.py [SCENARIO] [--rounds N]
"""
from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

from kernel_speed import ROOT as _ROOT, execution, load  # noqa: E402

from orchestrator.apps.isolate import track  # noqa: E402
from orchestrator.engine.kernel import native_available  # noqa: E402
from orchestrator.engine.kernel.crash import crash_report  # noqa: E402


def trial(path: Path, kernel: str, noted: bool) -> float:
    """Thread CPU seconds per macro step of one full trial's loop."""
    ex = execution(path, kernel)
    if noted:
        with crash_report("bench: died") as record:
            assert record is not None
            track(ex.components)
            result = ex.run()
    else:
        result = ex.run()
    assert result.outcome == "completed" and result.extra["kernel"] == kernel, result
    return ex.loop_cpu / result.steps


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default=str(_ROOT / "scenarios" / "position-fb-lisa-off.yaml"))
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    path = Path(args.scenario)
    kernels = ["native", "python"] if native_available() else ["python"]
    variants = [(k, noted) for k in kernels for noted in (False, True)]
    per: dict[tuple[str, bool], list[float]] = {v: [] for v in variants}
    print(f"load before: {load()}")
    for r in range(args.rounds):
        for v in variants[r % len(variants):] + variants[:r % len(variants)]:
            per[v].append(trial(path, *v))
    print(f"load after: {load()}")
    print(f"{'kernel':8s} {'plain us/step':>14s} {'noted us/step':>14s}   noted / plain within a round: median (min-max)")
    for k in kernels:
        ratios = [n / p for n, p in zip(per[(k, True)], per[(k, False)])]
        print(f"{k:8s} {1e6 * statistics.median(per[(k, False)]):14.2f} {1e6 * statistics.median(per[(k, True)]):14.2f}"
              f"   {statistics.median(ratios):.3f} ({min(ratios):.3f}-{max(ratios):.3f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
