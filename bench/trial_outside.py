"""A trial's time outside its loop, in-process, this installation against another in the same rounds.

Each round starts one process per installation (the order alternating from round to round), each in its own
checkout so that it imports its own code; the process runs the shipped trial ``--trials`` times one after
another with a clock between the phases (``trial_split.in_process``: load scenario, load FMUs,
instantiate+init, loop, summary, write). Its first trial (imports, first loads) is reported apart; the others
are the steady trials a study worker runs. Medians, quartiles and ranges over all steady trials; the ratio
this/other of the time outside the loop, per round (medians of each process's steady trials); the machine's
load average before and after. ``--no-reuse`` also runs this installation with every trial on fresh FMU instances
(``instance_pool.POOL.keeping`` off), in the same rounds: reuse against no reuse, same code, same process kind.

    python bench/trial_outside.py [SCENARIO] [--rounds N] [--trials N] [--other PYTHON ROOT] [--no-reuse]
"""
from __future__ import annotations

import argparse
import inspect
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

from spread import spread  # noqa: E402
from trial_split import PHASES, in_process  # noqa: E402

CHILD = '''
import json, os, sys, tempfile, time
from pathlib import Path
sys.path.insert(0, os.getcwd())
if os.environ.get("BENCH_NO_REUSE"):
    from orchestrator.engine.instance_pool import POOL
    POOL.keeping = False
PHASES = {phases!r}
{source}
trials = []
with tempfile.TemporaryDirectory() as tmp:
    for k in range(int(sys.argv[2])):
        trials.append(in_process(Path(sys.argv[1]), Path(tmp) / f"t{{k}}"))
print(json.dumps(trials))
'''


def worker(python: str, root: str, keep: bool, scenario: Path, trials: int) -> list[dict[str, float]]:
    code = CHILD.format(phases=PHASES, source=inspect.getsource(in_process))
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", **({} if keep else {"BENCH_NO_REUSE": "1"})}
    proc = subprocess.run([python, "-c", code, str(scenario), str(trials)], cwd=root, capture_output=True,
                          text=True, env=env, check=True)
    return json.loads(proc.stdout.splitlines()[-1])


def outside(t: dict[str, float]) -> float:
    return sum(t.values()) - t["loop"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default=str(ROOT / "scenarios" / "system.yaml"))
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--trials", type=int, default=4, help="trials per process, the first reported apart")
    ap.add_argument("--other", nargs=2, metavar=("PYTHON", "ROOT"), help="another installation, same rounds")
    ap.add_argument("--no-reuse", action="store_true", help="this installation on fresh instances too, same rounds")
    args = ap.parse_args()
    scenario = Path(args.scenario).resolve()
    installs = {"this": (sys.executable, str(ROOT), True)}
    if args.other:
        installs["other"] = (args.other[0], args.other[1], True)
    if args.no_reuse:
        installs["no reuse"] = (sys.executable, str(ROOT), False)
    first: dict[str, list[dict[str, float]]] = {n: [] for n in installs}
    steady: dict[str, list[dict[str, float]]] = {n: [] for n in installs}
    per_round: dict[str, list[float]] = {n: [] for n in installs}
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    for r in range(args.rounds):
        names = list(installs) if r % 2 == 0 else list(installs)[::-1]
        for n in names:
            got = worker(*installs[n], scenario, args.trials)
            first[n].append(got[0])
            steady[n].extend(got[1:])
            per_round[n].append(statistics.median(outside(t) for t in got[1:]))
        print(f"round {r + 1}: " + "; ".join(f"{n}: outside the loop {1e3 * per_round[n][-1]:.0f} ms" for n in installs),
              flush=True)
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"{args.rounds} rounds of {args.trials} trials per process; median (quartiles, range), ms:")
    for n, (python, root, _) in installs.items():
        print(f"  {n} ({root}):")
        print("    first trial: " + ", ".join(f"{k} {spread([t[k] for t in first[n]], 1e3)}" for k in PHASES))
        print("    steady trials: " + ", ".join(f"{k} {spread([t[k] for t in steady[n]], 1e3)}" for k in PHASES))
        print(f"    outside the loop {spread([outside(t) for t in steady[n]], 1e3, ' ms')}, "
              f"{spread([outside(t) / sum(t.values()) for t in steady[n]], 100, ' %')} of the trial")
    for n in list(installs)[1:]:
        ratios = [a / b for a, b in zip(per_round["this"], per_round[n])]
        print(f"  this / {n}, time outside the loop per round: {spread(ratios, 1, 'x')}")


if __name__ == "__main__":
    main()
