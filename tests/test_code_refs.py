"""Code runs only when the user asks: a file's ``module:Class`` adapter is refused (never imported) unless
the command is given --allow-code, and even then only a Component class is taken."""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import SCENARIOS, first_line, log_case

from orchestrator.apps.paper import load_scenario
from orchestrator.core.component import ComponentError
from orchestrator.core.structure import ComponentSpec
from orchestrator.engine.registry import adapter_class, make_component
from orchestrator.formats.scenario_yaml import ScenarioError

BASE = SCENARIOS / "position-fb-lisa-off.yaml"
TESTS = Path(__file__).parent


def teleop(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.ui.cli", *args], capture_output=True, text=True,
                          cwd=cwd)


def test_check_runs_no_code_a_file_names(tmp_path):
    victim = tmp_path / "x"
    scenario = tmp_path / "hostile.yaml"
    scenario.write_text(f'components: {{"touch {victim}": {{adapter: "os:system"}}}}\n')
    for command in ("check", "run"):
        result = teleop(command, str(scenario), cwd=tmp_path)
        log_case(f"teleop {command} of a file naming os:system", result.args, 2, result.returncode,
                 first_line(result.stderr))
        assert not victim.exists(), f"teleop {command} ran os.system"
        assert result.returncode == 2, result.stderr
        assert "Traceback" not in result.stderr
        first = result.stderr.splitlines()[0]
        assert f"{scenario}:1" in result.stderr and "names code (module:Class)" in result.stderr, first
        assert "--allow-code" in result.stderr


def test_allow_code_still_takes_only_component_classes(tmp_path):
    victim = tmp_path / "x"
    scenario = tmp_path / "hostile.yaml"
    scenario.write_text(f'components: {{"touch {victim}": {{adapter: "os:system"}}, '
                        f'p: {{adapter: "subprocess:Popen"}}, b: {{adapter: "builtins:exec"}}}}\n')
    result = teleop("check", "--allow-code", str(scenario), cwd=tmp_path)
    log_case("--allow-code and os:system, subprocess:Popen, builtins:exec", result.args, 2, result.returncode,
             first_line(result.stderr))
    assert not victim.exists()
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert "is not a Component class" in result.stderr


def test_the_registry_refuses_code_unless_allowed(monkeypatch):
    monkeypatch.syspath_prepend(str(TESTS))
    with pytest.raises(KeyError, match="--allow-code"):
        adapter_class("lisa_model_adapter:LisaModelAdapter")
    assert adapter_class("lisa_model_adapter:LisaModelAdapter", allow_code=True).__name__ == "LisaModelAdapter"
    spec = ComponentSpec("c", "adapter", "os:system", {})
    with pytest.raises(ComponentError, match="names code"):
        make_component(spec)
    with pytest.raises(ComponentError, match="not a Component class"):
        make_component(spec, allow_code=True)


def test_a_refused_reference_is_not_imported(tmp_path, monkeypatch):
    (tmp_path / "side_effect_mod.py").write_text(f"open({str(tmp_path / 'imported')!r}, 'w').close()\n"
                                                 "class C: pass\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    scenario = tmp_path / "s.yaml"
    scenario.write_text(f"extends: {BASE}\ncomponents: {{lisa: {{adapter: 'side_effect_mod:C'}}}}\n")
    with pytest.raises(ScenarioError, match="names code"):
        load_scenario(scenario)
    with pytest.raises(ComponentError):
        make_component(ComponentSpec("lisa", "adapter", "side_effect_mod:C", {}))
    assert not (tmp_path / "imported").exists()


def test_check_lists_the_code_a_file_runs(tmp_path):
    shutil.copy(TESTS / "lisa_model_adapter.py", tmp_path)     # importable from the command's folder
    scenario = tmp_path / "adapter.yaml"
    scenario.write_text(f"extends: {SCENARIOS / 'position-fb-lisa-on.yaml'}\n"
                        "components: {lisa: {adapter: 'lisa_model_adapter:LisaModelAdapter'}}\n")
    refused = teleop("check", str(scenario), cwd=tmp_path)
    assert refused.returncode == 2 and "names code" in refused.stderr, refused.stderr
    allowed = teleop("check", "--allow-code", str(scenario), cwd=tmp_path)
    log_case("a Component class by module:Class, refused", refused.args, 2, refused.returncode,
             first_line(refused.stderr))
    listed = next((line.strip() for line in allowed.stdout.splitlines() if "Python code" in line), "")
    log_case("the same with --allow-code: check lists the code it runs", allowed.args, 0, allowed.returncode, listed)
    assert allowed.returncode == 0, allowed.stderr
    assert "code it runs: lisa: Python code lisa_model_adapter:LisaModelAdapter (allowed by --allow-code)" \
        in allowed.stdout
    assert "code it runs: robot: the binary of FMU" in allowed.stdout
