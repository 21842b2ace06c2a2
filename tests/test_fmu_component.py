"""The FMI 2 component on the real test FMUs of tests/fmus (through fmpy), in process: the ports it reads, its
life cycle and typed get/set, the per-step buffers of every type, the fast reads, what a compiled kernel is
given, and what each FMI status does (Warning counted, Error and Fatal failing with what the FMU said,
Discard with fmi2Terminated ending the run), under each kernel.

Every value is the test FMU's documented law at steps of 1/8 s, exact in binary floating point.
"""
from __future__ import annotations

import hashlib
import re
import zipfile
from pathlib import Path
from typing import Any, Sequence

import pytest

from engine_kit import STEP, built_fmu, clock, kernel, make_execution, system  # noqa: F401
from orchestrator.core.component import ComponentError, PortSpec
from orchestrator.core.structure import ComponentSpec, Connection, SystemStructure
from orchestrator.engine.fmu_component import FmuComponent, file_sha256, ports_of
from orchestrator.engine.observers import Recorder

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def fmus() -> dict[str, Path]:
    return {name: built_fmu(name) for name in ("Types", "Warner", "Terminator", "CTerminator", "Chatty")}


def fmu_system(components: dict[str, Any], connections: list[str] = (), steps: int = 4, record_every: int = 1,
               parameters: dict[str, dict[str, Any]] | None = None,
               inputs: dict[str, dict[str, Any]] | None = None) -> SystemStructure:
    conns = [Connection(*a.split("."), *b.split(".")) for a, b in (c.split(" -> ") for c in connections)]
    specs = {n: ComponentSpec(n, "fmu", str(n), parameters=(parameters or {}).get(n, {}),
                              inputs=(inputs or {}).get(n, {})) for n in components}
    return SystemStructure("fmus", specs, conns, list(components), step=STEP, stop_time=steps * STEP,
                           record_every=record_every)


def run_recorded(components: dict[str, Any], columns: list[str], kernel: str, **kw: Any) -> tuple[Any, Recorder]:
    s = fmu_system(components, **kw)
    recorder = Recorder([tuple(c.split(".")) for c in columns])  # type: ignore[misc]
    execution = make_execution(s, components, [recorder], kernel=kernel, profile_every=1)
    recorder.prepare(execution)
    return execution.run(), recorder


# --- what the component reads from the FMU -------------------------------------------------------------
def test_the_ports_are_the_model_descriptions_with_units_and_enumerations(fmus):
    md_ports = ports_of(FmuComponent("t", fmus["Types"]).md)
    assert list(md_ports) == ["gain", "offset", "invert", "prefix", "mode_default", "u", "n", "flag", "text", "mode",
                              "y", "count", "flag_out", "text_out", "mode_out"]
    items = (("off", 1), ("slow", 2), ("fast", 3))
    assert md_ports["gain"] == PortSpec("gain", "parameter", "Real", "1", "Real parameter: y = gain * u + t", "2.0")
    assert md_ports["mode"] == PortSpec("mode", "input", "Enumeration", None, "Enumeration input (Mode); 0 (no item) "
                                        "means: use mode_default", "1", declared_type="Mode", items=items)
    assert md_ports["mode_out"].declared_type == "Mode" and md_ports["mode_out"].items == items
    assert md_ports["count"] == PortSpec("count", "output", "Integer", None, "Integer output: n + offset + steps "
                                         "taken")
    assert md_ports["text"].type == "String" and md_ports["flag"].type == "Boolean"
    assert md_ports["n"].declared_type is None and md_ports["n"].items == ()
    warner = ports_of(FmuComponent("w", fmus["Warner"]).md)
    assert warner["stop_at"] == PortSpec("stop_at", "parameter", "Real", "s", "The step starting at t >= stop_at "
                                         "returns fmi2Discard and ends the simulation (<0: never)", "-1.0")


def test_identity_names_the_file_its_digest_and_its_maker(fmus):
    t = FmuComponent("t", fmus["Types"])
    assert t.implementation == "fmu:Types.fmu" and t.made_by_pythonfmu
    assert t.identity() == {"implementation": "fmu:Types.fmu",
                            "sha256": hashlib.sha256(fmus["Types"].read_bytes()).hexdigest(),
                            "guid": t.md.guid, "generation_tool": "teleop-cosim on PythonFMU 0.7.0"}
    w = FmuComponent("w", fmus["Warner"])
    assert not w.made_by_pythonfmu and w.identity()["generation_tool"] == "teleop-cosim tests/fmus (C)"
    assert t.may_terminate and t.fmi_log == [] and t.fmi_log_dropped == 0


def test_a_file_that_is_no_fmu_is_refused_with_the_component_and_the_place(tmp_path):
    with pytest.raises(ComponentError) as e:
        FmuComponent("x", tmp_path / "none.fmu")
    assert (e.value.component, e.value.call) == ("x", "load")
    assert str(e.value) == f"component 'x': load failed: no FMU file at {tmp_path / 'none.fmu'}"
    junk = tmp_path / "junk.fmu"
    junk.write_bytes(b"not a zip")
    with pytest.raises(ComponentError) as e:
        FmuComponent("x", junk)
    assert (e.value.component, e.value.call) == ("x", "load") and str(junk) in str(e.value)
    empty = tmp_path / "empty.fmu"
    with zipfile.ZipFile(empty, "w") as z:
        z.writestr("readme.txt", "no model here")
    with pytest.raises(ComponentError, match="no modelDescription.xml at the root; not an FMU") as e:
        FmuComponent("x", empty)
    assert e.value.call == "load"


def test_a_model_description_fmpy_cannot_read_names_the_call(tmp_path, fmus):
    broken = tmp_path / "broken.fmu"
    with zipfile.ZipFile(fmus["Warner"]) as src, zipfile.ZipFile(broken, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b"fmiVersion=\"2.0\"", b"fmiVersion=\"9.9\"")
            dst.writestr(item, data)
    with pytest.raises(ComponentError) as e:
        FmuComponent("x", broken)
    assert e.value.call == "read_model_description" and str(e.value).startswith(
        f"component 'x': read_model_description failed: {broken}: ")


# --- the life cycle and typed get / set, called directly ------------------------------------------------
@pytest.fixture
def types(fmus):
    t = FmuComponent("t", fmus["Types"])
    yield t
    t.close()


def test_before_bind_the_per_step_calls_refuse(types):
    for call, args, time in (("push_inputs", (), None), ("pull_outputs", (), None), ("do_step", (0.25, STEP), 0.25),
                             ("advance", (0.5, STEP), 0.5)):
        with pytest.raises(ComponentError) as e:
            getattr(types, call)(*args)
        assert (e.value.component, e.value.call, e.value.time, e.value.detail) == ("t", call, time,
                                                                                 "called before bind()")
    assert types.native_handle() is None and types.native_reads(["y"]) is None


