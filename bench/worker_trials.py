"""A study's trials per second on one worker: one process running the study's first trials one after another,
as a pool or Dask worker does (``trial.execute_trial`` on each ``TrialSpec``).

``--other PYTHON ROOT`` runs another installation's worker (its Python and its checkout) in the same rounds,
the two alternating from round to round (a before/after comparison). Each worker process is started per
round; its first trial (imports, first loads) is reported apart from the rest. Medians and ranges over rounds
of the steady trials per second, the machine's load average before and after. ``--no-reuse`` also runs this installation's worker with every trial on fresh FMU
instances (``instance_pool.POOL.keeping`` off), in the same rounds.

    python bench/worker_trials.py [--trials N] [--rounds R] [--other PYTHON ROOT] [--no-reuse]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

WORKER = r'''
import json, os, sys, time
t0 = time.perf_counter()
if os.environ.get("BENCH_NO_REUSE"):
    from orchestrator.engine.instance_pool import POOL
    POOL.keeping = False
from orchestrator.apps.study.model import load_study
from orchestrator.apps.study.trial import execute_trial
study = load_study("scenarios/study-paper.yaml")
specs = [s for combo in study.combinations for s in study.practice_specs(combo)][:int(sys.argv[1])]
times = []
for spec in specs:
    t = time.perf_counter()
    record = execute_trial(spec)
    times.append((time.perf_counter() - t, record["summary"]["loop_seconds"]))
print(json.dumps({"start": time.perf_counter() - t0 - sum(t for t, _ in times), "trials": times}))
'''


def worker(python: str, root: str, keep: bool, n: int) -> dict:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", **({} if keep else {"BENCH_NO_REUSE": "1"})}
    proc = subprocess.run([python, "-c", WORKER, str(n)], cwd=root, capture_output=True, text=True, env=env,
                          check=True)
    return json.loads(proc.stdout.splitlines()[-1])


def spread(xs: list[float], fmt: str = ".2f") -> str:
    return f"{statistics.median(xs):{fmt}} ({min(xs):{fmt}}-{max(xs):{fmt}})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=8)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--other", nargs=2, metavar=("PYTHON", "ROOT"))
    ap.add_argument("--no-reuse", action="store_true", help="this installation on fresh instances too, same rounds")
    args = ap.parse_args()
    workers: dict[str, tuple[str, str, bool]] = {"this": (sys.executable, str(ROOT), True)}
    if args.other:
        workers["other"] = (args.other[0], args.other[1], True)
    if args.no_reuse:
        workers["no reuse"] = (sys.executable, str(ROOT), False)
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    rate: dict[str, list[float]] = {w: [] for w in workers}
    outside: dict[str, list[float]] = {w: [] for w in workers}
    outside_ms: dict[str, list[float]] = {w: [] for w in workers}
    first: dict[str, list[float]] = {w: [] for w in workers}
    for r in range(args.rounds):
        for name in (list(workers) if r % 2 == 0 else list(workers)[::-1]):
            got = worker(*workers[name], args.trials)
            steady = got["trials"][1:]
            rate[name].append(len(steady) / sum(t for t, _ in steady))
            outside[name].append(100 * (1 - sum(loop for _, loop in steady) / sum(t for t, _ in steady)))
            outside_ms[name].append(1e3 * sum(t - loop for t, loop in steady) / len(steady))
            first[name].append(got["trials"][0][0] + got["start"])
            print(f"round {r + 1} {name}: start and first trial {first[name][-1]:.2f} s, then "
                  f"{rate[name][-1]:.3f} trials/s, {outside[name][-1]:.1f} % of a trial outside its loop "
                  f"({outside_ms[name][-1]:.0f} ms)", flush=True)
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    for name, (python, root, _) in workers.items():
        print(f"{name} ({root}): {args.rounds} rounds of {args.trials} trials, median (range): start and first trial "
              f"{spread(first[name])} s; then {spread(rate[name], '.3f')} trials/s; outside the loop "
              f"{spread(outside[name], '.1f')} %, {spread(outside_ms[name], '.0f')} ms a trial")
    for name in list(workers)[1:]:
        ratios = [a / b for a, b in zip(rate["this"], rate[name])]
        print(f"trials per second, this / {name}, per round: median {spread(ratios, '.3f')}")
        ratios = [a / b for a, b in zip(outside_ms["this"], outside_ms[name])]
        print(f"time outside the loop, this / {name}, per round: median {spread(ratios, '.3f')}")


if __name__ == "__main__":
    main()
