"""Shared fixtures: one FMU cache per test session, built once from the working tree."""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Sequence

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
TEST_FMUS = ROOT / "tests" / "fmus"
"""The test FMUs of tests/fmus/ (testfmus.py); no package there on purpose (it would hide ``fmus``)."""
sys.path.insert(0, str(TEST_FMUS))


def built_test_fmu(name: str, dest: Path) -> Path:
    """A test FMU of tests/fmus/ built into ``dest`` once; a skip saying why when this machine cannot build it."""
    import testfmus

    path = dest / f"{name}.fmu"
    if path.exists():
        return path
    try:
        return testfmus.build(name, dest)
    except testfmus.CannotBuild as e:
        pytest.skip(str(e))


@pytest.fixture(scope="session", autouse=True)
def fmu_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Build into a fresh cache so the tests see the FMUs of these very sources."""
    path = tmp_path_factory.mktemp("fmu-cache")
    os.environ["TELEOP_FMU_CACHE"] = str(path)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    return path


@pytest.fixture(scope="session")
def built_fmus(fmu_cache: Path) -> dict[str, Path]:
    from fmus.build import ensure_fmus

    return ensure_fmus()


def check_completed(summary: dict, trace: Path, countdown: float = 3.0, hold: float = 3.0,
                    half_width: float = 0.25) -> None:
    """What 'completed' means, read back from the trace: the run stopped at the first observation after the
    Task's completion tick, the completion time counts from the end of the countdown, and the robot's CoM
    was inside the target (task.target_x +- half_width) for the ``hold`` seconds before it."""
    assert summary["outcome"] == "completed", summary.get("error") or summary["outcome"]
    header, *rows = trace.read_text().splitlines()
    names = header.split(",")
    col = {n: names.index(n) for n in ("time", "robot.x", "task.target_x", "task.hold_time")}
    table = [[float(v) for v in row.split(",")] for row in rows]
    end = table[-1][col["time"]]
    done = summary["completion_time"] + countdown          # simulated time of the completion tick
    observe = summary["trace"]["rate_hz"] ** -1
    assert done <= end + 1e-9 < done + observe, (done, end)
    assert table[-1][col["task.hold_time"]] == pytest.approx(hold, abs=1e-9)
    held = [r for r in table if done - hold + 1e-6 <= r[col["time"]] <= done + 1e-9]
    assert len(held) >= int(hold * summary["trace"]["rate_hz"]) - 1
    assert all(abs(r[col["robot.x"]] - r[col["task.target_x"]]) <= half_width + 1e-12 for r in held)


SPREAD = {"test_random_targets.py"}
"""Modules of independent tests that pytest-xdist may spread over its processes; the tests of any other
module stay in one process together (their module-scoped fixtures run once)."""


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if item.path.name not in SPREAD:
            item.add_marker(pytest.mark.xdist_group(item.path.stem))


def study_command(study: Path, out: Path, *extra: str) -> list[str]:
    """``teleop study`` as a subprocess command line, quiet."""
    return [sys.executable, "-m", "orchestrator.ui.cli", "study", str(study), "--out", str(out), "--quiet", *extra]


def kill_study_when(cmd: list[str], ready: Callable[[], bool], timeout: float = 300.0) -> None:
    """Run the study ``cmd`` in a session of its own and SIGKILL the session (the command and its pool
    workers) as soon as ``ready()``: a crash at a chosen moment, for the resume tests."""
    proc = subprocess.Popen(cmd, cwd=ROOT, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + timeout
        while not ready():
            assert proc.poll() is None, "the study ended before it could be killed"
            assert time.monotonic() < deadline, f"the study was not ready to be killed after {timeout:.0f} s"
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


CASE_TABLE_ENV = "TELEOP_CASE_TABLE"
"""A file that each hostile case appends its row to (bench/hostile_cases.py sets it; unset: nothing is written)."""
_TEMP = re.compile(r"/tmp/pytest-of-[^/\s]+/pytest-\d+/(?:popen-gw\d+/)?[^/\s]+/")


def _cell(text: object, width: int) -> str:
    """One cell of the table: one line, no tab, the test's temporary folders as $TMP, at most ``width`` chars."""
    text = _TEMP.sub("$TMP/", str(text).replace(sys.executable, "python")).replace(str(ROOT) + "/", "")
    text = " ".join(text.split())
    return text if len(text) <= width else text[: width - 3] + "..."


def log_case(name: str, argv: Sequence[str] | str, expected: int | str, observed: int | str,
             first_line: str) -> None:
    """One row of the hostile-case table: the case, the command (``teleop ...``), the exit code expected and
    observed (or, for a case that is no command's exit, what was expected and observed, in words) and the
    first line of the message. Called before the test's assertions, so a case that fails has its row too."""
    path = os.environ.get(CASE_TABLE_ENV)
    if not path:
        return
    if not isinstance(argv, str):
        argv = list(argv)
        if argv[:3] == [sys.executable, "-m", "orchestrator.ui.cli"]:
            argv = argv[3:]
        argv = " ".join(argv if argv[:1] == ["teleop"] else ["teleop", *argv])
    test = os.environ.get("PYTEST_CURRENT_TEST", "").rsplit(" ", 1)[0]
    row = [_cell(name, 90), _cell(argv, 110), _cell(expected, 200), _cell(observed, 200), _cell(first_line, 180),
           test]
    with open(path, "a", encoding="utf-8") as f:           # one write per row: rows of xdist's processes stay whole
        f.write("\t".join(row) + "\n")


def first_line(stderr: str) -> str:
    """The message's first line (the first that starts "teleop ", else the first after argparse's usage lines),
    with the first problem of a list of them."""
    lines = [line for line in stderr.splitlines() if line.strip()]
    while lines and (lines[0].startswith("usage:") or lines[0].startswith(" ")):
        lines.pop(0)
    told = [i for i, line in enumerate(lines) if line.startswith("teleop ")]
    lines = lines[told[0]:] if told else lines
    if len(lines) > 1 and re.search(r"\d+ problems? in ", lines[0]):
        return f"{lines[0]} {lines[1].strip()}"
    return lines[0] if lines else ""


def native_hidden(tmp_path: Path) -> Path:
    """A folder whose sitecustomize.py makes importing the native kernel fail, as on a machine without a C
    compiler: put it first on a child process's PYTHONPATH."""
    hide = tmp_path / "hide"
    hide.mkdir()
    (hide / "sitecustomize.py").write_text(
        "import sys\n"
        "class _NoNative:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'orchestrator.engine.kernel._native':\n"
        "            raise ImportError('hidden for the test')\n"
        "sys.meta_path.insert(0, _NoNative())\n")
    return hide