def test_every_type_is_set_and_read_and_a_wrong_name_or_value_is_refused(types):
    types.setup(0.0, STEP)
    types.set_parameters({"gain": 4.0, "prefix": "p:", "offset": 20, "u": 1.0})
    for name in ("y", "nope"):
        with pytest.raises(ComponentError) as e:
            types.set_parameters({name: 1.0})
        assert str(e.value) == f"component 't': set_parameters failed: '{name}' is not a parameter of Types.fmu"
    types.enter_initialization()
    types.set_values(["u", "n", "flag", "text", "mode"], [1.5, 7, True, "t", "fast"])
    assert types.get_values(["y", "count", "flag_out", "text_out", "mode_out", "gain"]) == \
        [6.0, 27, True, "p:t", 1, 4.0]
    types.set_values(["mode"], [2])
    assert types.get_values(["mode_out"]) == [3]
    with pytest.raises(ComponentError) as e:
        types.set_values(["u", "n"], [1.0, "seven"])
    assert (e.value.call, e.value.time) == ("fmi2SetInteger", None)
    assert str(e.value).startswith("component 't': fmi2SetInteger failed: 'n' is Integer: ")
    with pytest.raises(ComponentError) as e:
        types.set_values(["mode"], ["medium"])       # an Enumeration is set by fmi2SetInteger, named as its type
    assert str(e.value).startswith("component 't': fmi2SetInteger failed: 'mode' is Enumeration: ")
    with pytest.raises(ComponentError) as e:
        types.get_values(["y", "nope"])
    assert str(e.value) == "component 't': lookup failed: no variable 'nope' in Types.fmu"
    types.exit_initialization()
    with pytest.raises(ComponentError) as e:
        types.bind(["u", "nope"], [])
    assert str(e.value) == ("component 't': bind failed: 'nope' is not a variable of Types.fmu that teleop "
                            "exchanges (Real, Integer, Enumeration, Boolean, String, Float32, Int8, UInt8, Int16, UInt16, "
                            "UInt32, Int64, UInt64, Binary)")


def test_the_buffers_of_every_type_carry_one_step(types):
    """After bind: y = gain u + t, count = n + offset + steps, flag_out = flag, text_out = prefix + text."""
    types.setup(0.0, STEP)
    types.set_parameters({"gain": 4.0, "prefix": "p:"})
    types.enter_initialization()
    types.set_values(["flag"], [True])
    types.exit_initialization()
    types.bind(["u", "n", "text", "mode"], ["y", "count", "flag_out", "text_out", "mode_out"])
    assert types.native_handle() is None          # typed calls around the Real ones: the kernel calls advance
    assert types.buffer("Real", False) is types.inputs and types.buffer("Real", True) is types.outputs
    assert list(types.inputs) == [0.0] and types.buffer("Boolean", False) == ()
    assert list(types.buffer("Integer", False)) == [0, 1]      # n and mode at their start values
    assert list(types.buffer("String", False)) == [b""]
    types.inputs[0] = 2.0
    types.buffer("Integer", False)[0] = 1
    types.buffer("Integer", False)[1] = 3
    types.buffer("String", False)[0] = b"z"
    types.advance(0.0, STEP)
    assert list(types.outputs) == [8.125]
    assert list(types.buffer("Integer", True)) == [12, 1] and list(types.buffer("Boolean", True)) == [1]
    assert list(types.buffer("String", True)) == [b"p:z"]
    types.inputs[0] = 0.5
    types.advance(STEP, STEP)
    assert list(types.outputs) == [2.25] and list(types.buffer("Integer", True)) == [13, 1]
    types.pull_outputs()
    assert list(types.buffer("String", True)) == [b"p:z"]
    assert types.reader(["y", "count", "flag_out"])() == [2.25, 13, True]
    assert types.reader(["flag_out"])() == [True] and type(types.reader(["flag_out"])()[0]) is bool
    assert types.reader(["count"])() == [13] and types.reader(["y"])() == [2.25]
    assert types.reader(["count", "y"])() == [13, 2.25]
    assert types.reader(["text_out", "y"])() == ["p:z", 2.25]
    reads = types.native_reads(["y", "count", "flag_out", "mode_out"])
    assert [(r.kind, r.positions, r.call) for r in reads] == [("Real", (0,), "fmi2GetReal"),
                                                              ("Integer", (1, 3), "fmi2GetInteger"),
                                                              ("Boolean", (2,), "fmi2GetBoolean")]
    assert [list(r.vrs) for r in reads] == [[types.variables[n].valueReference for n in names]
                                            for names in (["y"], ["count", "mode_out"], ["flag_out"])]
    assert types.native_reads(["y", "text_out"]) is None
    types.terminate()
    types.close()
    types.close()                               # a second close does nothing


def test_a_real_only_binding_gives_a_compiled_kernel_its_calls(fmus):
    for name, gil_free in (("Warner", True), ("Types", False)):
        c = FmuComponent("c", fmus[name])
        try:
            c.setup(0.0, 2 * STEP)
            c.enter_initialization()
            c.exit_initialization()
            c.bind(["u"], ["y"])
            handle = c.native_handle()
            assert handle is not None and handle.release_gil is gil_free and handle.step == 2 * STEP
            assert list(handle.vr_in) == [c.variables["u"].valueReference]
            assert list(handle.vr_out) == [c.variables["y"].valueReference]
            assert handle.instance != 0 and handle.inputs is c.fmi_in_args[2] and handle.outputs is c.fmi_out_args[2]
            assert handle.set_real and handle.do_step and handle.get_real and handle.time_arg is c._time
            c.advance = lambda t, h: None       # wrapped: the kernel must call it, not the FMU
            assert c.native_handle() is None
        finally:
            c.close()


# --- in a run, under each kernel -------------------------------------------------------------------------
def test_a_chain_of_every_type_runs_as_the_fmus_law_says(fmus, kernel):
    a, b = FmuComponent("a", fmus["Types"]), FmuComponent("b", fmus["Types"])
    result, rec = run_recorded(
        {"a": a, "b": b}, ["a.y", "a.count", "b.y", "b.count", "b.flag_out", "b.mode_out", "b.text_out"], kernel,
        connections=["a.y -> b.u", "a.count -> b.n", "a.flag_out -> b.flag", "a.text_out -> b.text",
                     "a.mode_out -> b.mode"], steps=2,
        parameters={"a": {"mode_default": "fast", "prefix": "p,"}},
        inputs={"a": {"u": 1.5, "n": 7, "flag": True, "text": 'a "b"', "mode": "slow"}})
    assert (result.outcome, result.steps, result.error) == ("timeout", 2, None)
    assert rec.column("a.y") == [3.0, 3.125, 3.25] and rec.column("a.count") == [17, 18, 19]
    assert rec.column("b.y") == [6.0, 6.375, 6.75] and rec.column("b.count") == [27, 29, 31]
    assert rec.column("b.flag_out") == [1, 1, 1] and rec.column("b.mode_out") == [1, 1, 1]
    assert rec.column("b.text_out") == ['say "hi", p,a "b"'] * 3


def test_a_real_only_fmu_runs_through_its_fast_path_with_each_call_timed(fmus, kernel):
    """clock -> Warner (never warning): y = u + t at the end of each step; the profile names set, do_step, get."""
    c, w = clock("c"), FmuComponent("w", fmus["Warner"])
    result, rec = run_recorded({"c": c, "w": w}, ["w.y"], kernel, connections=["c.t -> w.u"], steps=3,
                               parameters={"w": {"warn_every": 0}})
    assert result.extra["kernel"] == kernel and result.outcome == "timeout"
    assert rec.column("w.y") == [0.0, 0.25, 0.5, 0.75]
    timed = result.extra["profile"]["components"]["w"]
    assert {"set_us", "do_step_us", "get_us"} <= set(timed) and "advance_us" not in timed
    assert w.fmi_status_counts == {}


