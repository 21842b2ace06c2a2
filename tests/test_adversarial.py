"""Adversarial cases: limits set to anything, interrupts, forged and malformed packets, result
folders that cannot take a result, files from strangers, faults. Each case asserts the exit code, the
message naming the place, no traceback, and that nothing is lost.

Generated where it fits: hypothesis draws the values of limits and commands, mutations of a scenario
and of an exported SSP, and datagrams sent to a real emulator process on loopback.

Every case is counted: with TELEOP_ADVERSARIAL_LOG=FILE each appends one line (class, case, clean).
"""
from __future__ import annotations

import io
import json
import math
import os
import select
import signal
import socket
import subprocess
import sys
import time
import zipfile
from collections.abc import Callable
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fmus.models.lisa import LisaDrive, current_command
from hardware import protocol as P
from hardware.adapter import ForceLimiter
from orchestrator.core.errors import TeleopError
from orchestrator.formats.results import OutputError, write_result
from orchestrator.engine.interrupt import Interrupted, InterruptStop
from orchestrator.engine.observers import Recorder
from conftest import first_line, log_case
from test_hil import free_udp_ports

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
BASE = SCENARIOS / "position-fb-lisa-off.yaml"
TELEOP = [sys.executable, "-m", "orchestrator.ui.cli"]
KEY_HEX = "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff"
KEY = bytes.fromhex(KEY_HEX)


def record(kind: str, case: str, clean: bool = True) -> None:
    log = os.environ.get("TELEOP_ADVERSARIAL_LOG")
    if log:
        with open(log, "a", encoding="utf-8") as f:
            f.write(json.dumps({"class": kind, "case": case, "clean": clean}) + "\n")


def teleop(*args: str, cwd: Path | None = None, env: dict | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([*TELEOP, *args], capture_output=True, text=True, cwd=cwd, timeout=timeout,
                          env={**os.environ, "TELEOP_LINK_KEY": KEY_HEX, **(env or {})})


def clean_refusal(proc: subprocess.CompletedProcess, code: int, *places: str) -> None:
    """The exit code, every place named in the message, and no traceback."""
    out = proc.stdout + proc.stderr
    assert proc.returncode == code, out
    assert "Traceback" not in out, out
    for place in places:
        assert place in out, (place, out)


def in_process(argv: list[str], capsys) -> tuple[int, str]:
    from orchestrator.ui.cli import main

    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out + captured.err


# --- 1. every limit safe whatever it is set to --------------------------------------------------------
ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True)


@settings(max_examples=300, deadline=None)
@given(limit=ANY_FLOAT, rate=ANY_FLOAT, dt=ANY_FLOAT, forces=st.lists(ANY_FLOAT, min_size=1, max_size=30))
def test_the_force_limiter_never_lets_more_than_100_N_through(limit, rate, dt, forces):
    """Within the limit (its magnitude, at most 100 N), changing by at most the rate (its magnitude, at most
    5000 N/s) times the step (a step that is not in (0, 1] s: 1 ms), and going all the way to the wanted
    force (0 for NaN) when that is within one step's change."""
    lim = ForceLimiter(dt, limit, rate)
    cap = abs(limit) if abs(limit) <= 100.0 else 100.0
    step = dt if 0.0 < dt <= 1.0 else 1e-3
    max_change = (abs(rate) if abs(rate) <= 5000.0 else 5000.0) * step
    last = 0.0
    for f in forces:
        out = lim(f)
        assert -100.0 <= out <= 100.0 and abs(out) <= cap
        assert abs(out - last) <= max_change * (1 + 1e-12), (out, last, max_change)
        wanted = 0.0 if f != f else max(-cap, min(cap, f))
        if abs(wanted - last) <= max_change:      # (to the rounding of last +- max_change)
            assert math.isclose(out, wanted, rel_tol=1e-12, abs_tol=1e-12 * (abs(last) + max_change)), (out, wanted)
        last = out
    record("limits", "ForceLimiter")


def test_the_force_limiter_ramps_a_step_at_its_rate():
    lim = ForceLimiter(1e-3, 100.0, 5000.0)
    assert [lim(1e9) for _ in range(4)] == [5.0, 10.0, 15.0, 20.0]
    assert lim(math.nan) == 15.0 and lim(-1e9) == 10.0
    record("limits", "ForceLimiter rate")


@settings(max_examples=300, deadline=None)
@given(force_limit=ANY_FLOAT, current_limit=ANY_FLOAT, force_per_amp=ANY_FLOAT,
       commands=st.lists(ANY_FLOAT, min_size=1, max_size=20))
def test_the_lisa_model_never_commands_more_than_35_A_or_delivers_more_than_100_N(force_limit, current_limit,
                                                                                   force_per_amp, commands):
    drive = LisaDrive(1e-3, force_per_amp=force_per_amp, plant_force_per_amp=2.8, current_limit=current_limit,
                      force_limit=force_limit, rise_time=0.008, zeta=0.5, inertia=1.3, viscous=5.0, coulomb=4.5,
                      coulomb_velocity=0.02, counts_per_rev=8192, transmission=1000 / 26, loadcell_noise=0.0, seed=1)
    for c in commands:
        drive.step(c, 0.0)
        assert -35.0 <= drive.current <= 35.0
        assert -100.0 <= drive.actuator_force <= 100.0
    record("limits", "LisaDrive")


