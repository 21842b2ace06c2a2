"""No traceback, ever: each hostile or careless input below ends with a message naming the place and the
mend, and an exit code from the one table (docs/usage.md, "Exit codes"): 0 ok, 1 run failed, 2 bad input,
3 unforeseen (a bug), 130 interrupted. The commands run in-process (``orchestrator.ui.cli.main``)."""
from __future__ import annotations

import re
import zipfile
from pathlib import Path
from typing import Callable

import pytest
from conftest import SCENARIOS, first_line, log_case

from orchestrator.engine.observers import FinalValues
from orchestrator.ui.cli import main

BASE = SCENARIOS / "position-fb-lisa-off.yaml"


def teleop(capsys: pytest.CaptureFixture, *argv: str) -> tuple[int, str]:
    """(exit code, stderr) of ``teleop ARGV`` run in this process; argparse's usage errors included."""
    try:
        code = main(list(argv))
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else 2
    err = capsys.readouterr().err
    return code, err


def a_built_fmu() -> Path:
    from fmus.provider import PROVIDER

    return Path(PROVIDER.paths(["Task"])["Task"])


def rewritten_fmu(dest: Path, change: Callable[[str, bytes], tuple[str, bytes] | None]) -> Path:
    """The Task FMU with each member passed through ``change`` (None: left out)."""
    with zipfile.ZipFile(a_built_fmu()) as src, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as out:
        for name in src.namelist():
            kept = change(name, src.read(name))
            if kept is not None:
                out.writestr(*kept)
    return dest


def flagged(path: Path, *, flag: int = 0, method: int | None = None) -> Path:
    """The archive with every member marked encrypted (flag 1) or given another compression method."""
    data = bytearray(path.read_bytes())
    for sig, flag_at, method_at in ((b"PK\x03\x04", 6, 8), (b"PK\x01\x02", 8, 10)):
        at = data.find(sig)
        while at >= 0:
            data[at + flag_at] |= flag
            if method is not None:
                data[at + method_at] = method
            at = data.find(sig, at + 4)
    path.write_bytes(bytes(data))
    return path


def uses(tmp: Path, fmu: Path) -> list[str]:
    scenario = tmp / f"uses-{fmu.stem}.yaml"
    scenario.write_text(f"components: {{m: {{fmu: ./{fmu.name}}}}}\n")
    return ["check", str(scenario)]


def case_code_reference(tmp: Path) -> list[str]:
    (tmp / "s.yaml").write_text(f'components: {{"touch {tmp / "x"}": {{adapter: "os:system"}}}}\n')
    return ["check", str(tmp / "s.yaml")]


def case_complex_key(tmp: Path) -> list[str]:
    (tmp / "s.yaml").write_text(f"extends: {BASE}\nparameters: {{[1, 2]: 3}}\n")
    return ["check", str(tmp / "s.yaml")]


def case_long_extends(tmp: Path) -> list[str]:
    (tmp / "s.yaml").write_text(f"extends: {'a' * 350}.yaml\n")
    return ["check", str(tmp / "s.yaml")]


def case_study_folder(tmp: Path) -> list[str]:
    (tmp / "folder.yaml").mkdir()
    return ["study", str(tmp / "folder.yaml")]


def case_emulate_port(tmp: Path) -> list[str]:
    return ["emulate", "lisa", "--port", "99999"]


def case_fmu_env_no_fmu(tmp: Path) -> list[str]:
    (tmp / "x.fmu").write_text("not a zip\n")
    return ["fmu-env", str(tmp / "x.fmu")]


def case_fmu_without_binaries(tmp: Path) -> list[str]:
    return uses(tmp, rewritten_fmu(tmp / "nobin.fmu", lambda n, b: None if n.startswith("binaries/") else (n, b)))


def case_fmu_encrypted(tmp: Path) -> list[str]:
    return uses(tmp, flagged(rewritten_fmu(tmp / "enc.fmu", lambda n, b: (n, b)), flag=1))


def case_fmu_compression(tmp: Path) -> list[str]:
    return uses(tmp, flagged(rewritten_fmu(tmp / "comp.fmu", lambda n, b: (n, b)), method=99))


def case_fmu_env_encrypted(tmp: Path) -> list[str]:
    return ["fmu-env", str(flagged(rewritten_fmu(tmp / "enc.fmu", lambda n, b: (n, b)), flag=1))]


def case_model_identifier_climbs(tmp: Path) -> list[str]:
    def climb(name: str, data: bytes) -> tuple[str, bytes]:
        if name == "modelDescription.xml":
            data = re.sub(rb'modelIdentifier="[^"]*"', b'modelIdentifier="../../../tmp/evil"', data)
        return name, data
    return uses(tmp, rewritten_fmu(tmp / "climb.fmu", climb))