def test_warnings_are_counted_and_the_run_goes_on(fmus, kernel):
    w = FmuComponent("w", fmus["Warner"])
    result, rec = run_recorded({"w": w}, ["w.y"], kernel, steps=7, parameters={"w": {"warn_every": 3}},
                               inputs={"w": {"u": 0.5}})
    assert (result.outcome, result.steps) == ("timeout", 7)
    assert w.fmi_status_counts == {("fmi2DoStep", "Warning"): 2}
    assert rec.column("w.y") == [0.5 + k * STEP for k in range(8)]
    assert w.fmi_message_counts["Warning"] == 2
    assert [status for _, status, _, _ in w.fmi_log].count(1) == 2


def test_an_error_status_fails_the_step_with_what_the_fmu_said(fmus, kernel):
    w = FmuComponent("w", fmus["Warner"])
    result, rec = run_recorded({"w": w}, ["w.y"], kernel, steps=6, inputs={"w": {"u": 0.0}},
                               parameters={"w": {"warn_every": 0, "error_at": 0.25}})
    assert (result.outcome, result.steps, result.end_time) == ("error", 2, 0.25)
    assert (result.error.component, result.error.call, result.error.time) == ("w", "fmi2DoStep", 0.25)
    assert str(result.error).startswith("component 'w': fmi2DoStep failed at t = 0.250 s: status Error; "
                                        "the FMU said: [Error] error_at")
    assert rec.times == [0.0, 0.125, 0.25]


def test_a_fatal_step_fails_and_the_instance_is_never_called_again(fmus, kernel):
    c = FmuComponent("c", fmus["Chatty"])
    result, _ = run_recorded({"c": c}, ["c.messages"], kernel, steps=6, inputs={"c": {"u": 0.0}},
                             parameters={"c": {"fail_at": 0.25, "log_every": 0}})
    assert (result.outcome, result.steps, result.error.call) == ("error", 2, "fmi2DoStep")
    assert "status Fatal" in str(result.error) and "Chatty fails on request at t = 0.250 s" in str(result.error)
    assert c._fatal and c._fmu is None


def test_log_messages_are_kept_with_their_time_status_and_category(fmus, kernel):
    c = FmuComponent("c", fmus["Chatty"])
    result, rec = run_recorded({"c": c}, ["c.messages", "c.last_status"], kernel, steps=8,
                               parameters={"c": {"log_every": 2}}, inputs={"c": {"u": 0.5}})
    assert result.outcome == "timeout"
    assert rec.column("c.messages") == [0, 0, 1, 1, 2, 2, 3, 3, 4]
    assert rec.column("c.last_status") == [0, 0, 0, 0, 1, 1, 3, 3, 0]
    # each message at the start time of the step that sent it
    assert c.fmi_log == [(0.0, 0, "logAll", "initialised"), (0.125, 0, "logAll", "step 2 at t = 0.250 s, u = 0.5"),
                         (0.375, 1, "logStatusWarning", "step 4 at t = 0.500 s, u = 0.5"),
                         (0.625, 3, "logStatusError", "step 6 at t = 0.750 s, u = 0.5"),
                         (0.875, 0, "logAll", "step 8 at t = 1.000 s, u = 0.5")]
    assert c.fmi_message_counts == {"OK": 3, "Warning": 1, "Error": 1} and c.fmi_log_dropped == 0


@pytest.mark.parametrize("name", ["Terminator", "CTerminator"])
def test_an_fmu_ending_the_simulation_ends_the_run_at_its_last_successful_time(fmus, kernel, name):
    """The step from 0.25 is refused (fmi2Discard, fmi2Terminated): the run ends there, normally."""
    t = FmuComponent("t", fmus[name])
    result, rec = run_recorded({"t": t}, ["t.y", "t.steps"], kernel, steps=8, parameters={"t": {"stop_at": 0.25}},
                               inputs={"t": {"u": 1.0}}, record_every=3)
    assert (result.outcome, result.stopped_by, result.steps, result.end_time, result.error) == \
        ("terminated", "t", 2, 0.25, None)
    ended = result.extra["terminated"]
    assert ended == {"component": "t", "fmu_time": 0.25,
                     "detail": "[Discard] stop_at = 0.25 s reached at t = 0.250000 s: the simulation ends here"}
    assert rec.times == [0.0, 0.25] and rec.column("t.y") == [1.0, 1.25] and rec.column("t.steps") == [0, 2]


def test_a_discard_without_the_end_of_the_simulation_is_an_error(fmus):
    """Warner's fmi2Discard status read as a refused step (the FMU says nothing of an end): a failure."""
    w = FmuComponent("w", fmus["Warner"])
    try:
        w.setup(0.0, STEP)
        w.enter_initialization()
        w.exit_initialization()
        w.bind(["u"], ["y"])
        with pytest.raises(ComponentError) as e:
            w._check(2, "fmi2DoStep")
        assert str(e.value) == ("component 'w': fmi2DoStep failed at t = 0.000 s: status Discard without "
                                "fmi2Terminated: the FMU refused the step, and teleop's fixed-step master cannot "
                                "repeat it with a smaller one")
        with pytest.raises(ComponentError, match="fmi2GetReal failed at t = 0.000 s: status Discard$"):
            w._check(2, "fmi2GetReal")
        w._check(1, "fmi2SetReal")
        assert w.fmi_status_counts == {("fmi2SetReal", "Warning"): 1} and not w._fatal
        with pytest.raises(ComponentError, match="status 9$"):
            w._check(9, "fmi2SetReal")
        assert w._fatal                          # fmi2Fatal or worse: no further call (close frees nothing)
    finally:
        w.close()


def test_a_component_before_the_one_ending_the_run_has_its_typed_outputs_put_back(fmus, kernel):
    """a (Types) steps before t (Terminator), which refuses the step from 0.25: the last row is the system at
    0.25, so a's Integer and Boolean outputs are those after its second step, not its third."""
    a, t = FmuComponent("a", fmus["Types"]), FmuComponent("t", fmus["Terminator"])
    result, rec = run_recorded({"a": a, "t": t}, ["a.count", "a.flag_out", "a.y", "t.steps"], kernel,
                               connections=["a.y -> t.u"], steps=8, parameters={"t": {"stop_at": 0.25}},
                               inputs={"a": {"u": 1.0, "n": 0, "flag": True, "text": "", "mode": 1}},
                               record_every=3)    # the last row is taken after the refused step (tick 2)
    assert (result.outcome, result.steps) == ("terminated", 2)
    assert rec.times == [0.0, 0.25]
    assert rec.column("a.count") == [10, 12] and rec.column("a.flag_out") == [1, 1]
    assert rec.column("a.y") == [2.0, 2.25] and rec.column("t.steps") == [0, 2]


def test_an_fmu_without_inputs_is_timed_without_a_set(fmus, kernel):
    w = FmuComponent("w", fmus["Warner"])
    result, rec = run_recorded({"w": w}, ["w.y"], kernel, steps=3, parameters={"w": {"warn_every": 0}},
                               inputs={"w": {"u": 0.5}})
    timed = result.extra["profile"]["components"]["w"]
    assert {"do_step_us", "get_us"} <= set(timed) and "set_us" not in timed
    assert rec.column("w.y") == [0.5, 0.625, 0.75, 0.875]