def test_finite_values_keep_their_numbers():
    """A NaN-safe clamp gives the same numbers on finite values (the regression baselines hold)."""
    assert current_command(50.0, 100 / 35, 35.0) == 50.0 / (100 / 35)
    assert current_command(1e9, 100 / 35, 35.0) == 35.0 and current_command(math.nan, 100 / 35, 35.0) == 0.0
    record("limits", "finite values unchanged")


LIMIT_PARAMETERS = ["lisa.force_limit", "lisa.current_limit", "lisa.rise_time", "human_mass", "human_height",
                    "robot.mass", "force_max", "task.width", "forceplate.fz_min", "cop_tau",
                    "lisa.force_offset", "k_hmi_scale"]
BAD_VALUES = [".nan", ".inf", "-.inf", "-1.0", "0", "1e300", "-1e300"]


@settings(max_examples=90, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(name=st.sampled_from(LIMIT_PARAMETERS), value=st.sampled_from(BAD_VALUES))
def test_a_parameter_out_of_range_is_refused_at_check_time_with_its_place(name, value, capsys):
    code, out = in_process(["check", str(BASE), "--set", f"{name}={value}"], capsys)
    if (name, value) in (("forceplate.fz_min", "0"), ("force_max", "0"), ("lisa.force_limit", "0"),
                         ("lisa.current_limit", "0"), ("lisa.force_offset", "0"), ("lisa.force_offset", "-1.0"),
                         ("k_hmi_scale", "0")):
        assert code == 0, out                     # within range: 0 N is a valid threshold or limit
    else:
        assert code == 2, out
        assert f"--set {name}={value}" in out and ("finite" in out or "range" in out), out
    assert "Traceback" not in out
    record("limits", f"--set {name}={value}")


@pytest.mark.parametrize("text,where", [
    ("step: 1.0e-9\n", "step"), ("stop_time: .inf\n", "stop_time"), ("step: .nan\n", "step"),
    ("stop_time: 1.0e12\n", "macro steps"), ("stop: [{when: task.done, outcome: completed, after: .nan}]\n", "after"),
])
def test_times_that_would_hang_or_crash_are_refused(tmp_path, capsys, text, where):
    path = tmp_path / "s.yaml"
    path.write_text(f"extends: {BASE}\n{text}")
    code, out = in_process(["check", str(path)], capsys)
    assert code == 2 and where in out and "Traceback" not in out, out
    record("limits", text.strip())


# --- 2. one interrupt behaviour ------------------------------------------------------------------------
LONG = SCENARIOS / "lisa-trapezoid.yaml"     # 630 s simulated: still running when the signal comes


def _signalled(cmd: list[str], sig: int, after: float, cwd: Path,
               ready: Callable[[], bool] | None = None) -> subprocess.CompletedProcess:
    """``cmd`` signalled ``after`` seconds after its start, or after ``ready()`` (waited for up to 120 s)."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=cwd,
                            env={**os.environ, "TELEOP_LINK_KEY": KEY_HEX})
    deadline = time.monotonic() + 120
    while ready is not None and not ready() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    time.sleep(after)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=300)
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)


AT_ONCE_LOST = pytest.mark.xfail(strict=False, reason=(
    "known open: a signal at once after the run made its folder ended the process by the signal (exit -2, "
    "after 'teleop run: interrupted') in 2 of 3 full-suite runs on a loaded 2-core machine, never alone (6 of 6 "
    "exit 130); the same fault as the start-up Ctrl-C case of docs/hostile-cases.md"))


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize("after", [pytest.param(0.0, marks=AT_ONCE_LOST), 2.5])
def test_run_interrupted_keeps_the_trace_marked_and_exits_130(built_fmus, tmp_path, sig, after):
    """Signalled once the run made its folder (its handlers are in place by then; a signal during the
    interpreter's own start-up is Python's, not ours): at once (building) or 2.5 s later (stepping)."""
    out = tmp_path / "run"
    proc = _signalled([*TELEOP, "run", str(LONG), "--out", str(out), "--no-plot"], sig, after, tmp_path,
                      ready=out.exists)
    log_case(f"{signal.Signals(sig).name} into teleop run {after} s after its folder was made", proc.args, 130,
             proc.returncode, first_line(proc.stderr))
    clean_refusal(proc, 130, "interrupted")
    assert "component" not in proc.stderr             # no component blamed
    if (out / "summary.json").exists():               # past the start: the trace so far, marked
        summary = json.loads((out / "summary.json").read_text())
        assert summary["outcome"] == "interrupted" and summary["error"] is None
        assert (out / "trace.csv").read_text().count("\n") == summary["trace"]["rows"] + 1
    record("interrupts", f"run {signal.Signals(sig).name} {after} s after its folder was made")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_the_trial_never_handled_stops_the_command(sig):
    """A signal that comes after the last observation tick (while the results are written) is not lost:
    the trial's block ends in Interrupted; one the trial marked in its result ends it quietly."""
    before = signal.getsignal(sig)
    with pytest.raises(Interrupted, match=rf"interrupted \({signal.Signals(sig).name}\) as the trial ended"):
        with InterruptStop() as stop:
            os.kill(os.getpid(), sig)
            assert stop.requested == signal.Signals(sig).name
    with InterruptStop() as stop:
        os.kill(os.getpid(), sig)
        stop.handled = True
    assert signal.getsignal(sig) == before      # the previous handlers are back
    record("interrupts", f"{signal.Signals(sig).name} while the results are written: the command stops")


@pytest.mark.integration
def test_a_run_killed_outright_leaves_nothing_in_the_temp_folder(built_fmus, tmp_path):
    """SIGKILL runs no clean-up: the FMUs are unpacked once per content into the FMU cache (whole folders,
    renamed into place), never into a temporary folder of the process's own."""
    tmp, out = tmp_path / "tmp", tmp_path / "run"
    tmp.mkdir()
    proc = subprocess.Popen([*TELEOP, "run", str(LONG), "--out", str(out), "--no-plot"],
                            env={**os.environ, "TMPDIR": str(tmp)}, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    unpacked = Path(os.environ["TELEOP_FMU_CACHE"]) / "unpacked"
    deadline = time.monotonic() + 120
    while not (unpacked.is_dir() and len([p for p in unpacked.iterdir() if not p.name.startswith(".")]) >= 2):
        assert proc.poll() is None and time.monotonic() < deadline, "the run ended before it could be killed"
        time.sleep(0.05)
    time.sleep(0.5)                          # stepping by now
    proc.kill()
    proc.wait()
    assert list(tmp.iterdir()) == []
    record("faults", "run killed with SIGKILL: no unpacked FMUs left behind")


@pytest.mark.slow
@pytest.mark.parametrize("workers", ["1", "2"])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_study_interrupted_stores_no_interrupted_trial_and_resumes(built_fmus, tmp_path, workers, sig):
    out = tmp_path / "study"
    # Signalled once two trials are stored, i.e. mid-study (the 20 trials can take under 10 s with the
    # native kernel on an idle machine: a fixed delay from the start could come after the last).
    proc = _signalled([*TELEOP, "study", str(SCENARIOS / "study-smoke.yaml"), "--out", str(out), "--quiet",
                       "--workers", workers], sig, 0.0, tmp_path,
                      ready=lambda: len(list((out / "trials").glob("*.json"))) >= 2)
    clean_refusal(proc, 130, "interrupted", "resume")
    for path in (out / "trials").glob("*.json"):
        record_ = json.loads(path.read_text())
        assert record_["summary"]["outcome"] != "interrupted"
    record("interrupts", f"study --workers {workers} {signal.Signals(sig).name}")


@pytest.mark.slow
def test_regress_interrupted_compares_nothing_and_exits_130(built_fmus, tmp_path):
    # Early in the second scenario's run (eight trials take a few seconds with the native kernel: a fixed
    # delay from the start could come after the last).
    proc = _signalled([*TELEOP, "regress", "--out", str(tmp_path / "r")], signal.SIGINT, 0.2, tmp_path,
                      ready=lambda: (tmp_path / "r" / "position-fb-lisa-off").exists())
    clean_refusal(proc, 130, "interrupted")
    assert not (tmp_path / "r" / "report.json").exists()
    record("interrupts", "regress SIGINT")


# --- 3. the device link: crafted packets against a real emulator on loopback -------------------------------
@pytest.fixture(scope="module")
def emulator():
    port, feed, plate = free_udp_ports(3)
    proc = subprocess.Popen([*TELEOP, "emulate", "lisa", "--port", str(port), "--feed", f"127.0.0.1:{feed}",
                             "--plate", f"127.0.0.1:{plate}"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env={**os.environ, "TELEOP_LINK_KEY": KEY_HEX})
    assert json.loads(proc.stdout.readline())["event"] == "listening"
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(2.0)
    yield proc, sock, ("127.0.0.1", port)
    sock.close()
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=20)
    assert proc.returncode == 130 and "Traceback" not in err, err     # the emulator survived every case
    record("link", "emulator alive after all cases, SIGTERM -> 130")


def _open(config: dict, session: int, key: bytes = KEY) -> bytes:
    return P.encode_json(P.OPEN, P.LISA, 0, session, 1, config, key)


def _answer(sock: socket.socket) -> P.Packet | None:
    try:
        return P.decode(sock.recvfrom(P.MAX_PACKET)[0])
    except socket.timeout:
        return None


def _config(**changes) -> dict:
    config = {"protocol": P.VERSION, "device": "lisa", "step": 0.001, "nonce": P.new_nonce(), "parameters": {}}
    config.update(changes)
    return config


@pytest.mark.parametrize("changes,field", [
    ({"step": 0}, "step"), ({"step": -1.0}, "step"), ({"step": 1e9}, "step"), ({"step": "fast"}, "step"),
    ({"step": None}, "step"), ({"protocol": 1}, "protocol"), ({"device": "forceplate"}, "device"),
    ({"nonce": "00"}, "nonce"), ({"parameters": []}, "parameters"),
    ({"parameters": {"force_limit": 1e9}}, "force_limit"), ({"parameters": {"force_limit": -50.0}}, "force_limit"),
    ({"parameters": {"rise_time": 0.0}}, "rise_time"), ({"parameters": {"no_such": 1.0}}, "no_such"),
    ({"parameters": {"inertia": "heavy"}}, "inertia"),
])
def test_an_open_with_a_bad_configuration_is_refused_naming_the_field(emulator, changes, field):
    _, sock, address = emulator
    session = int.from_bytes(os.urandom(4), "little") | 1
    sock.sendto(_open(_config(**changes), session), address)
    pkt = _answer(sock)
    assert pkt is not None and pkt.kind == P.REFUSED and P.authentic(pkt, KEY)
    assert field in pkt.json()["reason"], pkt.json()
    record("link", f"OPEN {changes}")


def test_non_finite_json_numbers_in_open_are_refused(emulator):
    _, sock, address = emulator
    for text in ("NaN", "Infinity", "-Infinity"):
        body = json.dumps(_config()).replace('"step": 0.001', f'"step": {text}').encode()
        sock.sendto(P.encode(P.OPEN, P.LISA, 0, 77, 1, body, KEY), address)
        pkt = _answer(sock)
        assert pkt is not None and pkt.kind == P.REFUSED and "step" in pkt.json()["reason"]
        record("link", f"OPEN step {text}")


def test_an_open_with_the_wrong_key_gets_no_answer(emulator):
    _, sock, address = emulator
    sock.sendto(_open(_config(), 99, key=b"x" * 32), address)
    assert _answer(sock) is None
    record("link", "OPEN with a wrong key")


def test_a_replayed_open_is_refused(emulator):
    _, sock, address = emulator
    config = _config()
    sock.sendto(_open(config, 5), address)
    first = _answer(sock)
    assert first is not None and first.kind == P.OPENED
    sock.sendto(P.encode_json(P.CLOSE, P.LISA, P.SAFE, 5, 2, {"reason": "done"},
                              P.session_key(KEY, config["nonce"], first.json()["nonce"], 5)), address)
    time.sleep(0.05)
    sock.sendto(_open(config, 5), address)        # the same bytes again
    again = _answer(sock)
    log_case("an OPEN replayed to the lisa emulator after its session closed", "teleop emulate lisa",
             "REFUSED (replay)", P.KIND_NAMES.get(again.kind, str(again.kind)) if again else "no answer",
             again.json().get("reason", "") if again else "")
    assert again is not None and again.kind == P.REFUSED and "replay" in again.json()["reason"]
    record("link", "replayed OPEN")


def _events(proc: subprocess.Popen, wait: float) -> list[dict]:
    """The events the emulator printed since the last call (waiting up to ``wait`` s for the first)."""
    fd, chunks = proc.stdout.fileno(), b""
    while select.select([fd], [], [], wait)[0]:
        chunk = os.read(fd, 1 << 16)
        if not chunk:
            break
        chunks += chunk
        wait = 0.05
    return [json.loads(line) for line in chunks.decode().splitlines() if line.strip()]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.binary(min_size=0, max_size=200), kind=st.sampled_from(sorted(P.KIND_NAMES)))
def test_random_and_forged_datagrams_are_dropped(emulator, data, kind):
    """Garbage, a well-formed packet of any kind with a forged tag, and a forged OPEN that would be a valid
    one: the emulator answers none of them and opens nothing (a session it opened would answer OPENED and
    print its open event; a refused OPEN would answer REFUSED)."""
    proc, sock, address = emulator
    _events(proc, 0.0)
    sock.sendto(data, address)                                              # garbage
    sock.sendto(P.encode(kind, P.LISA, 0, 5, 3, data[:64], b"y" * 32), address)   # well formed, forged tag
    sock.sendto(_open(_config(), 6, key=b"y" * 32), address)                      # a valid OPEN, forged tag
    assert _answer_within(sock, 0.03) is None
    assert _events(proc, 0.0) == [] and proc.poll() is None
    record("link", "random and forged datagrams")


def _answer_within(sock: socket.socket, seconds: float) -> P.Packet | None:
    sock.settimeout(seconds)
    try:
        return _answer(sock)
    finally:
        sock.settimeout(2.0)


def test_a_session_commanded_1000_N_or_nan_applies_at_most_100_N_and_forged_commands_do_nothing(emulator):
    proc, sock, address = emulator
    config, session = _config(parameters={"force_limit": 100.0}), 4242
    sock.sendto(_open(config, session), address)
    opened = _answer(sock)
    assert opened is not None and opened.kind == P.OPENED
    skey = P.session_key(KEY, config["nonce"], opened.json()["nonce"], session)
    assert P.authentic(opened, skey)
    _events(proc, 0.0)
    forces = []
    for seq, cmd in enumerate([1e9, math.nan, -1e9, 1000.0] * 25, start=2):
        sock.sendto(P.encode_floats(P.COMMAND, P.LISA, 0, session, seq, [cmd], skey), address)
        # a command forged (another key), and one far ahead of the sequence window: 1e12 N, which no genuine
        # command asks for, so the session's largest command received says whether either was taken
        sock.sendto(P.encode_floats(P.COMMAND, P.LISA, 0, session, seq + 1000, [-1e12], b"z" * 32), address)
        sock.sendto(P.encode_floats(P.COMMAND, P.LISA, 0, session, seq + P.SEQ_WINDOW + 10, [1e12], skey), address)
        time.sleep(0.002)
        while True:
            pkt = _answer_nowait(sock)
            if pkt is None:
                break
            if pkt.kind == P.STATUS and P.authentic(pkt, skey):
                forces.append(pkt.floats()[4])         # actuator_force
    assert forces and all(-100.0 <= f <= 100.0 for f in forces), forces[-5:]
    sock.sendto(P.encode_json(P.CLOSE, P.LISA, P.SAFE, session, 500, {"reason": "done"}, skey), address)
    closed = [e for e in _events(proc, 2.0) if e["event"] == "closed"]
    assert len(closed) == 1 and closed[0]["reason"] == "host closed the session", closed
    stats = closed[0]
    assert stats["max_force_cmd_received"] == 1e9 and stats["max_force_cmd_applied"] == 100.0, stats
    assert stats["rejected"]["reasons"].get("window", 0) >= 100 and stats["rejected"]["reasons"]["COMMAND"] >= 100
    record("link", "1e9 N, NaN, -1e9 N commands; forged and out-of-window commands not taken")


def _answer_nowait(sock: socket.socket) -> P.Packet | None:
    sock.setblocking(False)
    try:
        return P.decode(sock.recvfrom(P.MAX_PACKET)[0])
    except (BlockingIOError, P.ProtocolError):
        return None
    finally:
        sock.settimeout(2.0)


def test_a_link_key_readable_by_others_or_too_short_is_refused(tmp_path, monkeypatch):
    key = tmp_path / "link.key"
    key.write_text(KEY_HEX)
    key.chmod(0o644)
    monkeypatch.delenv(P.KEY_ENV, raising=False)
    monkeypatch.setenv(P.KEY_FILE_ENV, str(key))
    with pytest.raises(P.LinkKeyError, match="chmod 600"):
        P.link_key(True)
    key.chmod(0o600)
    assert P.link_key(False) == KEY
    key.write_text("abcd")
    with pytest.raises(P.LinkKeyError, match="at least"):
        P.link_key(True)
    monkeypatch.setenv(P.KEY_FILE_ENV, str(tmp_path / "missing.key"))
    with pytest.raises(P.LinkKeyError, match="copy the host's key"):
        P.link_key(False)
    record("link", "key file checks")


# --- 4. results never lost or mixed ------------------------------------------------------------------------
@pytest.mark.integration
def test_out_folders_that_cannot_take_a_result_are_refused_before_the_run(built_fmus, tmp_path):
    a_file = tmp_path / "file"
    a_file.write_text("keep me")
    for out, says in ((a_file, "not a folder"), (a_file / "under", "cannot write"),
                      (Path("/proc/version/x"), "cannot write")):
        proc = teleop("run", str(BASE), "--out", str(out), "--no-plot")
        clean_refusal(proc, 2, str(out), says)
        record("results", f"--out {says}")
    assert a_file.read_text() == "keep me"
    good = tmp_path / "good"
    assert teleop("run", str(BASE), "--out", str(good), "--no-plot").returncode == 0
    before = (good / "trace.csv").read_bytes()
    proc = teleop("run", str(BASE), "--out", str(good), "--no-plot", "--set", "robot.x0=1.0")
    clean_refusal(proc, 2, str(good), "--force")
    assert (good / "trace.csv").read_bytes() == before
    record("results", "earlier result refused")
    assert teleop("run", str(BASE), "--out", str(good), "--no-plot", "--force").returncode == 0
    record("results", "--force replaces")
    for _ in range(2):                                        # the default goes beside an earlier result
        assert teleop("run", str(BASE), "--no-plot", cwd=tmp_path).returncode == 0
    assert (tmp_path / "results" / "position-fb-lisa-off-2" / "trace.csv").exists()
    record("results", "default out beside an earlier result")


def test_a_write_that_fails_keeps_the_result_elsewhere_and_says_where(tmp_path):
    rec = Recorder([])
    rec.times = [0.0, 0.005]
    blocked = tmp_path / "file"
    blocked.write_text("")
    with pytest.raises(OutputError) as e:
        write_result(blocked / "out", rec, {"outcome": "completed"})
    assert e.value.exit_code == 1 and "kept in" in str(e.value)
    kept = Path(str(e.value).split("kept in ")[1])
    assert json.loads((kept / "summary.json").read_text()) == {"outcome": "completed"}
    assert (kept / "trace.csv").read_text() == "time\n0.0\n0.005\n"
    record("results", "failed write rescued")


# --- 5. files from strangers -------------------------------------------------------------------------------
def _bomb(levels: int = 9) -> str:
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("name,text,says", [
    ("bomb", _bomb(), "alias"), ("deep", "a: " + "[" * 3000 + "]" * 3000 + "\n", "nested"),
    ("deepmap", "".join("  " * i + f"k{i}:\n" for i in range(200)) + "  " * 200 + "v\n", "nested"),
    ("big", "description: '" + "x" * (2 << 20) + "'\n", "at most 1048576 bytes"),
    ("binary", None, "UTF-8"),
])
def test_yaml_that_would_hang_or_crash_is_refused_with_the_place(tmp_path, capsys, name, text, says):
    path = tmp_path / f"{name}.yaml"
    if text is None:
        path.write_bytes(b"\xff\xfe\x00garbage")
    else:
        path.write_text(text)
    code, out = in_process(["check", str(path)], capsys)
    assert code == 2 and str(path) in out and says in out and "Traceback" not in out, out[:500]
    record("files", f"yaml {name}")


SCALARS = st.one_of(st.none(), st.booleans(), st.integers(-10**30, 10**30), st.floats(allow_nan=True),
                    st.text(max_size=20), st.lists(st.integers(), max_size=3), st.dictionaries(st.text(max_size=5),
                                                                                               st.integers(), max_size=3))
FIELDS = ["step", "stop_time", "record_every", "seed", "gain", "test", "mapping", "lisa", "target", "pilot",
          "parameters", "components", "connections", "order", "record", "stop", "master", "extends", "realtime"]


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(mutations=st.dictionaries(st.sampled_from(FIELDS), SCALARS, min_size=1, max_size=4))
def test_mutated_scenarios_load_or_are_refused_cleanly(tmp_path_factory, mutations):
    import yaml

    from orchestrator.apps.paper import load_scenario

    folder = tmp_path_factory.mktemp("mut")
    data = {"extends": str(BASE), **mutations}
    path = folder / "m.yaml"
    try:
        path.write_text(yaml.safe_dump(data))
    except (yaml.YAMLError, ValueError):
        return
    try:
        load_scenario(path)
    except TeleopError as e:
        assert str(path) in str(e) or "--" in str(e) or str(BASE.parent) in str(e), str(e)
    record("files", "scenario mutation")


@pytest.fixture(scope="module")
def exported_ssp(tmp_path_factory, built_fmus) -> bytes:
    from orchestrator.apps.paper import load_scenario
    from orchestrator.formats.ssp import export_ssp

    out = tmp_path_factory.mktemp("ssp") / "x.ssp"
    export_ssp(load_scenario(BASE), out)
    return out.read_bytes()


def _rezip(original: bytes, replace: dict[str, bytes], extra: dict[str, bytes] | None = None) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(original)) as src, zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            dst.writestr(info.filename, replace.get(info.filename, src.read(info)))
        for name, data in (extra or {}).items():
            dst.writestr(name, data)
    return buf.getvalue()


