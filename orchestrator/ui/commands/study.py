"""``teleop study``: a whole study, here, on a pool or on a Dask cluster."""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from ..arguments import checked_kernel, kernel_arg, positive_int, positive_seconds, scheduler_address

if TYPE_CHECKING:
    from ...apps.study.model import Study


def _cmd_study(args: argparse.Namespace) -> int:
    # The study package (scipy, pydantic, the trial chain) loads for this command only.
    from ...apps.study.arms import run_arms
    from ...apps.study.executors import StudyRunError
    from ...apps.study.model import StudyError, SweepStudy, load_study
    from ...apps.study.runner import run_study
    from ...apps.study.sweep import run_sweep
    from ...core.errors import Problem
    from ...engine.interrupt import EXIT_INTERRUPTED, Interrupted
    from ...formats.results import prepare_out_dir

    kernel = checked_kernel(args)
    if args.trial_timeout is not None:      # read by the pool (apps.study.executors.trial_timeout)
        os.environ["TELEOP_TRIAL_TIMEOUT_S"] = repr(args.trial_timeout)
    from ...apps.study.model.bounds import DEFAULT_MAX_TRIALS

    study = load_study(args.study, max_trials=args.max_trials or DEFAULT_MAX_TRIALS)
    run = run_arms if study.arms else run_sweep if isinstance(study, SweepStudy) else run_study
    if isinstance(study, SweepStudy):
        print(f"sweep {study.name}: {len(study.points())} points, the whole study at each: "
              + ", ".join(study.label(p) for p in study.points()), file=sys.stderr)
    if args.check:
        planned = study.trials_plan
        print(f"{args.study}: OK - study {study.name}: {len(study.subjects)} subjects, {len(study.combinations)} "
              f"combinations, {study.total_trials} trials"
              + ("" if planned is None else " of practice, and measured trials per combination from a plan "
                 f"(a pilot of {planned.pairs} paired seeds per cell; at most {planned.most})")
              + (f" in all, {study.total_trials // len(study.points())} at each of {len(study.points())} sweep points"
                 if isinstance(study, SweepStudy) else "")
              + ("" if not study.arms else f" in {len(study.arms)} arms ({', '.join(a.name for a in study.arms)})"))
        return 0
    if args.scheduler and args.workers:
        raise StudyError([Problem("--workers", "with --scheduler the cluster's workers run the trials: "
                                               "leave --workers out")])
    if args.plan:
        return _plan(study, args, kernel)
    # A study's folder is resumed, so it may hold trials; it must be a writable folder and not a run's result.
    out = prepare_out_dir(Path(args.out) if args.out else Path("results") / f"study-{study.name}")
    print(f"study {study.name}: {len(study.subjects)} subjects, {len(study.combinations)} combinations, "
          f"{study.total_trials} trials" + ("" if study.extend is None else
                                             f" (and up to {study.extend.max_trials} a combination beyond the grid)")
          + f" -> {out}", file=sys.stderr)
    try:
        result = run(study, out, workers=args.workers, scheduler=args.scheduler, progress=not args.quiet,
                     kernel=kernel)
    except StudyRunError as e:
        print(f"teleop study: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as e:
        print(f"teleop study: {e}" if isinstance(e, Interrupted) else
              f"teleop study: interrupted; the finished trials are stored in {out}: run the same command "
              "again to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f"study {study.name}: {result.total} trials ({result.ran} run, {result.reused} reused, "
          f"{result.failures} not completed) in {result.seconds:.1f} s on {result.executor} -> "
          f"{out / 'report.md'}")
    return 0


def _plan(study: "Study", args: argparse.Namespace, kernel: str | None) -> int:
    """``--plan``: the pilot pairs of every cell, and plan.json: the trials the study needs."""
    from ...apps.study.model import StudyError, SweepStudy
    from ...apps.study.planner import PILOT_PAIRS, make_plan, run_pilot, write_plan
    from ...core.errors import Problem
    from ...formats.results import prepare_out_dir

    if isinstance(study, SweepStudy):
        raise StudyError([Problem("--plan", "plan the study at one point of its sweep: a study file without "
                                            "sweep:")])
    planned = study.trials_plan      # the study file's plan gives what the command line leaves out
    args.effect = args.effect if args.effect is not None else planned.effect if planned else 0.3
    args.power = args.power if args.power is not None else planned.power if planned else 0.8
    args.pairs = args.pairs if args.pairs is not None else planned.pairs if planned else PILOT_PAIRS
    if not (args.effect > 0 and 0 < args.power < 1):
        raise StudyError([Problem("--effect/--power", "the effect is a positive number of seconds and the power "
                                                      "lies between 0 and 1")])
    out = prepare_out_dir(Path(args.out) if args.out else Path("results") / f"plan-{study.name}")
    cells = len({(c.subject, c.mapping, c.test) for c in study.combinations})
    print(f"plan {study.name}: {cells} cells x {args.pairs} paired seeds x 2 sections = "
          f"{cells * args.pairs * 2} pilot trials -> {out}", file=sys.stderr)
    pilots = run_pilot(study, pairs=args.pairs, workers=args.workers, scheduler=args.scheduler, kernel=kernel)
    plan = make_plan(pilots, effect=args.effect, power=args.power)
    write_plan(plan, out / "plan.json", workers=(1, args.workers or os.cpu_count() or 1, 8))
    per_cell, blind = plan.pairs_per_cell, plan.cells_that_cannot_tell
    print(f"plan {study.name}: to see {args.effect:g} s (LISA on - off, paired) at power {args.power:g}: "
          + (f"{per_cell} paired trials per cell, {plan.total_trials} measured trials, about "
             f"{plan.wall_seconds(1) / 3600:.2f} h on one worker" if per_cell is not None else "no cell can tell")
          + (f"; {len(blind)} of {len(plan.cells)} cells cannot tell ({', '.join(blind)}: see plan.json)"
             if blind else "") + f" -> {out / 'plan.json'}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """The ``study`` command."""
    p = sub.add_parser("study", help="run a study (the paper's protocol) and write trials.csv, "
                                     "combinations.csv, figures and report.md; a study with sweep: runs at "
                                     "every point and writes sweep.csv, sweep.png and report.md")
    p.add_argument("study", help="study file (YAML), e.g. scenarios/study-paper.yaml")
    p.add_argument("--out", help="result folder (default: results/study-<name>); a folder with "
                                 "stored trials is resumed")
    p.add_argument("--workers", type=positive_int, help="processes on this machine (default: the cores; 1 = serial)")
    p.add_argument("--scheduler", metavar="ADDRESS", type=scheduler_address,
                   help="run on the Dask cluster at ADDRESS (tcp://host:port)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--plan", action="store_true", help="run a pilot of paired seeds per cell instead, and write "
                                                       "plan.json: the trials per cell that see --effect")
    p.add_argument("--effect", type=float, default=None, help="with --plan: the smallest LISA on - off difference "
                                                              "of completion time to see, s (default: the study "
                                                              "file's trials.plan, else 0.3)")
    p.add_argument("--power", type=float, default=None, help="with --plan: the power to see it with (default: the "
                                                             "study file's trials.plan, else 0.8)")
    p.add_argument("--pairs", type=positive_int, default=None, help="with --plan: paired seeds per cell (default: "
                                                                     "the study file's trials.plan.pairs, else 8)")
    p.add_argument("--max-trials", type=positive_int, default=None, metavar="N",
                   help="refuse a study of more trials than this, sweep points included (default: "
                        "apps.study.model.bounds.DEFAULT_MAX_TRIALS, 10^5); raise it on purpose for a larger one")
    p.add_argument("--trial-timeout", type=positive_seconds, metavar="SECONDS",
                   help="on a pool of workers: a trial whose component call does not return (or whose stepping "
                        "does not move) for SECONDS is killed, retried once in a fresh worker, then recorded "
                        "as failed (default 600; a worker that dies is handled so too)")
    p.add_argument("--check", action="store_true", help="load and check the study, say its size, run nothing")
    kernel_arg(p)
    p.set_defaults(func=_cmd_study)
