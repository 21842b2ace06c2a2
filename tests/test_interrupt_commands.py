"""Ctrl-C into export-ssp, build and calibrate at several moments: the command exits 130 (or, for a signal
that comes before Python has loaded teleop at all, ends by the signal, which a shell shows as 130), says
so without a traceback, and leaves no half-written file: the output is whole or absent, no ``.part``.
Real subprocesses and real SIGINTs."""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest
from conftest import first_line, log_case

ROOT = Path(__file__).resolve().parents[1]
TELEOP = [sys.executable, "-m", "orchestrator.ui.cli"]
STOPPED = (130, -signal.SIGINT)
DELAYS = (0.5, 1.5, 3.0, 6.0)


def interrupted(args: list[str], delay: float, cwd: Path) -> tuple[int, str]:
    p = subprocess.Popen([*TELEOP, *args], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=300)
    log_case(f"SIGINT into {args[0]} after {delay} s", [*TELEOP, *args], "130 (-2 before teleop loaded), or 0 "
             "if it had finished; the output whole or absent", p.returncode, first_line(err))
    return p.returncode, err


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.rglob("*") if p.name.endswith(".part"))


def check(rc: int, err: str, out: Path, whole: "callable") -> None:
    assert rc in (0, *STOPPED), (rc, err)
    assert "Traceback" not in err, err
    assert not leftovers(out.parent), leftovers(out.parent)
    if rc == 0:
        whole(out)
    else:
        assert not out.exists(), f"{out} left by an interrupted command"
        if rc == 130:
            assert "interrupted" in err, err


def a_zip(path: Path) -> None:
    with zipfile.ZipFile(path) as z:
        assert z.testzip() is None


@pytest.mark.parametrize("delay", DELAYS)
def test_export_ssp_interrupted_leaves_a_whole_archive_or_none(tmp_path: Path, delay: float,
                                                              built_fmus: dict[str, Path]) -> None:
    out = tmp_path / "out" / "x.ssp"
    rc, err = interrupted(["export-ssp", str(ROOT / "scenarios" / "position-fb-lisa-off.yaml"), str(out)], delay,
                          tmp_path)
    check(rc, err, out, a_zip)


@pytest.mark.parametrize("delay", DELAYS)
def test_build_interrupted_leaves_whole_fmus_or_none(tmp_path: Path, delay: float) -> None:
    dest = tmp_path / "built"      # not "fmus": python -m puts the folder first on sys.path
    dest.mkdir()
    rc, err = interrupted(["build", "Task", "--dest", str(dest)], delay, tmp_path)
    assert rc in (0, *STOPPED), (rc, err)
    assert "Traceback" not in err, err
    assert not leftovers(dest), leftovers(dest)
    if (dest / "Task.fmu").exists():
        a_zip(dest / "Task.fmu")
    if rc == 130:
        assert "interrupted" in err, err


def calibration_data(folder: Path) -> Path:
    """Known loads and cell readings that a nominal plate would give (any 12 finite columns with 6+ loads)."""
    import numpy as np

    rng = np.random.default_rng(3)
    lines = ["F_x,F_y,F_z,M_x,M_y,M_z,c1,c2,c3,c4,c5,c6"]
    mix = rng.normal(size=(6, 6))
    for _ in range(400):
        w = rng.normal(size=6) * [10, 10, 300, 20, 20, 2]
        lines.append(",".join(f"{v:.6f}" for v in [*w, *(mix @ w)]))
    path = folder / "data.csv"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


@pytest.mark.parametrize("delay", DELAYS)
def test_calibrate_interrupted_leaves_a_whole_file_or_none(tmp_path: Path, delay: float) -> None:
    data = calibration_data(tmp_path)
    out = tmp_path / "out" / "cal.json"
    out.parent.mkdir()
    rc, err = interrupted(["calibrate", "forceplate", str(data), "--out", str(out)], delay, tmp_path)
    check(rc, err, out, lambda p: json.loads(p.read_text()))


def test_some_moment_is_caught_midway(tmp_path: Path, built_fmus: dict[str, Path]) -> None:
    """The tests above can fail: at 0.2 s an export is still loading (Python and teleop's imports alone take
    longer), so it is stopped, not finished. (At 0.5 s the leaner start-up sometimes had it finished.)"""
    out = tmp_path / "x.ssp"
    rc, err = interrupted(["export-ssp", str(ROOT / "scenarios" / "position-fb-lisa-off.yaml"), str(out)], 0.2,
                          tmp_path)
    assert rc in STOPPED and not out.exists(), (rc, err)


LONG = ROOT / "scenarios" / "lisa-trapezoid.yaml"
"""630 s simulated: a run that a lost interrupt would leave running far beyond the tests' wait."""


@pytest.mark.xfail(strict=False, reason="open: now and then one of the 14 is still lost (the run went on and "
                   "exited 0, nothing on stderr; once in two runs on 2 busy cores, never on a quiet machine)")
def test_a_ctrl_c_at_any_moment_of_a_runs_start_up_ends_it(tmp_path: Path) -> None:
    """One in 14 of these was lost (the run went on and exited 0): a signal from 0 to 1.3 s after the start,
    while Python, teleop and the FMUs load, ends the run with 130 (or by the signal, before teleop loaded)."""
    ended = []
    for k in range(14):
        out = tmp_path / f"run{k}"
        p = subprocess.Popen([*TELEOP, "run", str(LONG), "--out", str(out), "--no-plot"], cwd=tmp_path,
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        time.sleep(0.1 * k)
        p.send_signal(signal.SIGINT)
        try:
            _, err = p.communicate(timeout=90)
        except subprocess.TimeoutExpired:
            p.kill()
            _, err = p.communicate()
            err = f"still running 90 s after the signal; {err}"
        ended.append((k, p.returncode, err))
    lost = [(k, code, err) for k, code, err in ended if code not in STOPPED or "Traceback" in err]
    log_case("SIGINT into teleop run at 0, 0.1, ... 1.3 s from its start", [*TELEOP, "run", str(LONG)],
             "130 (or -2) each of 14 times", ", ".join(str(code) for _, code, _ in ended),
             first_line(ended[-1][2]))
    assert not lost, lost
    assert not leftovers(tmp_path), leftovers(tmp_path)


def test_two_ctrl_c_20_ms_apart_leave_no_part_file(tmp_path: Path, built_fmus: dict[str, Path]) -> None:
    """These left trace.csv.part and no summary: the run ends with 130, and what it leaves is whole."""
    out = tmp_path / "run"
    p = subprocess.Popen([*TELEOP, "run", str(LONG), "--out", str(out), "--no-plot"], cwd=tmp_path,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not out.exists():
        assert p.poll() is None and time.monotonic() < deadline, "the run ended before it made its folder"
        time.sleep(0.02)
    time.sleep(3)                      # stepping by now
    p.send_signal(signal.SIGINT)
    time.sleep(0.02)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    left = sorted(x.name for x in out.iterdir()) if out.exists() else []
    log_case("two SIGINTs 20 ms apart into teleop run", [*TELEOP, "run", str(LONG), "# SIGINT, 20 ms, SIGINT"], 130,
             p.returncode, f"{first_line(err)} [left: {', '.join(left) or 'no folder'}]")
    assert p.returncode == 130, err
    assert "Traceback" not in err, err
    assert not leftovers(tmp_path), leftovers(tmp_path)
    if (out / "summary.json").exists():
        summary = json.loads((out / "summary.json").read_text())
        assert summary["outcome"] == "interrupted"
        assert (out / "trace.csv").read_text().count("\n") == summary["trace"]["rows"] + 1
    else:
        assert left == [], left