ATTRS = ["startTime", "stopTime", "baseStepSize", "step", "value", "every", "record_every", "seed", "after",
         "below", "above"]
ATTR_VALUES = st.one_of(st.sampled_from(["abc", "nan", "inf", "-inf", "1e999", "-1", "0", "", "1e-12", "0x10"]),
                        st.text(max_size=8))


def _ssp_texts(ssp: bytes) -> dict[str, str]:
    with zipfile.ZipFile(io.BytesIO(ssp)) as z:
        return {n: z.read(n).decode() for n in z.namelist() if n.endswith((".ssd", ".ssv"))}


@pytest.mark.integration
def test_mutated_ssps_load_or_are_refused_cleanly(exported_ssp, tmp_path_factory):
    """One attribute of the exported SSP set to a value drawn at random, in a member and at an occurrence that
    the export has (every case changes something): it loads and checks, or it is refused with a message
    naming the file; both happen, and refusals name the member too."""
    import re

    from engine_kit import make_execution
    from orchestrator.engine.registry import make_components
    from orchestrator.formats.ssp import load_ssp

    texts = _ssp_texts(exported_ssp)
    places = [(name, attr, k) for name, text in sorted(texts.items()) for attr in ATTRS
              for k in range(len(re.findall(rf'\b{attr}="[^"]*"', text)))]
    seen = {"loaded": 0, "refused": 0, "member named": 0}

    @settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
    @given(place=st.sampled_from(places), value=ATTR_VALUES)
    def case(place, value):
        name, attr, k = place
        hit = list(re.finditer(rf'\b{attr}="[^"]*"', texts[name]))[k]
        quoted = value.replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;")
        mutated = texts[name][:hit.start()] + f'{attr}="{quoted}"' + texts[name][hit.end():]
        path = tmp_path_factory.mktemp("sspm") / "m.ssp"
        path.write_bytes(_rezip(exported_ssp, {name: mutated.encode()}))
        try:
            scenario = load_ssp(path)
            components = make_components(scenario.structure.components)
            try:
                make_execution(scenario.structure, components).check()
            finally:
                for c in components.values():
                    c.close()
        except TeleopError as e:
            assert str(path) in str(e), str(e)
            seen["refused"] += 1
            seen["member named"] += f"{path}:{name}:" in str(e)
        else:
            seen["loaded"] += 1
        record("files", f"ssp mutation {attr}")

    case()
    assert seen["loaded"] > 0 and seen["refused"] > 0 and seen["member named"] > 0, seen


