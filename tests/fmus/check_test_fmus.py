"""Each test FMU of tests/fmus/ run through fmpy.simulate_fmu, with what it showed.

    python tests/fmus/check_test_fmus.py [DEST]

Builds the test FMUs (the C ones only where a C compiler is) into DEST (default:
a temporary folder), simulates each with fmpy and prints one block per FMU. It
exits 1 if an FMU did not do what its description says. The same checks run in
tests/test_test_fmus.py.
"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path
from typing import Any, Callable

sys.path.insert(0, str(Path(__file__).resolve().parent))
import testfmus  # noqa: E402  (a module of this folder; see testfmus' docstring for why no package)

STEP = 0.01
STATUS = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]
_UNZIPPED: dict[Path, str] = {}


def unzipped(fmu: Path) -> str:
    """The FMU extracted once, into a folder that lives as long as the process.

    fmpy.simulate_fmu given an .fmu extracts it to a temporary folder and deletes it afterwards. All
    pythonfmu FMUs of a process share one interpreter: the first one imports the ``fmus`` package from
    its folder and every later one uses that import; once the folder is gone, a later FMU that needs a
    submodule not yet imported (fmus.models.robot) fails to instantiate ("No module named ...").
    """
    from fmpy import extract

    fmu = Path(fmu).resolve()
    if fmu not in _UNZIPPED:
        _UNZIPPED[fmu] = extract(str(fmu), unzipdir=tempfile.mkdtemp(prefix=f"teleop-{fmu.stem}-"))
    return _UNZIPPED[fmu]


def _collect_log() -> tuple[list[tuple[str, str, str]], Callable[..., None]]:
    messages: list[tuple[str, str, str]] = []

    def logger(component: Any, instance: bytes, status: int, category: bytes, message: bytes) -> None:
        messages.append((STATUS[status], (category or b"").decode(), message.decode("utf-8", "replace")))

    return messages, logger


def check_types(fmu: Path) -> dict[str, Any]:
    """Every type in, every type out; String outputs read in step_finished (fmpy records no FMI 2 String)."""
    from fmpy import simulate_fmu

    texts: list[str] = []

    def step_finished(time: float, recorder: Any) -> bool:
        texts.append(recorder.fmu.getString([recorder.modelDescription.modelVariables[
            [v.name for v in recorder.modelDescription.modelVariables].index("text_out")].valueReference])[0]
            .decode())
        return True

    result = simulate_fmu(unzipped(fmu), stop_time=0.05, step_size=STEP, output_interval=STEP,
                          start_values={"gain": 3.0, "offset": 100, "invert": True, "prefix": "p,",
                                        "u": 1.5, "n": 7, "flag": True, "text": 'a "b"', "mode": 3},
                          output=["y", "count", "flag_out", "mode_out"], step_finished=step_finished)
    last = result[-1]
    got = {"rows": len(result), "time": float(last["time"]), "y": float(last["y"]), "count": int(last["count"]),
           "flag_out": bool(last["flag_out"]), "mode_out": int(last["mode_out"]), "text_out": texts[-1],
           "dtypes": {n: str(result.dtype[n]) for n in ("y", "count", "flag_out", "mode_out")}}
    k = round(got["time"] / STEP)
    ok = (abs(got["y"] - (3.0 * 1.5 + got["time"])) < 1e-12 and got["count"] == 7 + 100 + k
          and got["flag_out"] is False and got["mode_out"] == 1 and got["text_out"] == 'p,a "b"')
    return {**got, "ok": ok}


def check_chatty(fmu: Path) -> dict[str, Any]:
    """Log messages reach the host's logger with their statuses; a raising step is fmi2Fatal (pythonfmu 0.7.0
    has no fmi2Error for Python exceptions), its text logged."""
    from fmpy import simulate_fmu

    messages, logger = _collect_log()
    result = simulate_fmu(unzipped(fmu), stop_time=0.1, step_size=STEP, output_interval=STEP, debug_logging=True,
                          logger=logger, start_values={"log_every": 2, "u": 0.25}, output=["messages", "last_status"])
    got: dict[str, Any] = {"rows": len(result), "messages_output": int(result[-1]["messages"]),
                           "log": [m for m in messages if "step" in m[2] or "initialised" in m[2]]}
    statuses = [s for s, _, text in got["log"] if text.startswith("step")]
    ok = got["messages_output"] == 5 and statuses == ["OK", "Warning", "Error", "OK", "Warning"]
    messages2, logger2 = _collect_log()
    try:
        simulate_fmu(unzipped(fmu), stop_time=0.1, step_size=STEP, debug_logging=True, logger=logger2,
                     start_values={"fail_at": 0.05, "log_every": 0})
        got["fail_at"] = "no exception"
        ok = False
    except Exception as e:  # fmpy's FMICallException
        got["fail_at"] = f"{type(e).__name__}: {e}"
        got["fail_log"] = [m for m in messages2 if m[0] != "OK"]
        ok = ok and "status 4" in str(e) and any("fails on request" in m[2] for m in got["fail_log"])
    return {**got, "ok": ok}


def check_terminator(fmu: Path) -> dict[str, Any]:
    """fmpy ends normally at the Discard + Terminated step and keeps the row at the last successful time."""
    from fmpy import simulate_fmu

    messages, logger = _collect_log()
    result = simulate_fmu(unzipped(fmu), stop_time=1.0, step_size=STEP, output_interval=STEP, debug_logging=True,
                          logger=logger, start_values={"stop_at": 0.3, "u": 2.0},
                          output=["y", "steps", "terminated"])
    last = result[-1]
    got = {"rows": len(result), "last_time": float(last["time"]), "last_y": float(last["y"]),
           "steps": int(last["steps"]), "terminated": bool(last["terminated"]),
           "log": [m for m in messages if m[0] != "OK"]}
    # fmpy samples the last successful time again when the FMU ends: the final row is there twice.
    got["last_two_times"] = [float(t) for t in result["time"][-2:]]
    ok = abs(got["last_time"] - 0.3) < 1e-9 and got["terminated"] and got["steps"] == 30
    return {**got, "ok": ok}


def check_warner(fmu: Path) -> dict[str, Any]:
    """fmi2Warning does not stop fmpy; every warning step is logged."""
    from fmpy import simulate_fmu

    messages, logger = _collect_log()
    calls: list[str] = []
    result = simulate_fmu(unzipped(fmu), stop_time=0.5, step_size=STEP, output_interval=STEP, debug_logging=True,
                          logger=logger, fmi_call_logger=calls.append, output=["steps"])
    warnings = [m for m in messages if m[0] == "Warning"]
    warned_steps = [c for c in calls if c.startswith("fmi2DoStep") and c.endswith("WARNING")]
    got = {"rows": len(result), "steps": int(result[-1]["steps"]), "warning_messages": len(warnings),
           "doStep_returned_warning": len(warned_steps), "first_warning": warnings[0] if warnings else None}
    ok = got["steps"] == 50 and got["warning_messages"] == 5 and got["doStep_returned_warning"] == 5
    messages2, logger2 = _collect_log()
    try:
        simulate_fmu(unzipped(fmu), stop_time=0.5, step_size=STEP, debug_logging=True, logger=logger2,
                     start_values={"error_at": 0.2})
        got["error_at"] = "no exception"
        ok = False
    except Exception as e:  # fmpy's FMICallException
        got["error_at"] = f"{type(e).__name__}: {e}"
        got["error_log"] = [m for m in messages2 if m[0] == "Error"]
        ok = ok and "status 3" in str(e)
    return {**got, "ok": ok}


_CRASH_RUN = """
import sys
from fmpy import simulate_fmu
simulate_fmu(sys.argv[1], stop_time=1.0, step_size=0.01, start_values={sys.argv[2]: 0.5})
print("returned")
"""


def check_crash(fmu: Path) -> dict[str, Any]:
    """y = u + time without a failure; crash_at kills fmpy's process by SIGSEGV; hang_at never returns."""
    import signal
    import subprocess

    from fmpy import simulate_fmu

    result = simulate_fmu(unzipped(fmu), stop_time=0.5, step_size=STEP, start_values={"u": 2.0}, output=["y"])
    got: dict[str, Any] = {"rows": len(result), "y_end": float(result[-1]["y"])}
    crash = subprocess.run([sys.executable, "-c", _CRASH_RUN, unzipped(fmu), "crash_at"], capture_output=True,
                           text=True, timeout=120)
    got["crash_at"] = crash.returncode
    try:
        hang = subprocess.run([sys.executable, "-c", _CRASH_RUN, unzipped(fmu), "hang_at"], capture_output=True,
                              text=True, timeout=15)
        got["hang_at"] = f"returned {hang.returncode}"
    except subprocess.TimeoutExpired:
        got["hang_at"] = "no return in 15 s"
    got["ok"] = (abs(got["y_end"] - 2.5) < 1e-9 and got["crash_at"] == -signal.SIGSEGV
                 and got["hang_at"] == "no return in 15 s")
    return got


