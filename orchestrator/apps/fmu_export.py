"""Which pythonfmu export library the FMUs of a run carry: summary.json's ``fmu_export``, as ``kernel`` says
which stepping kernel ran.

``teleop build`` (fmus/export_library.py) puts into each FMU either pythonfmu's export library built from its
sources with teleop's patches or the released binary, and says which in the FMU's
``documentation/pythonfmu-export.txt`` (first line: ``built (patched 0.7.0)`` or ``released 0.7.0``). This reads
that line from each FMU of the run: one label when all say the same, a label per component when they differ,
None when no FMU of the run was built by ``teleop build``.
"""
from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any

MARKER = "documentation/pythonfmu-export.txt"

_labels: dict[str, str | None] = {}
"""sha256 of an FMU file -> its label: read once per process (the content decides it)."""


def fmu_export(components: dict[str, Any]) -> str | dict[str, str] | None:
    labels = {}
    for name, component in components.items():
        sha, path = component.identity().get("sha256"), getattr(component, "path", None)
        if sha is None or path is None:
            continue
        if sha not in _labels:
            _labels[sha] = _label(Path(path))
        if _labels[sha] is not None:
            labels[name] = _labels[sha]
    kinds = set(labels.values())
    if not kinds:
        return None
    return kinds.pop() if len(kinds) == 1 else labels


def _label(path: Path) -> str | None:
    try:
        with zipfile.ZipFile(path) as z:
            if MARKER not in z.namelist():
                return None
            text = z.read(MARKER).decode("utf-8", "replace")
    except (OSError, zipfile.BadZipFile):
        return None
    return text.splitlines()[0].strip() if text.strip() else None
