"""A run's result folder: trace.csv, summary.json, plot.png.

trace.csv: first column ``time`` (s), then one column per recorded variable
named ``component.variable``, one row per observation tick (200 Hz by
default). Floats are written with ``repr``: the shortest text that reads back
to the same double, so the same run gives the same bytes. Units are in
summary.json under ``units``.
"""
from __future__ import annotations

import json
import os
import platform
import sys
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from .observers import Recorder

PACKAGES = ("teleop-cosim", "fmpy", "pythonfmu", "numpy", "scipy", "matplotlib", "pyyaml", "pydantic")


def write_trace(path: Path, recorder: Recorder) -> None:
    tmp = path.with_name(path.name + ".part")
    with open(tmp, "w", encoding="ascii", newline="\n") as f:
        f.write(",".join(["time", *recorder.names]) + "\n")
        for i, t in enumerate(recorder.times):
            f.write(repr(t) + "," + ",".join(map(repr, recorder.row(i))) + "\n")
    os.replace(tmp, path)


def read_trace(path: Path) -> tuple[list[str], list[list[float]]]:
    """Header and rows of a trace.csv."""
    with open(path, encoding="ascii") as f:
        header = f.readline().strip().split(",")
        rows = [[float(x) for x in line.split(",")] for line in f if line.strip()]
    return header, rows


def package_versions() -> dict[str, str]:
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for name in PACKAGES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out


def write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_name(path.name + ".part")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=False, default=str) + "\n", encoding="utf-8")
    os.replace(tmp, path)
