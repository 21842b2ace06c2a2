"""The pre-registered sweep of the OFC pilot's uncertain parameters (docs/preregistration.md, "Sweep").

Runs the reduced study (scenarios/study-reduced-ofc.yaml) at the registered values and at each
registered range end, one parameter at a time, with ``teleop study`` as it is (the study file
format: a subject's ``pilot:`` fields set style fields), then collects every point's findings
table (report.md) into sweep-summary.md and sweep-summary.csv: per finding the verdict at each point
and whether it held at all of them.

    python bench/ofc_sweep.py [--out results/ofc-sweep] [--workers 2] [--only NAME ...]

A point already run (its report.md exists) is not run again; ``teleop study`` itself resumes a point
that was interrupted.
"""
from __future__ import annotations

import argparse
import csv
import re
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fmus.models.pilot import STYLES  # noqa: E402

REDUCED = ROOT / "scenarios" / "study-reduced-ofc.yaml"

# name -> (parameter, how): ("set", v) sets v for every subject; ("times", f) multiplies each
# subject's own value (its style's, or its file's); ("style", style, v) sets v for one style only.
POINTS: dict[str, tuple[str, tuple]] = {
    "base": ("", ()),
    "obs_time-lo": ("ofc_obs_time", ("set", 0.5)),
    "obs_time-hi": ("ofc_obs_time", ("set", 2.0)),
    "force_jnd-lo": ("ofc_force_jnd", ("set", 0.05)),
    "force_jnd-hi": ("ofc_force_jnd", ("set", 0.15)),
    "force_floor-lo": ("ofc_force_floor", ("set", 0.2)),
    "force_floor-hi": ("ofc_force_floor", ("set", 2.0)),
    "body_delay-lo": ("ofc_body_delay", ("set", 0.06)),
    "body_delay-hi": ("ofc_body_delay", ("set", 0.18)),
    "hgst_acuity-hi": ("ofc_acuity", ("style", "hgst", 0.75)),
    "w_time-lo": ("ofc_w_time", ("times", 0.5)),
    "w_time-hi": ("ofc_w_time", ("times", 2.0)),
    "brake_share-lo": ("ofc_brake_share", ("set", 0.3)),
    "brake_share-hi": ("ofc_brake_share", ("set", 0.8)),
    "w_dcm-lo": ("ofc_w_dcm", ("set", 1.0)),
    "w_dcm-hi": ("ofc_w_dcm", ("set", 10.0)),
    "period-1ms": ("ofc_period", ("set", 0.001)),
}
"""The registered points; 'period-1ms' is the rate check, not a range end."""


def study_text(name: str, out_dir: Path) -> str:
    data = yaml.safe_load(REDUCED.read_text())
    param, how = POINTS[name]
    rel = Path("..").joinpath(*[".."] * (len(out_dir.resolve().relative_to(ROOT).parts) - 1))
    data["scenario"] = str(rel / "scenarios" / "ofc" / "{test}-{mapping}-lisa-{lisa}.yaml")
    data["name"] = f"reduced-ofc-{name}"
    data["description"] = f"The reduced OFC study at the sweep point '{name}' (bench/ofc_sweep.py)."
    for subj in data["subjects"]:
        pilot = subj.setdefault("pilot", {})
        if not how:
            continue
        style_value = getattr(STYLES[subj["style"]], param)
        if how[0] == "set":
            pilot[param] = how[1]
        elif how[0] == "times":
            pilot[param] = float(pilot.get(param, style_value)) * how[1]
        elif how[0] == "style" and subj["style"] == how[1]:
            pilot[param] = how[2]
    return yaml.safe_dump(data, sort_keys=False)


FINDING = re.compile(r"^\|\s*(\d+)\s*\|(.*?)\|(.*?)\|\s*([a-z/]+)\s*\|(.*)\|\s*$")


def read_findings(report: Path) -> dict[int, tuple[str, str]]:
    out = {}
    for line in report.read_text().splitlines():
        m = FINDING.match(line)
        if m:
            out[int(m.group(1))] = (m.group(4).strip(), m.group(5).strip())
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "results" / "ofc-sweep"))
    parser.add_argument("--workers", default="2")
    parser.add_argument("--only", nargs="*", default=None)
    args = parser.parse_args()
    out = Path(args.out)
    names = args.only or list(POINTS)
    for name in names:
        d = out / name
        d.mkdir(parents=True, exist_ok=True)
        study = d / "study.yaml"
        study.write_text(study_text(name, d))
        if (d / "out" / "report.md").exists():
            continue
        print(f"--- {name}", flush=True)
        subprocess.run([sys.executable, "-m", "orchestrator.ui.cli", "study", str(study), "--out", str(d / "out"),
                        "--workers", args.workers, "--quiet"], check=True, cwd=ROOT)
    done = [n for n in POINTS if (out / n / "out" / "report.md").exists()]
    table = {n: read_findings(out / n / "out" / "report.md") for n in done}
    numbers = sorted({k for t in table.values() for k in t})
    with (out / "sweep-summary.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["point", "finding", "verdict", "numbers"])
        for n in done:
            for k in numbers:
                v, nums = table[n].get(k, ("-", ""))
                w.writerow([n, k, v, nums])
    range_points = [n for n in done if n != "period-1ms"]
    lines = ["# The OFC pilot's sweep: findings at every registered range end\n",
             f"Reduced study ({REDUCED.name}) at {len(range_points)} points"
             + (" and the 1 ms rate check" if "period-1ms" in done else "") + ".\n",
             "| finding | " + " | ".join(done) + " | yes at every range point |",
             "|---" * (len(done) + 2) + "|"]
    for k in numbers:
        verdicts = [table[n].get(k, ("-", ""))[0] for n in done]
        held = all(table[n].get(k, ("-",))[0] == "yes" for n in range_points)
        lines.append(f"| {k} | " + " | ".join(verdicts) + f" | {'yes' if held else 'no'} |")
    (out / "sweep-summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