def _own_copy(source: Path, target: Path, comment: bytes, rename: tuple[str, str] = ("", "")) -> Path:
    """``source`` with a zip comment of its own (content of its own: no other test shares its unpacked folder),
    with ``rename[0]`` in its entries' names replaced by ``rename[1]`` when given."""
    with zipfile.ZipFile(source) as src, zipfile.ZipFile(target, "w") as dst:
        for item in src.infolist():
            name = item.filename.replace(*rename) if rename[0] else item.filename
            dst.writestr(name, src.read(item))
        dst.comment = comment
    return target


def test_an_fmu_is_unpacked_again_when_its_unpacked_folder_is_gone(fmus, tmp_path, monkeypatch):
    """The cache cleared, then moved ($TELEOP_FMU_CACHE), in one process: each setup unpacks where the cache
    is now when the folder is not there."""
    import shutil

    from teleop_common.cache import cache_root

    own = _own_copy(fmus["Warner"], tmp_path / "Own.fmu", b"unpacked again")
    for cache, cleared in (("cache", False), ("cache", True), ("another-cache", False)):
        monkeypatch.setenv("TELEOP_FMU_CACHE", str(tmp_path / cache))
        folder = cache_root() / "unpacked" / file_sha256(own)[:16]
        if cleared:
            shutil.rmtree(folder)
        w = FmuComponent("w", own)
        try:
            w.setup(0.0, STEP)
            w.enter_initialization()
            w.exit_initialization()
            assert w.get_values(["y", "stop_at"]) == [0.0, -1.0]
            assert Path(w._fmu.unzipDirectory) == folder and (folder / "modelDescription.xml").is_file()
        finally:
            w.close()


@pytest.mark.parametrize("name", ["Warner", "Feedthrough3"])
def test_an_fmu_whose_library_cannot_be_loaded_fails_its_setup_naming_the_component(tmp_path, name):
    from orchestrator.engine.fmu3_component import open_fmu

    # the library under another name than the model identifier: fmpy finds none to load
    broken = _own_copy(built_fmu(name), tmp_path / f"{name}.fmu", b"no library", rename=(f"/{name}.", "/Other."))
    c = open_fmu("w", broken)
    try:
        with pytest.raises(ComponentError) as e:
            c.setup(0.0, STEP)
        assert (e.value.component, e.value.call, e.value.time) == ("w", "load library", None)
        assert str(e.value).startswith("component 'w': load library failed: Cannot find shared library ")
        assert c._fmu is None and not c._fatal
    finally:
        c.close()


def test_an_fmi3_model_descriptions_types_are_read_as_the_fmi2_types_they_stand_for():
    from fmpy import read_model_description

    ports = ports_of(read_model_description(str(built_fmu("Types3"))))
    assert list(ports) == ["gain", "offset", "invert", "prefix", "stop_at", "u", "n", "flag", "text", "y", "count",
                           "flag_out", "text_out"]                       # not the independent variable time
    assert [ports[n].type for n in ("gain", "offset", "invert", "prefix")] == ["Real", "Integer", "Boolean", "String"]
    assert ports["n"] == PortSpec("n", "input", "Integer", None, "Int32 input", "0")
    assert ports["y"] == PortSpec("y", "output", "Real", None, "gain * u + t", None)


def test_a_failure_says_the_last_five_things_the_fmu_said_that_were_not_ok(fmus):
    c = FmuComponent("c", fmus["Chatty"])
    result, _ = run_recorded({"c": c}, ["c.messages"], "python", steps=8, inputs={"c": {"u": 0.5}},
                             parameters={"c": {"log_every": 1, "fail_at": 0.75}})
    said = str(result.error).split("; the FMU said: ")[1].split(" | ")
    assert said[:4] == ["[Warning] step 2 at t = 0.250 s, u = 0.5", "[Error] step 3 at t = 0.375 s, u = 0.5",
                        "[Warning] step 5 at t = 0.625 s, u = 0.5", "[Error] step 6 at t = 0.750 s, u = 0.5"]
    assert len(said) == 5 and said[4].startswith("[Fatal] Fatal py exception encountered: [doStep]")


@pytest.mark.parametrize("bound", [(["u"], ["y"]), (["u"], []), ([], ["y"])], ids=["both", "inputs", "outputs"])
def test_an_error_from_set_or_get_real_names_the_call_and_what_the_fmu_said(fmus, bound):
    """Warner answers fmi2Error to a value reference it does not have: here the bound one, changed after bind
    (the per-step calls use the arrays bind made), so each call's own status check is what reports it."""
    w = FmuComponent("w", fmus["Warner"])
    try:
        w.setup(0.0, STEP)
        w.set_parameters({"warn_every": 0})
        w.enter_initialization()
        w.exit_initialization()
        w.bind(*bound)
        w.advance(0.0, STEP)                           # all well first
        first = "fmi2SetReal" if bound[0] else "fmi2GetReal"
        (w.fmi_in_args if bound[0] else w.fmi_out_args)[0][0] = 99
        for call in (lambda: w.advance(STEP, STEP), w.push_inputs if bound[0] else w.pull_outputs):
            with pytest.raises(ComponentError) as e:
                call()
            assert (e.value.component, e.value.call) == ("w", first)
            assert f"status Error; the FMU said: [Error] {first}: no variable of this type with value reference 99" \
                in str(e.value)
    finally:
        w.close()


def test_log_messages_beyond_the_limit_are_counted_not_kept(fmus, monkeypatch):
    from orchestrator.engine import fmu_component

    monkeypatch.setattr(fmu_component, "LOG_LIMIT", 3)
    c = FmuComponent("c", fmus["Chatty"])
    run_recorded({"c": c}, ["c.messages"], "python", steps=8, parameters={"c": {"log_every": 2}},
                 inputs={"c": {"u": 0.5}})
    assert len(c.fmi_log) == 3 and c.fmi_log_dropped == 2
    assert c.fmi_message_counts == {"OK": 3, "Warning": 1, "Error": 1}


# --- Faulty: every FMI call failing on request (tests/fmus/c/faulty.c: the request is in the instance name) ------
@pytest.fixture(scope="module")
def faulty_fmu() -> Path:
    return built_fmu("Faulty")


def faulty(path: Path, *rules: str, name: str = "f") -> FmuComponent:
    """A Faulty instance whose instance (and component) name asks for ``rules`` ('fmi2DoStep=3@2', 'quiet')."""
    return FmuComponent(";".join((name, *rules)), path)


def said(call: str, status: str, n: int = 1) -> str:
    """What Faulty logs when ``call`` answers ``status`` on request (its ``n``-th call)."""
    return f"{call} answers {status} on request (call {n})"


def test_faultys_ports_carry_bounds_starts_and_the_unit_of_their_declared_type(faulty_fmu):
    ports = ports_of(FmuComponent("f", faulty_fmu).md)
    assert ports["u"] == PortSpec("u", "input", "Real", "m/s", "Real input", "1.5", min=-8.0, max=8.0)
    assert ports["gain"] == PortSpec("gain", "parameter", "Real", None, "y = gain * u + time", "2.0", min=0.5, max=4.0)
    assert ports["k"] == PortSpec("k", "input", "Integer", None, "Integer input", "3", min=-100.0, max=100.0)
    assert ports["y"] == PortSpec("y", "output", "Real", None, "gain * u + time at the end of the step")
    assert (ports["s"].start, ports["b"].start, ports["b"].min, ports["b"].max) == ("hi", "true", None, None)


