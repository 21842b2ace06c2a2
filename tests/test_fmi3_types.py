"""Every FMI 3 scalar type connected, set and recorded, Binary as bytes (given and written as lowercase hex);
arrays refused at `teleop check` with the variable and its shape; enumeration items by name. The FMU is
Feedthrough3 (tests/fmus/c/types3.c, built here with a C compiler; the tests skip without one), compared with
fmpy.simulate_fmu and, for Binary, a master written here with fmpy's FMU3Slave."""
from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import built_test_fmu

import testfmus  # noqa: E402

pytestmark = pytest.mark.integration

EXTREMES = {"Float64": 1.5, "Float32": 0.1, "Int8": -128, "UInt8": 255, "Int16": -32768, "UInt16": 65535,
            "Int32": -2147483648, "UInt32": 4294967295, "Int64": -9223372036854775808,
            "UInt64": 18446744073709551615, "Boolean": True}
"""A value at the edge of each type's range (Float32 0.1 is not a float: it comes back as 0.10000000149011612)."""
SCALARS = [*EXTREMES, "Enumeration"]


@pytest.fixture(scope="module")
def fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return built_test_fmu("Feedthrough3", tmp_path_factory.mktemp("fmi3-types"))


def teleop(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.ui.cli", *args], capture_output=True, text=True)


def chain(fmu: Path, a_inputs: str, extra: str = "") -> str:
    connections = "".join(f"  - a.{t}_out -> b.{t}_in\n" for t in SCALARS)
    record = ", ".join([*(f"a.{t}_out" for t in SCALARS), *(f"b.{t}_out" for t in SCALARS), "b.steps"])
    return (f"name: fmi3-types\nstop_time: 0.3\ncomponents:\n  a: {{fmu: {fmu}, inputs: {{{a_inputs}}}}}\n"
            f"  b: {{fmu: {fmu}}}\nconnections:\n{connections}record: [{record}]\n{extra}")


def extremes() -> str:
    values = ", ".join(f"{t}_in: {str(v).lower() if isinstance(v, bool) else v}" for t, v in EXTREMES.items())
    return values + ", Enumeration_in: 'Option 2'"


@pytest.mark.parametrize("kernel", ["native", "python"])
def test_every_fmi3_scalar_type_connects_and_is_recorded_exactly(kernel: str, fmu: Path, tmp_path: Path) -> None:
    """a's inputs at each type's range edge (the Enumeration by item name) pass a -> b unchanged; each column
    is the value fmpy.simulate_fmu gives for the same start values, Int64 and UInt64 to the last digit."""
    from fmpy import simulate_fmu

    path = tmp_path / "s.yaml"
    path.write_text(chain(fmu, extremes()))
    check = teleop("check", str(path))
    assert check.returncode == 0, check.stderr
    proc = teleop("run", str(path), "--kernel", kernel, "--out", str(tmp_path / "out"))
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.DictReader(open(tmp_path / "out" / "trace.csv")))
    assert [r["time"] for r in rows] == ["0.0", "0.1", "0.2", "0.30000000000000004"]
    start = {f"{t}_in": v for t, v in EXTREMES.items()} | {"Enumeration_in": 2}
    ref = simulate_fmu(str(fmu), stop_time=0.3, step_size=0.1, output_interval=0.1, start_values=start,
                       output=[f"{t}_out" for t in SCALARS])
    assert len(ref) == len(rows) == 4
    for row, want in zip(rows, ref):
        for t in SCALARS:
            value = want[f"{t}_out"].item()
            expect = repr(float(value)) if t.startswith("Float") else str(int(value))
            assert row[f"a.{t}_out"] == expect, t
            assert row[f"b.{t}_out"] == expect, t        # b has stepped after a: the same step's value
    assert rows[-1]["b.steps"] == "3" and rows[0]["a.Float32_out"] == "0.10000000149011612"
    assert rows[0]["a.UInt64_out"] == "18446744073709551615" and rows[0]["a.Int64_out"] == "-9223372036854775808"


