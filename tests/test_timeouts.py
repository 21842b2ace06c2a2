"""The wall-time limits a user gives (--trial-timeout, and the timeouts read from the environment): NaN,
infinities, zero, negative and non-numbers are refused or fall back to the default, never a limit."""
from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import first_line, log_case

from orchestrator.apps.study.executors import CLUSTER_TIMEOUT_S, TRIAL_TIMEOUT_S, cluster_timeout, trial_timeout
from orchestrator.ui.arguments import positive_seconds

SYSTEM = Path(__file__).resolve().parents[1] / "scenarios" / "system.yaml"
BAD = ["nan", "NaN", "inf", "-inf", "1e999", "0", "-1", "", "ten", "0x10"]


@pytest.mark.parametrize("text", BAD)
def test_a_timeout_that_is_no_positive_finite_number_is_refused(text: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError):
        positive_seconds(text)


def test_a_positive_finite_timeout_is_taken() -> None:
    assert positive_seconds("2.5") == 2.5 and positive_seconds("1e-3") == 1e-3


@pytest.mark.parametrize("text", BAD)
def test_a_timeout_from_the_environment_that_is_no_positive_finite_number_keeps_the_default(
        monkeypatch: pytest.MonkeyPatch, text: str) -> None:
    monkeypatch.setenv("TELEOP_TRIAL_TIMEOUT_S", text)
    monkeypatch.setenv("TELEOP_CLUSTER_TIMEOUT_S", text)
    assert trial_timeout() == TRIAL_TIMEOUT_S and cluster_timeout() == CLUSTER_TIMEOUT_S


def test_a_timeout_from_the_environment_is_taken(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("TELEOP_TRIAL_TIMEOUT_S", "7.5")
    monkeypatch.setenv("TELEOP_CLUSTER_TIMEOUT_S", "3")
    assert trial_timeout() == 7.5 and cluster_timeout() == 3.0


@pytest.mark.parametrize("text", ["nan", "inf", "-1"])
def test_run_with_a_trial_timeout_of_nan_or_inf_exits_2_naming_the_option(text: str) -> None:
    proc = subprocess.run([sys.executable, "-m", "orchestrator.ui.cli", "run", str(SYSTEM),
                           "--trial-timeout", text], capture_output=True, text=True, timeout=120)
    log_case(f"run --trial-timeout {text}", proc.args, 2, proc.returncode, first_line(proc.stderr))
    assert proc.returncode == 2 and "--trial-timeout" in proc.stderr and "Traceback" not in proc.stderr