XXE = (b'<?xml version="1.0"?>\n<!DOCTYPE x [<!ENTITY e SYSTEM "file:///etc/hostname">]>\n'
       b'<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
       b'version="1.0" name="x"><ssd:System name="x">&e;</ssd:System></ssd:SystemStructureDescription>')


@pytest.mark.integration
@pytest.mark.parametrize("case", ["xxe", "ratio", "members", "traversal"])
def test_hostile_ssp_archives_are_refused_before_unpacking(exported_ssp, tmp_path, capsys, case):
    env_cache = os.environ.get("TELEOP_FMU_CACHE")
    if case == "xxe":
        data = _rezip(exported_ssp, {"SystemStructure.ssd": XXE})
        says = "DOCTYPE"
    elif case == "ratio":
        data = _rezip(exported_ssp, {}, {"resources/zeros.bin": bytes(64 << 20)})
        says = "zip bomb"
    elif case == "members":
        data = _rezip(exported_ssp, {}, {f"resources/f{i}": b"" for i in range(10_001)})
        says = "entries"
    else:
        data = _rezip(exported_ssp, {}, {"../../evil.txt": b"x"})
        says = "outside the archive"
    path = tmp_path / f"{case}.ssp"
    path.write_bytes(data)
    code, out = in_process(["check", str(path)], capsys)
    assert code == 2 and str(path) in out and says in out and "Traceback" not in out, out[:600]
    assert not (tmp_path.parent / "evil.txt").exists() and env_cache == os.environ.get("TELEOP_FMU_CACHE")
    record("files", f"ssp {case}")