@pytest.mark.parametrize("given, said", [
    ("Int8_in: 128", "'a.Int8_in' is 128, outside the range of Int8: give a whole number from -128 to 127"),
    ("UInt8_in: -1", "'a.UInt8_in' is -1, outside the range of UInt8: give a whole number from 0 to 255"),
    ("UInt64_in: 18446744073709551616", "'a.UInt64_in' is 18446744073709551616, outside the range of UInt64"),
    ("Int16_in: 1.5", "'a.Int16_in' expects a whole number from -32768 to 32767, got 1.5"),
    ("Float32_in: 1.0e39", "'a.Float32_in' expects a finite number within the Float32 range"),
    ("Enumeration_in: 'Option 3'", "'a.Enumeration_in' expects an item name or its value (Option 1 = 1, "
                                   "Option 2 = 2): 'Option 3' is not an item"),
    ("Binary_in: '0a1'", "'a.Binary_in' expects bytes as hex text in quotes, two digits a byte ('0a1b'): '0a1' has "
                         "3 hex digits, an odd number (two make a byte)"),
    ("Binary_in: 'zz'", "'a.Binary_in' expects bytes as hex text in quotes, two digits a byte ('0a1b'): 'zz' holds "
                        "'z', which is not a hex digit (0-9, a-f)"),
    ("Binary_in: 0102", "got 66 (YAML reads unquoted digits as a number: put the hex in quotes)"),
    ("Binary_in: '000102030405060708'", "'a.Binary_in' is 9 bytes, more than its maxSize of 8 bytes: give at most "
                                        "16 hex digits"),
])
def test_values_outside_a_types_range_are_refused_at_check(given: str, said: str, fmu: Path, tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(chain(fmu, given))
    check = teleop("check", str(path))
    assert check.returncode == 2 and "Traceback" not in check.stderr
    assert said in check.stderr


def test_arrays_are_refused_at_check_naming_the_variable_and_its_shape_binary_only_to_binary(fmu: Path,
                                                                                            tmp_path: Path) -> None:
    """A Binary connects to a Binary (that connection passes); to another type it is a type mismatch; an array
    is refused where it is recorded or connected, its shape named."""
    path = tmp_path / "s.yaml"
    path.write_text(chain(fmu, "", "").replace("connections:\n", "connections:\n  - a.Binary_out -> b.Binary_in\n"
                                                                  "  - a.Binary_stamp -> b.Float64_in\n")
                    .replace("  - a.Float64_out -> b.Float64_in\n", "").replace("record: [", "record: [a.vec, "))
    check = teleop("check", str(path))
    assert check.returncode == 2 and "Traceback" not in check.stderr
    assert "teleop check: 2 problems in the system" in check.stderr
    assert ("a.Binary_stamp -> b.Float64_in: type mismatch, 'a.Binary_stamp' is Binary and 'b.Float64_in' is Real"
            in check.stderr)
    assert "record: 'a.vec' is an array of shape [3] (Float64); teleop records scalar variables only" in check.stderr
    assert "Binary_out -> b.Binary_in" not in check.stderr


def test_left_alone_arrays_run_and_the_default_record_says_what_it_leaves_out(fmu: Path, tmp_path: Path) -> None:
    """Nothing connected, nothing recorded: a run of the FMU as fmpy runs it, every scalar output recorded (the
    Binary ones at the start value Binary_in declares), the array named in the notes; inputs keep their start
    values."""
    path = tmp_path / "s.yaml"
    path.write_text(f"name: alone\ncomponents:\n  a: {{fmu: {fmu}}}\n")
    proc = teleop("run", str(path), "--out", str(tmp_path / "out"))
    assert proc.returncode == 0, proc.stderr
    assert "not the 1 teleop cannot record: a.vec (Float64[3])" in proc.stdout
    assert "13 unconnected inputs at the start value the FMU declares: a.Float64_in = 0.0, " in proc.stdout
    assert "a.Enumeration_in = 1 and 1 more" in proc.stdout
    rows = list(csv.reader(open(tmp_path / "out" / "trace.csv")))
    assert rows[0] == ["time", *(f"a.{t}_out" for t in testfmus.FMI3_SCALARS), "a.steps", "a.Binary_stamp",
                       "a.Binary_sum"]
    assert [r[-4:] for r in rows[1:3]] == [["0102", "0", "010200", "3"], ["0102", "1", "010201", "3"]]


BINARY = ["a.Binary_out", "a.Binary_stamp", "b.Binary_in", "b.Binary_out", "b.Binary_stamp", "b.Binary_sum"]


def binary_chain(fmu: Path, given: str = "0A1b", record: list[str] = BINARY) -> str:
    """a's Binary_in given, a's stamped bytes (its input, then its step count) into b: what b gets changes every
    step."""
    return (f"name: binary\nstop_time: 0.3\ncomponents:\n  a: {{fmu: {fmu}, inputs: {{Binary_in: '{given}'}}}}\n"
            f"  b: {{fmu: {fmu}}}\nconnections:\n  - a.Binary_stamp -> b.Binary_in\nrecord: [{', '.join(record)}]\n")


def fmpy_binary_chain(fmu: Path, given: bytes, steps: int, h: float) -> list[list[str]]:
    """The same chain stepped by hand with fmpy's FMU3Slave (a, then b fed a's output: Gauss-Seidel), its rows
    as teleop writes them (Binary as lowercase hex)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = extract(str(fmu))
    a, b = (FMU3Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=name) for name in "ab")
    rows = []

    def row() -> None:
        values = [*a.getBinary([vr["Binary_out"], vr["Binary_stamp"]]),
                  *b.getBinary([vr["Binary_in"], vr["Binary_out"], vr["Binary_stamp"]])]
        rows.append([v.hex() for v in values] + [str(b.getInt32([vr["Binary_sum"]])[0])])

    try:
        for s in (a, b):
            s.instantiate()
            s.enterInitializationMode(startTime=0.0)
        a.setBinary([vr["Binary_in"]], [given])
        b.setBinary([vr["Binary_in"]], a.getBinary([vr["Binary_stamp"]]))
        for s in (a, b):
            s.exitInitializationMode()
        row()
        for k in range(steps):
            a.doStep(k * h, h)
            b.setBinary([vr["Binary_in"]], a.getBinary([vr["Binary_stamp"]]))
            b.doStep(k * h, h)
            row()
    finally:
        for s in (a, b):
            s.terminate()
            s.freeInstance()
    return rows


@pytest.mark.parametrize("kernel", ["native", "python"])
def test_binary_is_connected_set_and_recorded_as_hex_as_a_hand_written_fmpy_master_has_it(kernel: str, fmu: Path,
                                                                                          tmp_path: Path) -> None:
    """A Binary input given as hex (either case), a Binary output into a Binary input, recorded as lowercase hex in
    quotes, summary.json naming the encoding: every row the bytes fmpy's FMU3Slave gives, the same bytes in a
    second run. The native kernel leaves a recorder of Binary columns to the Python one and says so."""
    path = tmp_path / "s.yaml"
    path.write_text(binary_chain(fmu))
    traces = []
    for run in ("first", "second"):
        proc = teleop("run", str(path), "--kernel", kernel, "--out", str(tmp_path / run))
        assert proc.returncode == 0, proc.stderr
        traces.append((tmp_path / run / "trace.csv").read_bytes())
    assert traces[0] == traces[1]
    lines = traces[0].decode().splitlines()
    assert lines[0] == "time," + ",".join(BINARY)
    assert lines[1] == '0.0,"0a1b","0a1b00","0a1b00","0a1b00","0a1b0000",37'       # 0x0a + 0x1b + 0x00
    assert lines[4] == '0.30000000000000004,"0a1b","0a1b03","0a1b03","0a1b03","0a1b0303",40'
    rows = [r[1:] for r in list(csv.reader(lines))[1:]]
    assert rows == fmpy_binary_chain(fmu, b"\x0a\x1b", 3, 0.1)
    summary = json.loads((tmp_path / "first" / "summary.json").read_text())
    assert summary["encodings"] == {name: "hex" for name in BINARY if name != "b.Binary_sum"}
    assert summary["types"]["b.Binary_in"] == "Binary"
    assert summary.get("kernel_note") == ("native kernel not used: the recorder has Binary columns"
                                          if kernel == "native" else None)


def test_the_native_kernel_passes_binary_on_itself_when_no_binary_is_recorded(fmu: Path, tmp_path: Path) -> None:
    """Binary connections alone keep the native kernel (its copies through the sequence protocol): b's sum of the
    bytes it got is the Python kernel's, row for row, and no kernel note; a summary without Binary columns has no
    encodings."""
    path = tmp_path / "s.yaml"
    path.write_text(binary_chain(fmu, "ff00", ["b.Binary_sum", "b.Int32_out"]))
    for kernel in ("native", "python"):
        proc = teleop("run", str(path), "--kernel", kernel, "--out", str(tmp_path / kernel))
        assert proc.returncode == 0, proc.stderr
        summary = json.loads((tmp_path / kernel / "summary.json").read_text())
        assert "kernel_note" not in summary and "encodings" not in summary
    native = (tmp_path / "native" / "trace.csv").read_text()
    assert native == (tmp_path / "python" / "trace.csv").read_text()
    assert [line.split(",")[1] for line in native.splitlines()[1:]] == ["255", "256", "257", "258"]


def test_export_ssp_writes_the_types_ssp_has_and_refuses_the_others_by_name(fmu: Path, tmp_path: Path) -> None:
    """Float64, Int32 and an Enumeration by name go into a valid SSP that runs back to the YAML's trace (the
    Binary and the array are left out, no connector lost); a UInt8 the scenario uses is refused, named."""
    import sspcheck

    path = tmp_path / "s.yaml"
    path.write_text(f"name: ssp3\ncomponents:\n  a: {{fmu: {fmu}, inputs: {{Float64_in: 1.5, Int32_in: 3, "
                    f"Enumeration_in: 'Option 2'}}}}\n  b: {{fmu: {fmu}}}\nconnections:\n  - a.Float64_out -> b.Float64_in\n"
                    "record: [a.Float64_out, b.Float64_out, a.Int32_out, a.Enumeration_out]\n")
    proc = teleop("export-ssp", str(path), str(tmp_path / "t.ssp"))
    assert proc.returncode == 0, proc.stderr
    assert sspcheck.ssp_schema_errors(tmp_path / "t.ssp") == []
    for label, source in (("yaml", path), ("ssp", tmp_path / "t.ssp")):
        run = teleop("run", str(source), "--out", str(tmp_path / label))
        assert run.returncode == 0, run.stderr
    assert (tmp_path / "yaml" / "trace.csv").read_bytes() == (tmp_path / "ssp" / "trace.csv").read_bytes()
    path.write_text(path.read_text().replace("Int32_in: 3", "UInt8_in: 3"))
    proc = teleop("export-ssp", str(path), str(tmp_path / "u.ssp"))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and not (tmp_path / "u.ssp").exists()
    assert "'a.UInt8_in' is of type UInt8, which SSP 1.0 has no value type for" in proc.stderr
    path.write_text(path.read_text().replace("UInt8_in: 3", "Binary_in: '0a'"))
    proc = teleop("export-ssp", str(path), str(tmp_path / "v.ssp"))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and not (tmp_path / "v.ssp").exists()
    assert "'a.Binary_in' is of type Binary, which SSP 1.0 has but export-ssp does not write yet" in proc.stderr
