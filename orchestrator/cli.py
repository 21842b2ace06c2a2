"""The ``teleop`` command."""
from __future__ import annotations

import os

# One BLAS thread: the loop is single-threaded Python, and OpenBLAS's spinning
# worker threads (numpy is imported by fmpy) take a core from it on a 2-core machine.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import NoReturn  # noqa: E402

from .component import TeleopError  # noqa: E402


def _cmd_run(args: argparse.Namespace) -> int:
    from .run import one_line, run_trial
    from .scenario import load_scenario

    from .display import DisplayFeed, parse_address
    from .realtime import INTERRUPTED

    scenario = load_scenario(args.scenario, seed=args.seed, overrides=args.set, master=args.master)
    if args.realtime:
        scenario.structure.realtime = True
    out = Path(args.out) if args.out else Path("results") / scenario.structure.name
    observers = []
    if args.display is not None or args.display_feed:
        feed = [parse_address(a) for a in args.display_feed if a != "none"] if args.display_feed else None
        observers.append(DisplayFeed(feed=feed, window=args.display))
    trial = run_trial(scenario, out, plot=not args.no_plot, observers=observers)
    s = trial.summary
    print(f"{s['scenario']}: {one_line(s)} -> {out}")
    if s.get("lateness_p99_ms") is not None:
        print(f"real time: lateness p50 {1e3 * s['lateness_p50_ms']:.1f} us, p99 {1e3 * s['lateness_p99_ms']:.1f} us, "
              f"max {s['lateness_max_ms']:.2f} ms, {s['late_steps']} steps late by more than one step")
    if s["outcome"] == "error":
        print(f"error: {s['error']['message']}", file=sys.stderr)
        print(f"the trace up to t = {trial.run.end_time:.3f} s is in {out / 'trace.csv'}", file=sys.stderr)
        return 1
    if s["outcome"] == INTERRUPTED:
        print(f"interrupted; devices left safe; the trace up to t = {trial.run.end_time:.3f} s is in "
              f"{out / 'trace.csv'}", file=sys.stderr)
        return 130
    return 0


def _cmd_check(args: argparse.Namespace) -> int:
    from .master import Master
    from .registry import make_components
    from .scenario import load_scenario

    scenario = load_scenario(args.scenario, seed=args.seed, overrides=args.set, master=args.master)
    components = make_components(scenario.structure.components)
    try:
        Master(scenario.structure, components).check()
    finally:
        for c in components.values():
            c.close()
    s = scenario.structure
    print(f"{args.scenario}: OK - {len(s.components)} components, {len(s.connections)} connections, "
          f"{s.n_steps} steps of {s.step * 1e3:g} ms, {s.master}")
    for conn in s.delayed_connections():
        print(f"  one step delayed (loop broken here): {conn}")
    return 0


def _cmd_build(args: argparse.Namespace) -> int:
    from fmus.build import main as build_main

    return build_main([*args.names, *(["--dest", args.dest] if args.dest else []),
                       *(["--force"] if args.force else [])])


def scenario_args(p: argparse.ArgumentParser) -> None:
    """The arguments every command that loads one scenario takes."""
    p.add_argument("scenario", help="scenario file (YAML)")
    p.add_argument("--seed", type=int, help="seed of every random stream (overrides the file)")
    p.add_argument("--set", action="append", default=[], metavar="COMP.PARAM=VALUE",
                   help="set a component or shared parameter (repeatable)")
    p.add_argument("--master", choices=["gauss-seidel", "jacobi"], help="master algorithm (default: the file's)")


def device_command(sub: argparse._SubParsersAction, command: str, help: str, device: str, device_help: str,
                   description: str) -> argparse.ArgumentParser:
    """The parser of ``teleop COMMAND DEVICE ...`` (e.g. ``identify lisa``), for the module to add arguments to."""
    p = sub.add_parser(command, help=help)
    devices = p.add_subparsers(dest="device", required=True, metavar="DEVICE")
    return devices.add_parser(device, help=device_help, description=description)


def register(sub: argparse._SubParsersAction) -> None:
    """The core commands: run, check, build."""
    p = sub.add_parser("run", help="run one scenario and write trace.csv, summary.json, plot.png")
    scenario_args(p)
    p.add_argument("--out", help="result folder (default: results/<scenario name>)")
    p.add_argument("--no-plot", action="store_true", help="skip plot.png")
    p.add_argument("--realtime", action="store_true",
                   help="pace the loop to the wall clock (always on when a hardware adapter is in the system)")
    p.add_argument("--display", action="store_true", default=None,
                   help="show the task display (default: on in real-time runs when a screen is there)")
    p.add_argument("--no-display", action="store_false", dest="display", help="never open the display window")
    p.add_argument("--display-feed", action="append", default=[], metavar="HOST:PORT",
                   help="send the task display's frames here (repeatable; 'none' for nowhere); "
                        "default in real-time runs: 127.0.0.1:47630, where the emulated person watches")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("check", help="load a scenario and check its system structure without running it")
    scenario_args(p)
    p.set_defaults(func=_cmd_check)

    p = sub.add_parser("build", help="build the FMUs (cached; runs build them when needed)")
    p.add_argument("names", nargs="*")
    p.add_argument("--dest", help="write the .fmu files here instead of the cache")
    p.add_argument("--force", action="store_true")
    p.set_defaults(func=_cmd_build)


COMMAND_GROUP = "teleop.commands"
"""Entry-point group of command modules: each names a ``register(subparsers)`` function.
Packages add commands there (``hardware`` adds ``emulate``) without the CLI importing them."""


def build_parser() -> argparse.ArgumentParser:
    from importlib.metadata import entry_points

    parser = argparse.ArgumentParser(prog="teleop", description="Co-simulation of whole-body locomotion "
                                     "teleoperation of a wheeled humanoid (Wang & Ramos), on FMI.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    register(sub)
    for ep in sorted(entry_points(group=COMMAND_GROUP), key=lambda e: e.name):
        if ep.value != "orchestrator.cli:register":   # registered above (also when run as __main__)
            ep.load()(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except TeleopError as e:
        print(f"teleop {args.command}: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"teleop {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:          # output piped into head & co.
        sys.stderr.close()
        return 0


def exit_now(code: int) -> NoReturn:
    """End a process whose work is done without the FMU libraries' exit-time teardown.

    PythonFMU 0.7.0's binaries run a finalizer when the process unloads them, after Python has
    shut down, and it reads memory already freed (valgrind shows it): depending on the heap
    layout glibc then aborts ("corrupted double-linked list", exit status -6) although every
    result is on disk. Python's own exit handlers still run (temporary folders, logging); only
    the interpreter's and the libraries' teardown is skipped.
    """
    import atexit
    import threading

    for thread in threading.enumerate():     # as Python's own shutdown: wait for non-daemon threads
        if thread is not threading.current_thread() and not thread.daemon:
            thread.join()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):    # closed, or a broken pipe
            pass
    atexit._run_exitfuncs()
    os._exit(code)


def entry() -> NoReturn:
    """The ``teleop`` program."""
    exit_now(main())


if __name__ == "__main__":
    entry()