def check_faulty(fmu: Path) -> dict[str, Any]:
    """Faulty asked for nothing runs its law; asked for fmi2Error from its third step, fmpy stops there."""
    from fmpy import read_model_description, simulate_fmu
    from fmpy.fmi2 import FMU2Slave

    result = simulate_fmu(unzipped(fmu), stop_time=0.5, step_size=0.125, output=["y", "n", "b_out"],
                          start_values={"u": 0.5, "k": 7})
    got: dict[str, Any] = {"y": [float(r["y"]) for r in result], "n": [int(r["n"]) for r in result],
                           "b_out": sorted({bool(r["b_out"]) for r in result})}
    ok = got["y"] == [1.0 + 0.125 * i for i in range(5)] and got["n"] == list(range(7, 12)) and got["b_out"] == [False]
    md = read_model_description(str(fmu))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped(fmu), modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="f;fmi2DoStep=3@3")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    done = 0
    try:
        for i in range(5):
            slave.doStep(currentCommunicationPoint=i * 0.125, communicationStepSize=0.125)
            done += 1
        got["fmi2DoStep=3@3"] = "no exception"
        ok = False
    except Exception as e:  # fmpy's FMICallException
        got["fmi2DoStep=3@3"] = f"after {done} steps: {type(e).__name__}: {e}"
        ok = ok and done == 2 and "status 3" in str(e)
    finally:
        slave.freeInstance()
    return {**got, "ok": ok}