def case_ssp_encrypted(tmp: Path) -> list[str]:
    with zipfile.ZipFile(tmp / "x.ssp", "w") as z:
        z.writestr("SystemStructure.ssd", "<x/>")
    return ["check", str(flagged(tmp / "x.ssp", flag=1))]


def case_ssp_compression(tmp: Path) -> list[str]:
    with zipfile.ZipFile(tmp / "x.ssp", "w") as z:
        z.writestr("SystemStructure.ssd", "<x/>")
    return ["check", str(flagged(tmp / "x.ssp", method=99))]


def smoke_study(tmp: Path, scenario_folder: str = f"{SCENARIOS}/", extra: str = "") -> list[str]:
    """study --check of the smoke study, its scenario template under ``scenario_folder``, ``extra`` after its seed."""
    text = (SCENARIOS / "study-smoke.yaml").read_text()
    text = text.replace('scenario: "', f'scenario: "{scenario_folder}').replace("seed: 2024\n", f"seed: 2024\n{extra}")
    (tmp / "study.yaml").write_text(text)
    return ["study", str(tmp / "study.yaml"), "--check"]


def case_long_template(tmp: Path) -> list[str]:
    return smoke_study(tmp, f"{'a' * 350}/")


def case_sweep_huge(tmp: Path) -> list[str]:
    return smoke_study(tmp, extra="sweep: {parameter: mapping.k_hmi_scale, values: [1.0, 1.0e300]}\n")


def case_sweep_negative(tmp: Path) -> list[str]:
    return smoke_study(tmp, extra="sweep: {parameter: mapping.k_hmi_scale, values: [-1, 1.0]}\n")


def case_sweep_integer(tmp: Path) -> list[str]:
    return smoke_study(tmp, extra="sweep: {parameter: lisa.counts_per_rev, values: [8192, 4294967297]}\n")


def case_scheduler_address(tmp: Path) -> list[str]:
    return ["study", str(SCENARIOS / "study-smoke.yaml"), "--scheduler", "tcp://host:notaport"]


def case_export_read_only(tmp: Path) -> list[str]:
    return ["export-ssp", str(BASE), "/proc/teleop-x.ssp"]


CASES = {   # name: (argv maker, exit code, what the message says)
    "a module:Class adapter (os:system)": (case_code_reference, 2, "names code (module:Class)"),
    "a YAML complex key": (case_complex_key, 2, "a key must be a plain name or number"),
    "extends a 350-character file name": (case_long_extends, 2, "File name too long"),
    "a study path that is a folder": (case_study_folder, 2, "give a file, not a folder"),
    "emulate lisa --port 99999": (case_emulate_port, 2, "expected a port number 0..65535"),
    "fmu-env on a file that is no FMU": (case_fmu_env_no_fmu, 2, "not a readable FMU"),
    "fmu-env on an encrypted FMU": (case_fmu_env_encrypted, 2, "is encrypted"),
    "an FMU without binaries/": (case_fmu_without_binaries, 2, "no binaries/ in the archive"),
    "an FMU member flagged encrypted": (case_fmu_encrypted, 2, "is encrypted"),
    "an FMU member of compression method 99": (case_fmu_compression, 2, "compression method 99"),
    "a modelIdentifier climbing out with ../": (case_model_identifier_climbs, 2, "is not a C name"),
    "an SSP member flagged encrypted": (case_ssp_encrypted, 2, "is encrypted"),
    "an SSP member of compression method 99": (case_ssp_compression, 2, "compression method 99"),
    "a study's scenario template of a 350-character name": (case_long_template, 2, "File name too long"),
    "a sweep point k_hmi_scale 1e300": (case_sweep_huge, 2, "is 1e+300, outside its range"),
    "a sweep point k_hmi_scale -1": (case_sweep_negative, 2, "is -1.0, outside its range"),
    "a sweep point of an Integer out of its range": (case_sweep_integer, 2, "is 4294967297, outside its range"),
    "--scheduler tcp://host:notaport": (case_scheduler_address, 2, "expected tcp://HOST:PORT"),
    "export-ssp onto a read-only filesystem": (case_export_read_only, 2, "/proc/teleop-x.ssp"),
}


@pytest.mark.parametrize("name", list(CASES))
def test_each_case_ends_with_a_located_message_and_its_exit_code(name, tmp_path, capsys):
    make, code, says = CASES[name]
    argv = make(tmp_path)
    observed, err = teleop(capsys, *argv)
    first = first_line(err)
    log_case(name, argv, code, observed, first)
    assert "Traceback" not in err and "internal error" not in err, err
    assert observed == code, err
    assert says in err, err
    assert first.startswith("teleop "), err
    assert not (tmp_path / "x").exists()


def test_final_values_after_a_failed_initialisation_adds_no_error():
    """The run failed before the observers started: the observer has nothing to read and says nothing."""
    observer = FinalValues([("task", "completion_time")])
    observer.finish("error", 0, 0.0)
    assert observer.values == {}