def test_an_fmu_without_co_simulation_is_refused(faulty_fmu, tmp_path):
    me = tmp_path / "OnlyME.fmu"
    with zipfile.ZipFile(faulty_fmu) as src, zipfile.ZipFile(me, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = re.sub(rb"<CoSimulation [^>]*/>", b'<ModelExchange modelIdentifier="Faulty"/>', data)
            dst.writestr(item, data)
    with pytest.raises(ComponentError) as e:
        FmuComponent("m", me)
    assert str(e.value) == f"component 'm': load failed: {me} is not a co-simulation FMU"


@pytest.mark.parametrize("call, status", [("fmi2Instantiate", 3), ("fmi2SetupExperiment", 3),
                                          ("fmi2SetupExperiment", 4), ("fmi2EnterInitializationMode", 3),
                                          ("fmi2ExitInitializationMode", 4), ("fmi2Terminate", 3)])
def test_a_life_cycle_call_that_fails_names_itself_and_what_the_fmu_said(faulty_fmu, call, status):
    f = faulty(faulty_fmu, f"{call}={status}")
    life = [("fmi2Instantiate", lambda: f.setup(0.0, STEP)), ("fmi2EnterInitializationMode", f.enter_initialization),
            ("fmi2ExitInitializationMode", f.exit_initialization), ("fmi2Terminate", f.terminate)]
    try:
        for name, action in life:
            if name == call or (call == "fmi2SetupExperiment" and name == "fmi2Instantiate"):
                with pytest.raises(ComponentError) as e:
                    action()
                break
            action()
        fmpy = ("Failed to instantiate model" if call == "fmi2Instantiate"
                else f"{call} failed with status {status} ({'error' if status == 3 else 'fatal'}).")
        word = "fmi2Error" if status == 3 else "fmi2Fatal"
        assert (e.value.component, e.value.call, e.value.time) == (f.name, call, None)
        assert e.value.detail == f"{fmpy}; the FMU said: [{word[4:]}] {said(call, word)}"
        assert f._fatal is (status == 4)         # fmpy's exception carries the status: Fatal, no call after it
    finally:
        f.close()
    assert f._fmu is None


@pytest.mark.parametrize("call, names, values", [
    ("fmi2GetReal", ["y"], None), ("fmi2GetInteger", ["n"], None), ("fmi2GetBoolean", ["b_out"], None),
    ("fmi2GetString", ["s_out"], None), ("fmi2SetReal", ["u"], [1.0]), ("fmi2SetInteger", ["k"], [2]),
    ("fmi2SetBoolean", ["b"], [False]), ("fmi2SetString", ["s"], ["x"])])
def test_a_get_or_set_that_fails_names_its_call(faulty_fmu, call, names, values):
    f = faulty(faulty_fmu, f"{call}=3")
    try:
        f.setup(0.0, STEP)
        f.enter_initialization()
        with pytest.raises(ComponentError) as e:
            f.get_values(names) if values is None else f.set_values(names, values)
        assert (e.value.call, e.value.time) == (call, None)
        assert e.value.detail.endswith(f"; the FMU said: [Error] {said(call, 'fmi2Error')}")
    finally:
        f.close()


def test_faulty_asked_for_nothing_starts_at_its_start_values_and_steps_its_law(faulty_fmu):
    """setupExperiment's start time is the FMU's time; every bound input starts at its start value; a step size
    that changes is given to fmi2DoStep; noSetFMUStatePriorToCurrentPoint is true."""
    f = faulty(faulty_fmu)
    try:
        f.setup(1.0, STEP)
        f.enter_initialization()
        assert f.get_values(["y", "n", "b_out", "s_out", "prior"]) == [4.0, 3, False, "hi!", -1]
        f.exit_initialization()
        f.bind(["u", "k", "b", "s"], ["y", "n", "b_out", "s_out", "prior"])
        assert list(f.inputs) == [1.5] and list(f.buffer("Integer", False)) == [3]
        assert list(f.buffer("Boolean", False)) == [1] and list(f.buffer("String", False)) == [b"hi"]
        f.advance(1.0, STEP)
        assert list(f.outputs) == [4.125] and list(f.buffer("Integer", True)) == [4, 1]
        assert list(f.buffer("Boolean", True)) == [0] and list(f.buffer("String", True)) == [b"hi!"]
        f.buffer("Boolean", False)[0] = 0
        f.buffer("String", False)[0] = b"yo"
        f.advance(1.0 + STEP, STEP)
        assert list(f.outputs) == [4.25] and list(f.buffer("Integer", True)) == [5, 1]
        assert list(f.buffer("Boolean", True)) == [1] and list(f.buffer("String", True)) == [b"yo!"]
        assert f.reader(["n", "y", "b_out"])() == [5, 4.25, True] and f.reader(["n", "prior"])() == [5, 1]
    finally:
        f.close()


@pytest.mark.parametrize("inputs, outputs", [(["u"], []), ([], ["y"]), (["u"], ["y"])],
                         ids=["inputs", "outputs", "both"])
def test_the_separate_per_step_calls_give_a_changed_step_size_and_the_prior_flag(faulty_fmu, inputs, outputs):
    f = faulty(faulty_fmu)
    try:
        f.setup(0.0, STEP)
        f.enter_initialization()
        f.exit_initialization()
        f.bind(inputs, outputs)
        f.push_inputs()
        f.do_step(0.0, STEP)
        f.pull_outputs()
        f.do_step(STEP, 2 * STEP)              # a step of another size: the FMU's time is 3/8
        assert f.get_values(["y", "prior", "n"]) == [3.375, 1, 5]
        assert list(f.outputs) == ([3.125] if outputs else [])
    finally:
        f.close()


PER_STEP = ["fmi2SetReal", "fmi2DoStep", "fmi2GetReal", "fmi2SetInteger", "fmi2GetInteger", "fmi2SetBoolean",
            "fmi2GetBoolean", "fmi2SetString", "fmi2GetString"]


def faulty_chain(path: Path, rules: Sequence[str], kernel: str, steps: int = 4) -> tuple[Any, Recorder, FmuComponent,
                                                                                  FmuComponent]:
    """clock -> a (Faulty) -> b (Faulty): every type set and got each step (a's outputs got, b's inputs set);
    ``rules`` of fmi2Get<Type> asked of a, the others of b; b's y, n and b_out recorded."""
    gets = [r for r in rules if r.startswith("fmi2Get")]
    c, a = clock("c"), faulty(path, *gets, name="a")
    b = faulty(path, *(r for r in rules if r not in gets), name="b")
    result, rec = run_recorded({"c": c, a.name: a, b.name: b}, [f"{b.name}.{v}" for v in ("y", "n", "b_out")],
                               kernel, connections=[f"c.t -> {a.name}.u", *(
                                   f"{a.name}.{src} -> {b.name}.{dst}" for src, dst in
                                   (("y", "u"), ("n", "k"), ("b_out", "b"), ("s_out", "s")))],
                               steps=steps, inputs={a.name: {"k": 3, "b": True, "s": "hi"}})
    return result, rec, a, b


def test_every_per_step_call_that_warns_is_counted_under_its_name(faulty_fmu, kernel):
    """Each per-step call answers fmi2Warning from its fifth call on (after the initialisation's): the run goes
    on, every warning counted under the call that gave it, the values as without."""
    rules = [f"{call}=1@{2 if call == 'fmi2DoStep' else 5}" for call in PER_STEP]
    result, rec, a, b = faulty_chain(faulty_fmu, rules, kernel)
    assert (result.outcome, result.steps, result.error) == ("timeout", 4, None)
    # the initialisation's calls go through fmpy (which lets a Warning pass): a's four gets and b's four sets each
    # answered 2 of them; then one get and one set per step, read or written once more after bind
    assert a.fmi_status_counts == {(call, "Warning"): 3 for call in PER_STEP if call.startswith("fmi2Get")}
    assert b.fmi_status_counts == {**{(call, "Warning"): 2 for call in PER_STEP if call.startswith("fmi2Set")},
                                   ("fmi2DoStep", "Warning"): 3}
    _, plain, _, p = faulty_chain(faulty_fmu, [], kernel)
    assert p.fmi_status_counts == {}
    for v in ("y", "n", "b_out"):
        assert rec.column(f"{b.name}.{v}") == plain.column(f"{p.name}.{v}")
    # a.y = 2 c.t + t, b.y = 2 a.y + t; b.n = a.n + b's steps = 3 + 2 * steps; b.b_out = not a.b_out = b
    assert plain.column("b.y") == [0.0, 0.875, 1.75, 2.625, 3.5]
    assert plain.column("b.n") == [3, 5, 7, 9, 11] and plain.column("b.b_out") == [1, 1, 1, 1, 1]


@pytest.mark.parametrize("call", PER_STEP)
def test_every_per_step_call_that_fails_ends_the_run_naming_it(faulty_fmu, kernel, call):
    result, rec, a, b = faulty_chain(faulty_fmu, [f"{call}=3@5"], kernel, steps=6)
    owner = a if call.startswith("fmi2Get") else b
    assert result.outcome == "error" and (result.error.component, result.error.call) == (owner.name, call)
    assert said(call, "fmi2Error", 5) in str(result.error) and "status Error" in str(result.error)
    assert result.error.time is not None and result.steps >= 1 and not owner._fatal


ENDS = {"": (0.3125, f"[Discard] {said('fmi2DoStep', 'fmi2Discard', 3)}"),
        "quiet": (0.3125, "fmi2DoStep returned fmi2Discard with fmi2Terminated true"),
        "quiet;odd": (0.3125, "[6] status six"),                  # the last message not OK, though OK ones follow
        "last=none": (0.25, f"[Discard] {said('fmi2DoStep', 'fmi2Discard', 3)}"),
        "last=nan": (0.25, f"[Discard] {said('fmi2DoStep', 'fmi2Discard', 3)}"),
        "fmi2GetRealStatus=3": (0.25, f"[Error] {said('fmi2GetRealStatus', 'fmi2Error')}")}


@pytest.mark.parametrize("rule", list(ENDS), ids=[r.replace(";", "+") or "plain" for r in ENDS])
def test_an_fmu_ending_the_run_says_when_as_far_as_it_can(faulty_fmu, kernel, rule):
    """The third step answers fmi2Discard with fmi2Terminated: the FMU's fmi2LastSuccessfulTime (halfway
    through it) where it gives one, else the step's start; its last message not OK, else what happened."""
    f = faulty(faulty_fmu, "fmi2DoStep=2@3", *(rule.split(";") if rule else []))
    result, rec = run_recorded({f.name: f}, [f"{f.name}.y"], kernel, steps=6,
                               inputs={f.name: {"u": 0.5, "k": 1, "b": False, "s": "x"}})
    fmu_time, detail = ENDS[rule]
    assert (result.outcome, result.stopped_by, result.steps, result.error) == ("terminated", f.name, 2, None)
    assert result.extra["terminated"] == {"component": f.name, "fmu_time": fmu_time, "detail": detail}
    # the run ends at the time the FMU reported, with a last row there when it is off the grid
    ended = [fmu_time] if fmu_time != 0.25 else []
    assert result.end_time == fmu_time and rec.times == [0.0, 0.125, 0.25, *ended]
    assert rec.column(f"{f.name}.y") == [1.0, 1.125, 1.25, *(1.25 for _ in ended)]


@pytest.mark.parametrize("rule", ["ends=no", "fmi2GetBooleanStatus=3"])
def test_a_discard_the_fmu_does_not_say_ends_the_simulation_fails_the_step(faulty_fmu, kernel, rule):
    f = faulty(faulty_fmu, "fmi2DoStep=2@3", rule)
    result, _ = run_recorded({f.name: f}, [f"{f.name}.y"], kernel, steps=6,
                             inputs={f.name: {"u": 0.5, "k": 1, "b": False, "s": "x"}})
    assert (result.outcome, result.steps, result.error.call, result.error.time) == ("error", 2, "fmi2DoStep", 0.25)
    assert result.error.detail.startswith("status Discard without fmi2Terminated: the FMU refused the step")
    assert not f._fatal


def test_a_fatal_step_of_a_c_fmu_leaves_the_instance_alone(faulty_fmu, kernel):
    f = faulty(faulty_fmu, "fmi2DoStep=4@2")
    result, _ = run_recorded({f.name: f}, [f"{f.name}.y"], kernel, steps=4,
                             inputs={f.name: {"u": 0.5, "k": 1, "b": False, "s": "x"}})
    assert (result.outcome, result.steps, result.error.call) == ("error", 1, "fmi2DoStep")
    assert result.error.detail == f"status Fatal; the FMU said: [Fatal] {said('fmi2DoStep', 'fmi2Fatal', 2)}"
    assert f._fatal and f._fmu is None


def test_odd_log_messages_are_kept_as_they_came_and_quoted_cleaned(faulty_fmu):
    """An empty message and category, a status no FMI version has (named by its number), bytes that are no
    UTF-8 replaced, runs of spaces kept in the log and folded in what a failure quotes."""
    f = faulty(faulty_fmu, "odd", "fmi2SetupExperiment=3")
    try:
        with pytest.raises(ComponentError) as e:
            f.setup(0.0, STEP)
    finally:
        f.close()
    assert f.fmi_log == [(0.0, 1, "", ""), (0.0, 6, "logAll", "status six"),
                         (0.0, 0, "log\ufffd", "caf\ufffd  with   spaces"),
                         (0.0, 3, "logStatusError", said("fmi2SetupExperiment", "fmi2Error"))]
    assert f.fmi_message_counts == {"OK": 1, "Warning": 1, "6": 1, "Error": 1}
    assert e.value.detail.endswith("; the FMU said: [Warning]  | [6] status six | "
                                   f"[Error] {said('fmi2SetupExperiment', 'fmi2Error')}")
    assert f._messages[2] == "[OK] caf\ufffd with spaces"


def test_at_most_the_last_200_messages_are_kept_for_a_failure(fmus):
    c = FmuComponent("c", fmus["Chatty"])
    run_recorded({"c": c}, ["c.messages"], "python", steps=400, parameters={"c": {"log_every": 1}},
                 inputs={"c": {"u": 0.5}})
    assert len(c.fmi_log) == 401 and len(c._messages) == 200 
    assert c._messages[0] == "[Warning] step 101 at t = 12.625 s, u = 0.5"    # the OK ones after 50 not kept
    assert c._messages[-1] == "[Error] step 399 at t = 49.875 s, u = 0.5"


def test_a_fast_read_that_warns_is_counted_and_one_that_fails_names_its_call(faulty_fmu):
    f = faulty(faulty_fmu, "fmi2GetInteger=1@2", "fmi2GetReal=3@3", "fmi2GetBoolean=3@2")
    try:
        f.setup(0.0, STEP)
        f.enter_initialization()
        f.exit_initialization()
        one, two = f.reader(["n"]), f.reader(["y", "n"])
        assert one() == [3] and f.fmi_status_counts == {}                 # fmi2GetInteger's first call: OK
        assert one() == [3] and two() == [3.0, 3] and two() == [3.0, 3]    # its 2nd, 3rd, 4th: Warning
        assert f.fmi_status_counts == {("fmi2GetInteger", "Warning"): 3}
        flag = f.reader(["b_out"])
        assert flag() == [False]                                            # fmi2GetBoolean's first call: OK
        for read, call, n in ((two, "fmi2GetReal", 3), (flag, "fmi2GetBoolean", 2)):
            with pytest.raises(ComponentError) as e:
                read()
            assert (e.value.component, e.value.call, e.value.time) == (f.name, call, 0.0)
            assert e.value.detail.startswith("status Error; the FMU said: [Warning] fmi2GetInteger answers")
            assert e.value.detail.endswith(f" | [Error] {said(call, 'fmi2Error', n)}")
    finally:
        f.close()


def _described(source: Path, target: Path, edit: Any) -> Path:
    """``source`` with its modelDescription.xml passed through ``edit(bytes) -> bytes``."""
    from testfmus import edited_zip

    return edited_zip(source, target, lambda name, data: edit(data) if name == "modelDescription.xml" else data)


def test_the_default_experiment_is_the_model_descriptions_as_numbers(faulty_fmu, fmus, tmp_path):
    from orchestrator.core.component import DefaultExperiment

    assert FmuComponent("f", faulty_fmu).default_experiment() == DefaultExperiment("Faulty.fmu", 0.0, 1.0, 0.125)
    assert FmuComponent("t", fmus["Types"]).default_experiment() == DefaultExperiment("Types.fmu", 0.0, None, 0.001)
    tolerant = _described(faulty_fmu, tmp_path / "Tolerant.fmu", lambda xml: xml.replace(
        b'<DefaultExperiment startTime="0.0" stopTime="1.0"', b'<DefaultExperiment tolerance="1e-06" stopTime="2.5"'))
    assert FmuComponent("f", tolerant).default_experiment() == DefaultExperiment("Tolerant.fmu", None, 2.5, 0.125,
                                                                                 1e-06)
    none = _described(faulty_fmu, tmp_path / "None.fmu", lambda xml: re.sub(rb"<DefaultExperiment [^>]*/>", b"", xml))
    assert FmuComponent("f", none).default_experiment() is None


def test_the_message_and_status_counts_are_copies_by_status_and_by_call(faulty_fmu):
    f = faulty(faulty_fmu, "odd", "fmi2GetReal=1")
    try:
        f.setup(0.0, STEP)
        f.enter_initialization()
        f.exit_initialization()
        f.reader(["y"])()
        counts, statuses = f.message_counts(), f.status_counts()
        assert counts == {"OK": 1, "Warning": 2, "6": 1} and statuses == {("fmi2GetReal", "Warning"): 1}
        counts.clear(), statuses.clear()
        assert f.message_counts() == {"OK": 1, "Warning": 2, "6": 1} and f.status_counts() != {}
    finally:
        f.close()


def test_an_fmi3_arrays_extent_held_by_a_structural_parameter_is_its_start(tmp_path):
    from fmpy import read_model_description

    held = _described(built_fmu("Feedthrough3"), tmp_path / "Held.fmu", lambda xml: xml.replace(
        b'<Dimension start="3"/>', b'<Dimension valueReference="40"/>').replace(
        b"  </ModelVariables>", b'    <UInt64 name="n" valueReference="40" causality="structuralParameter" '
                                b'variability="fixed" start="4"/>\n  </ModelVariables>'))
    ports = ports_of(read_model_description(str(held)))
    assert ports["vec"].type == "Float64[4]" and "n" not in ports       # a structural parameter is no port
    assert ports_of(read_model_description(str(built_fmu("Feedthrough3"))))["vec"].type == "Float64[3]"


def test_typed_buffers_carry_negative_integers_and_strings_that_are_no_utf8(faulty_fmu):
    """Integer buffers are signed; a String read that is no UTF-8 comes back with its bad bytes replaced."""
    f = faulty(faulty_fmu)
    try:
        f.setup(0.0, STEP)
        f.enter_initialization()
        f.exit_initialization()
        f.bind(["k", "s"], ["n", "s_out"])
        f.buffer("Integer", False)[0] = -7
        f.buffer("String", False)[0] = b"caf\xe9"
        f.advance(0.0, STEP)
        assert list(f.buffer("Integer", True)) == [-6] and list(f.buffer("String", True)) == [b"caf\xe9!"]
        assert f.get_values(["s_out", "s", "n"]) == ["caf\ufffd!", "caf\ufffd", -6]
    finally:
        f.close()


def test_a_typed_binding_without_strings_gives_a_compiled_kernel_its_typed_calls(faulty_fmu):
    f = faulty(faulty_fmu)
    try:
        f.setup(0.0, STEP)
        f.enter_initialization()
        f.exit_initialization()
        f.bind(["u", "k", "b"], ["y", "n", "b_out"])
        handle = f.native_handle()
        assert handle is not None and handle.release_gil
        assert [call for _, _, _, call in handle.typed_in] == ["fmi2SetBoolean", "fmi2SetInteger"]
        assert [call for _, _, _, call in handle.typed_out] == ["fmi2GetBoolean", "fmi2GetInteger"]
        assert [list(vrs) for _, vrs, _, _ in handle.typed_in] == [[4], [2]]
    finally:
        f.close()


def test_a_failure_quotes_the_last_five_messages_not_ok(faulty_fmu):
    f = faulty(faulty_fmu, "fmi2GetInteger=1", "fmi2GetReal=3@2")
    try:
        f.setup(0.0, STEP)
        f.enter_initialization()
        f.exit_initialization()
        read = f.reader(["y", "n"])
        read()
        for _ in range(6):
            f.reader(["n"])()
        with pytest.raises(ComponentError) as e:
            read()
        quoted = e.value.detail.split("; the FMU said: ")[1].split(" | ")
        assert quoted == [f"[Warning] {said('fmi2GetInteger', 'fmi2Warning', n)}" for n in range(4, 8)] + \
            [f"[Error] {said('fmi2GetReal', 'fmi2Error', 2)}"]
        with pytest.raises(ComponentError, match="fmi2DoStep failed at t = 0.000 s: status 6; "):
            f._check(6, "fmi2DoStep")             # a status beyond fmi2Pending: named by its number
    finally:
        f.close()


def test_values_read_for_the_record_go_through_the_fmus_own_calls_under_each_kernel(faulty_fmu, kernel):
    """A parameter and an input recorded (not in the exchange buffers): read each row by fmi2GetReal and
    fmi2GetInteger, their warnings counted, a failure ending the run with the call's name."""
    columns = ["gain", "k", "n"]
    inputs = {"u": 0.5, "k": 4, "b": False, "s": "x"}
    f = faulty(faulty_fmu, "fmi2GetReal=1@3")
    result, rec = run_recorded({f.name: f}, [f"{f.name}.{c}" for c in columns], kernel, steps=4,
                               inputs={f.name: inputs})
    assert (result.outcome, result.steps) == ("timeout", 4)
    assert rec.column(f"{f.name}.gain") == [2.0] * 5 and rec.column(f"{f.name}.k") == [4] * 5
    assert rec.column(f"{f.name}.n") == [4, 5, 6, 7, 8]
    assert f.fmi_status_counts == {("fmi2GetReal", "Warning"): 3}     # rows 3 to 5: read by the record only
    f = faulty(faulty_fmu, "fmi2GetInteger=3@6")
    result, rec = run_recorded({f.name: f}, [f"{f.name}.{c}" for c in columns], kernel, steps=8,
                               inputs={f.name: inputs})
    assert (result.outcome, result.error.component, result.error.call) == ("error", f.name, "fmi2GetInteger")
    assert said("fmi2GetInteger", "fmi2Error", 6) in str(result.error) and result.error.time is not None


@pytest.mark.parametrize("inputs, outputs, call", [(["u"], [], "fmi2SetReal"), ([], ["y"], "fmi2GetReal")])
def test_a_component_with_no_inputs_or_no_outputs_makes_no_empty_call(faulty_fmu, inputs, outputs, call):
    """Both per-step Real calls warn: only the one with something to move is made."""
    f = faulty(faulty_fmu, "fmi2SetReal=1", "fmi2GetReal=1")
    try:
        f.setup(0.0, STEP)
        f.enter_initialization()
        f.exit_initialization()
        f.bind(inputs, outputs)
        for action in (lambda: f.advance(0.0, STEP), f.push_inputs, f.pull_outputs):
            action()
        assert f.fmi_status_counts == {(call, "Warning"): 2}
    finally:
        f.close()


def test_a_variable_that_is_no_port_is_set_as_its_type(faulty_fmu):
    f = faulty(faulty_fmu)
    try:
        f.setup(0.0, STEP)
        f.enter_initialization()
        f.set_values(["scratch"], [3])
        assert f.get_values(["scratch"]) == [3.0] and "scratch" not in f.ports
        with pytest.raises(ComponentError) as e:
            f.set_values(["scratch"], ["three"])
        assert str(e.value).startswith("component 'f': fmi2SetReal failed: 'scratch' is Real: ")
    finally:
        f.close()


def test_ok_messages_are_kept_for_a_failure_up_to_50(fmus):
    """Chatty logging every step: after 50 kept messages only those not OK are kept for a failure to quote."""
    c = FmuComponent("c", fmus["Chatty"])
    run_recorded({"c": c}, ["c.messages"], "python", steps=120, parameters={"c": {"log_every": 1}},
                 inputs={"c": {"u": 0.5}})
    assert len(c.fmi_log) == 121 and len(c._messages) == 98           # 18 OK among the first 50, then none
    assert sum(m.startswith("[OK]") for m in c._messages) == 18


def test_an_fmi3_ports_unit_bounds_and_enumeration_are_read_as_for_fmi2(tmp_path):
    """Feedthrough3 with a unit and bounds on one input, a unit by a declared type on another: read as FMI 2's."""
    from fmpy import read_model_description

    edited = _described(built_fmu("Feedthrough3"), tmp_path / "Units3.fmu", lambda xml: xml.replace(
        b'name="Float64_in" valueReference="1" causality="input" variability="continuous" start="0"',
        b'name="Float64_in" valueReference="1" causality="input" variability="continuous" start="0" unit="m" '
        b'min="-2" max="3" description="with a unit"').replace(
        b'name="Float32_in" valueReference="3" causality="input" variability="continuous" start="0"',
        b'name="Float32_in" valueReference="3" causality="input" variability="continuous" start="0" '
        b'declaredType="Length"').replace(
        b"<TypeDefinitions>", b'<UnitDefinitions><Unit name="m"><BaseUnit m="1"/></Unit></UnitDefinitions>\n'
                              b'  <TypeDefinitions>\n    <Float32Type name="Length" unit="m"/>'))
    ports = ports_of(read_model_description(str(edited)))
    assert ports["Float64_in"] == PortSpec("Float64_in", "input", "Real", "m", "with a unit", "0", min=-2.0, max=3.0)
    assert ports["Float32_in"] == PortSpec("Float32_in", "input", "Float32", "m", "", "0")
    items = (("Option 1", 1), ("Option 2", 2))
    assert ports["Enumeration_in"] == PortSpec("Enumeration_in", "input", "Enumeration", None, "", "1",
                                               declared_type="Option", items=items)
    assert ports["Float64_out"] == PortSpec("Float64_out", "output", "Real", None, "", None)
    assert ports["UInt64_out"].type == "UInt64" and ports["Boolean_out"].type == "Boolean"


def test_an_fmi2_port_without_a_description_has_an_empty_one(faulty_fmu, tmp_path):
    plain = _described(faulty_fmu, tmp_path / "Plain.fmu", lambda xml: xml.replace(b' description="Real input"', b""))
    assert ports_of(FmuComponent("f", plain).md)["u"].description == ""
    assert FmuComponent("f", plain).ports["k"].description == "Integer input"


def test_a_binary_is_got_and_set_as_bytes_and_a_clock_is_refused_naming_the_types_teleop_exchanges(tmp_path):
    """get_values and a reader give a Binary as bytes (its declared start, then what set_values gave: the outputs
    follow the inputs in Initialization Mode); a Clock is not exchanged, said with the types that are."""
    from orchestrator.engine.fmu3_component import open_fmu

    clocked = _described(built_fmu("Feedthrough3"), tmp_path / "Clocked.fmu", lambda xml: xml.replace(
        b"  </ModelVariables>", b'    <Clock name="tick" valueReference="40" causality="input" variability="discrete" '
                                b'intervalVariability="triggered"/>\n  </ModelVariables>'))
    f = open_fmu("f3", clocked)
    try:
        f.setup(0.0, STEP)
        f.enter_initialization()
        assert f.get_values(["Float64_out", "Binary_out", "Binary_stamp"]) == [0.0, b"\x01\x02", b"\x01\x02\x00"]
        f.set_values(["Binary_in"], [b"\xff\x00\x7f"])
        assert f.reader(["Binary_out", "Binary_sum"])() == [b"\xff\x00\x7f", 0xff + 0x7f]
        f.set_values(["Binary_in"], ["0A0b"])                  # hex text, as a scenario gives it
        assert f.get_values(["Binary_out"]) == [b"\x0a\x0b"]
        for read in (lambda: f.get_values(["Float64_out", "tick"]), lambda: f.reader(["tick"])):
            with pytest.raises(ComponentError) as e:
                read()
            assert str(e.value) == ("component 'f3': lookup failed: 'tick' in Clocked.fmu is of type Clock, "
                                    "which teleop does not exchange (Float64, Float32, Int8, UInt8, Int16, UInt16, "
                                    "Int32, UInt32, Int64, UInt64, Boolean, String, Enumeration, Binary it does)")
    finally:
        f.close()