@pytest.mark.integration
def test_an_fmu_whose_model_description_declares_entities_is_refused(built_fmus, tmp_path, capsys):
    src = built_fmus["Robot"] if "Robot" in built_fmus else next(iter(built_fmus.values()))
    with zipfile.ZipFile(src) as z:
        md = z.read("modelDescription.xml")
    hostile = md.replace(b"?>", b'?>\n<!DOCTYPE fmiModelDescription [<!ENTITY e SYSTEM "file:///etc/hostname">]>', 1)
    fmu = tmp_path / "hostile.fmu"
    fmu.write_bytes(_rezip(src.read_bytes(), {"modelDescription.xml": hostile}))
    scenario = tmp_path / "s.yaml"
    scenario.write_text(f"extends: {BASE}\ncomponents: {{robot: {{fmu: {fmu}}}}}\n")
    with pytest.raises(TeleopError, match="DOCTYPE"):
        from orchestrator.apps.paper import load_scenario
        from orchestrator.engine.registry import make_components

        make_components(load_scenario(scenario).structure.components)
    record("files", "FMU with entities")


# --- 6. faults end clearly ---------------------------------------------------------------------------------
@pytest.mark.integration
@pytest.mark.parametrize("content,says", [
    (b'{"key": "x"', "cannot be read"), (b"[1, 2]", "not an object"), (b"{}", "key"),
    (b'{"key": "KEY", "spec_sha256": "a", "code_sha256": "b", "summary": [], "execution": {}}', "summary"),
    (b"\xff\xfe", "cannot be read"),
])
def test_corrupt_stored_records_are_named_with_the_mend(built_fmus, tmp_path, content, says):
    out = tmp_path / "study"
    trials = out / "trials"
    trials.mkdir(parents=True)
    bad = trials / "s3-lisa-off-fb-velocity-practice-g24-1.json"
    bad.write_bytes(content.replace(b"KEY", bad.stem.encode()))
    proc = teleop("study", str(SCENARIOS / "study-smoke.yaml"), "--out", str(out), "--quiet", "--workers", "1")
    clean_refusal(proc, 2, str(bad), says, "delete this file")
    assert bad.read_bytes() == content.replace(b"KEY", bad.stem.encode())      # nothing deleted for the user
    record("faults", f"corrupt record {says}")


