"""Every FMU passes fmu-manipulation-toolbox's checker and documents every variable on its page.

(fmpy's validation: tests/test_fmus.py.)
"""
from __future__ import annotations

import html
import subprocess
import sys
import zipfile
from html.parser import HTMLParser
from pathlib import Path

import pytest

from fmus import FMU_MODULES

pytestmark = pytest.mark.integration


@pytest.mark.parametrize("name", list(FMU_MODULES))
def test_fmu_manipulation_toolbox_checker(name: str, built_fmus: dict[str, Path]) -> None:
    """``fmutool -check``: the FMI 2 XSD and the semantic rules the XSD cannot express; exit 0 = no error."""
    tool = Path(sys.executable).with_name("fmutool")
    proc = subprocess.run([str(tool), "-input", str(built_fmus[name]), "-check"], capture_output=True, text=True)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out
    assert "compliant with FMI-2.0" in out and "No semantic error" in out
    assert "ERROR" not in out


class _Table(HTMLParser):
    """Rows of the first table: a list of cell texts per row."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[list[str]] = []
        self._cell: list[str] | None = None

    def handle_starttag(self, tag: str, attrs) -> None:
        if tag == "tr":
            self.rows.append([])
        elif tag in ("td", "th"):
            self._cell = []

    def handle_endtag(self, tag: str) -> None:
        if tag in ("td", "th") and self._cell is not None:
            self.rows[-1].append("".join(self._cell).strip())
            self._cell = None

    def handle_data(self, data: str) -> None:
        if self._cell is not None:
            self._cell.append(data)


@pytest.mark.parametrize("name", list(FMU_MODULES))
def test_every_fmu_documents_every_variable(name: str, built_fmus: dict[str, Path]) -> None:
    from fmpy import read_model_description

    md = read_model_description(str(built_fmus[name]))
    with zipfile.ZipFile(built_fmus[name]) as z:
        page = z.read("documentation/index.html").decode("utf-8")
    table = _Table()
    table.feed(page)
    header, *rows = table.rows
    assert header == ["name", "causality", "type", "unit", "start", "description"]
    documented = {row[0]: dict(zip(header, row)) for row in rows}
    assert list(documented) == [v.name for v in md.modelVariables]
    for v in md.modelVariables:
        doc = documented[v.name]
        assert v.description and doc["description"] == v.description, v.name
        assert (doc["causality"], doc["type"], doc["unit"]) == (v.causality, v.type, v.unit or ""), v.name
        if v.causality in ("parameter", "input"):
            assert v.start is not None and _same_start(doc["start"], v.start), v.name
    assert md.description and md.description in html.unescape(" ".join(page.split()))
    assert "teleop fmu-env" in page


def _same_start(shown: str, start: str) -> bool:
    """The page shows Python's text of a start value; the model description XML's."""
    if shown in ("True", "False"):
        return (shown == "True") == (start == "true")
    try:
        return float(shown) == float(start)
    except ValueError:
        return shown == start