def check_types3(fmu: Path) -> dict[str, Any]:
    """FMI 3.0 through fmpy: every port type in and out; terminateSimulation ends the run."""
    from fmpy import read_model_description, simulate_fmu

    md = read_model_description(str(fmu))
    text_vr = next(v.valueReference for v in md.modelVariables if v.name == "text_out")
    texts: list[Any] = []
    result = simulate_fmu(unzipped(fmu), stop_time=0.05, step_size=STEP, output_interval=STEP,
                          start_values={"gain": 3.0, "offset": 100, "invert": True, "prefix": "p,",
                                        "u": 1.5, "n": 7, "flag": True, "text": 'a "b"'},
                          output=["y", "count", "flag_out"],
                          step_finished=lambda t, rec: texts.append(rec.fmu.getString([text_vr])[0]) or True)
    last = result[-1]
    got: dict[str, Any] = {"fmiVersion": md.fmiVersion, "rows": len(result), "time": float(last["time"]),
                           "y": float(last["y"]), "count": int(last["count"]), "flag_out": bool(last["flag_out"]),
                           "text_out": texts[-1], "dtypes": {n: str(result.dtype[n]) for n in ("y", "count", "flag_out")}}
    text = got["text_out"].decode() if isinstance(got["text_out"], bytes) else got["text_out"]
    ok = (abs(got["y"] - (3.0 * 1.5 + got["time"])) < 1e-12 and got["count"] == 7 + 100 + round(got["time"] / STEP)
          and got["flag_out"] is False and text == 'p,a "b"')
    ended = simulate_fmu(unzipped(fmu), stop_time=1.0, step_size=STEP, output_interval=STEP,
                         start_values={"stop_at": 0.3}, output=["y", "count"])
    # pythonfmu3 reports lastSuccessfulTime = t + h even when it ends the simulation at t; fmpy then
    # records one more row (at 0.31) holding the values of 0.3.
    got["terminate_last_rows"] = [(float(r["time"]), int(r["count"])) for r in ended[-2:]]
    ok = ok and len(ended) == 32 and got["terminate_last_rows"][0] == (0.3, 40)
    return {**got, "ok": ok}