@pytest.mark.parametrize("value", ["-3", "0", "two", "1.5"])
def test_workers_must_be_a_positive_whole_number(tmp_path, value):
    proc = teleop("study", str(SCENARIOS / "study-smoke.yaml"), "--out", str(tmp_path / "s"), "--workers", value)
    clean_refusal(proc, 2, "--workers")
    record("faults", f"--workers {value}")


@pytest.mark.slow
def test_a_dask_cluster_whose_workers_are_gone_ends_the_study_within_the_timeout(built_fmus, tmp_path):
    from orchestrator.apps.study.cluster import loopback_cluster

    out = tmp_path / "study"
    with loopback_cluster(1) as address:
        from distributed import Client

        with Client(address, timeout="30s") as client:
            client.retire_workers(close_workers=True)        # the only worker leaves
        proc = teleop("study", str(SCENARIOS / "study-smoke.yaml"), "--out", str(out), "--quiet", "--scheduler",
                      address, env={"TELEOP_CLUSTER_TIMEOUT_S": "5"}, timeout=300)
    clean_refusal(proc, 1, "no workers", "resume")
    record("faults", "Dask cluster without workers")


@pytest.mark.slow
def test_a_killed_dask_scheduler_ends_the_study_clearly_and_keeps_what_is_stored(built_fmus, tmp_path):
    from distributed import Client

    from orchestrator.apps.study.cluster import loopback_cluster

    out = tmp_path / "study"
    with loopback_cluster(1) as address:
        with Client(address, timeout="30s") as client:
            scheduler_pid = client.run_on_scheduler(os.getpid)
        proc = subprocess.Popen([*TELEOP, "study", str(SCENARIOS / "study-smoke.yaml"), "--out", str(out),
                                 "--quiet", "--scheduler", address], text=True, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, env={**os.environ, "TELEOP_CLUSTER_TIMEOUT_S": "10"})
        deadline = time.monotonic() + 300
        while len(list((out / "trials").glob("*.json"))) < 2:
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read() if proc.stderr else ""
            time.sleep(0.1)
        os.kill(scheduler_pid, signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=300)
    done = proc.returncode, stdout + stderr
    assert done[0] == 1 and "Traceback" not in done[1], done[1]
    assert "resume" in done[1] and str(out) in done[1], done[1]
    stored = list((out / "trials").glob("*.json"))
    assert len(stored) >= 2 and all(json.loads(p.read_text())["summary"]["outcome"] for p in stored)
    record("faults", "Dask scheduler killed during a study")


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM])       # SIGINT takes the same path (the serial and pool tests)
def test_a_study_on_dask_interrupted_stores_no_interrupted_trial_and_resumes(built_fmus, tmp_path, sig):
    from orchestrator.apps.study.cluster import loopback_cluster

    out = tmp_path / "study"
    with loopback_cluster(2) as address:
        cmd = [*TELEOP, "study", str(SCENARIOS / "study-smoke.yaml"), "--out", str(out), "--quiet",
               "--scheduler", address]
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
        deadline = time.monotonic() + 300
        while len(list((out / "trials").glob("*.json"))) < 2:
            assert proc.poll() is None and time.monotonic() < deadline, "the study ended before the signal"
            time.sleep(0.1)
        proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=300)
        clean_refusal(subprocess.CompletedProcess(cmd, proc.returncode, stdout, stderr), 130, "interrupted",
                      "resume")
        stored = {p.name for p in (out / "trials").glob("*.json")}
        assert all(json.loads((out / "trials" / n).read_text())["summary"]["outcome"] != "interrupted"
                   for n in stored)
        resumed = teleop("study", str(SCENARIOS / "study-smoke.yaml"), "--out", str(out), "--quiet",
                         "--scheduler", address, cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{len(stored)} reused" in resumed.stdout
    record("interrupts", f"study on Dask {signal.Signals(sig).name}")


@pytest.mark.integration
def test_an_ssp_with_two_components_of_one_name_is_refused(exported_ssp, tmp_path, capsys):
    """The second would replace the first unseen: refused, naming the element's line."""
    import re

    from orchestrator.ui.cli import main

    with zipfile.ZipFile(io.BytesIO(exported_ssp)) as z:
        ssd = z.read("SystemStructure.ssd").decode()
    names = re.findall(r'<ssd:Component [^>]*name="([^"]+)"', ssd)
    first, second = names[0], names[1]
    ssd = re.sub(rf'(<ssd:Component [^>]*name=")({second})(")', rf"\g<1>{first}\g<3>", ssd, count=1)
    path = tmp_path / "twice.ssp"
    path.write_bytes(_rezip(exported_ssp, {"SystemStructure.ssd": ssd.encode()}))
    code = main(["check", str(path)])
    err = capsys.readouterr().err
    log_case("an SSP with two components of the same name", ["check", str(path)], 2, code, first_line(err))
    assert code == 2
    assert f"component '{first}' is named twice" in err and "twice.ssp" in err, err
    assert "Traceback" not in err
    record("files", "ssp duplicate component name")
