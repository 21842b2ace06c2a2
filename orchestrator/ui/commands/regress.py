"""``teleop regress``: the shipped scenarios against their baselines."""
from __future__ import annotations

from pathlib import Path
from typing import Any

from ...core.errors import TeleopError
from ..arguments import checked_kernel, kernel_arg, positive_seconds


def register(sub: Any) -> None:
    p = sub.add_parser("regress", help="run scenarios and compare them with their stored baselines")
    p.add_argument("scenarios", nargs="*", help="scenario files (default: the shipped regression scenarios)")
    p.add_argument("--baseline", type=Path, default=None, help="folder of baselines (default: the shipped ones)")
    p.add_argument("--out", type=Path, default=None, help="where the runs and report.json go "
                   "(default: results/regress)")
    p.add_argument("--update", action="store_true",
                   help="rewrite the baselines of the scenarios named (all shipped ones with --all)")
    p.add_argument("--all", action="store_true", help="with --update: rewrite every shipped baseline")
    kernel_arg(p)
    p.add_argument("--trial-timeout", type=positive_seconds, default=None, metavar="SECONDS",
                   help="a component call of a trial that does not return within SECONDS fails that scenario "
                        "(its process is killed; the others still run; default: 600)")
    p.set_defaults(func=_cmd_regress)


def _cmd_regress(args: Any) -> int:
    # The runs' whole chain loads here, not for ``teleop --help``.
    from ...apps.regress import DEFAULT_BASELINES, DEFAULT_SCENARIOS, TRIAL_TIMEOUT, format_table, passed, regress
    from ...formats.results import prepare_out_dir

    if args.update and not args.scenarios and not args.all:
        raise TeleopError("--update rewrites only the baselines you name: give scenario files, "
                          "or --all for every shipped one")
    kernel = checked_kernel(args)
    out = prepare_out_dir(args.out or Path("results") / "regress", force=True)     # a scratch folder, rewritten
    results = regress([Path(s) for s in args.scenarios] or DEFAULT_SCENARIOS, args.baseline or DEFAULT_BASELINES, out,
                      args.update, kernel, timeout=args.trial_timeout or TRIAL_TIMEOUT)
    print(format_table(results))
    print(f"report: {out / 'report.json'}")
    return 0 if passed(results) else 1
