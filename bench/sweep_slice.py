"""Time a slice of a design sweep (a few subjects at every point) and project the whole sweep's cost.

    python bench/sweep_slice.py [scenarios/sweep-k-hmi.yaml] [--subjects 4] [--workers 2] [--out DIR]

Runs ``Study.subset(subjects)`` of the sweep (every point, the whole protocol) through ``run_sweep`` and
prints the wall time, the seconds per trial, per point and per subject, and the whole sweep's trials
times the slice's seconds per trial (a projection: the subjects' styles and gains make trials of unequal
length, so it holds for subjects like the slice's). A slice kept in ``--out`` is resumed, not rerun.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from orchestrator.apps.study.model import SweepStudy, load_study  # noqa: E402
from orchestrator.apps.study.sweep import run_sweep, sweep_rows  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("study", nargs="?", default=str(ROOT / "scenarios" / "sweep-k-hmi.yaml"))
    p.add_argument("--subjects", default="4", help="comma-separated subject ids (default 4, an LGLT subject)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", help="keep the slice here (default: a temporary folder)")
    args = p.parse_args(argv)
    whole = load_study(args.study)
    if not isinstance(whole, SweepStudy):
        print(f"{args.study} has no sweep:", file=sys.stderr)
        return 2
    ids = [int(s) for s in args.subjects.split(",")]
    study = whole.subset(ids)
    with tempfile.TemporaryDirectory(prefix="teleop-sweep-slice-") as tmp:
        out = Path(args.out) if args.out else Path(tmp) / "slice"
        run = run_sweep(study, out, workers=args.workers, progress=False)
        rows = sweep_rows(study, out)
    per_trial = run.seconds / max(run.ran, 1)
    print(f"slice: subjects {ids} of {len(whole.subjects)}, {run.points} points, {run.total} trials "
          f"({run.ran} run, {run.reused} reused, {run.failures} not completed) in {run.seconds:.1f} s on "
          f"{run.executor}: {per_trial:.2f} s a trial run, {run.seconds / run.points:.1f} s a point")
    print(f"  combinations: {len(rows)} rows in sweep.csv; measured trials completed "
          f"{sum(r.combination.completed for r in rows)} of {sum(r.combination.trials for r in rows)}")
    if run.ran:
        print(f"projection: the whole sweep, {whole.total_trials} trials, x {per_trial:.2f} s = "
              f"{whole.total_trials * per_trial / 3600:.2f} h on {run.executor}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