def check_feedthrough3(fmu: Path) -> dict[str, Any]:
    """FMI 3.0 in C through fmpy: each scalar output is its input, at the type's range edge; time, the UInt64 step
    count, the array vec (nValues 3) and the Binary outputs (Binary_stamp: the input's bytes, then the step
    count) read with fmpy's FMI 3 API."""
    from fmpy import read_model_description, simulate_fmu

    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    start = {"Int8_in": -128, "UInt64_in": 2 ** 64 - 1, "Float32_in": 0.1, "Enumeration_in": 2, "Boolean_in": True}
    reads: list[Any] = []

    def step_finished(time: float, recorder: Any) -> bool:
        reads.append((recorder.fmu.getFloat64([vr["time"]])[0], recorder.fmu.getFloat64([vr["vec"]], nValues=3),
                      *recorder.fmu.getBinary([vr["Binary_out"], vr["Binary_stamp"]])))
        return True

    result = simulate_fmu(unzipped(fmu), stop_time=0.3, step_size=0.1, output_interval=0.1, start_values=start,
                          output=[*(k.replace("_in", "_out") for k in start), "steps"], step_finished=step_finished)
    last = result[-1]
    got: dict[str, Any] = {"fmiVersion": md.fmiVersion, "rows": len(result),
                           **{k: last[k].item() for k in result.dtype.names}, "last_reads": reads[-1]}
    ok = (got["Int8_out"] == -128 and got["UInt64_out"] == 2 ** 64 - 1 and got["Enumeration_out"] == 2
          and abs(got["Float32_out"] - 0.1) < 1e-8 and got["Boolean_out"] and got["steps"] == 3
          and reads[-1][0] == got["time"] and list(reads[-1][1]) == [got["time"] * k for k in (1, 2, 3)]
          and bytes(reads[-1][2]) == b"\x01\x02" and bytes(reads[-1][3]) == b"\x01\x02\x03")
    return {**got, "ok": ok}


CHECKS = {"Types": check_types, "Chatty": check_chatty, "Terminator": check_terminator, "Warner": check_warner,
          "CTerminator": check_terminator, "Faulty": check_faulty, "Types3": check_types3,
          "Feedthrough3": check_feedthrough3, "Crash": check_crash}


def main(argv: list[str]) -> int:
    with tempfile.TemporaryDirectory(prefix="teleop-test-fmus-") as tmp:
        dest = Path(argv[0]) if argv else Path(tmp)
        built, missing = testfmus.build_all(dest)
        failed = 0
        for name, check in CHECKS.items():
            if name not in built:
                print(f"{name}: SKIPPED, {missing[name]}")
                continue
            got = check(built[name])
            failed += not got["ok"]
            print(f"{name}: {'ok' if got.pop('ok') else 'FAILED'}")
            for key, value in got.items():
                print(f"    {key}: {value}")
        return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
