"""A Dask study contains a trial whose FMU crashes its worker: the Crash test FMU segfaults in the Dask
worker, its nanny starts the worker again and Dask retries the trial; when Dask gives the trial up
(KilledWorker) the study contains it as a pool does: once more, then an error row that is not stored, and
the other trials are the undisturbed study's, byte for byte. A real loopback cluster of two nanny-kept
workers (the scheduler gives a trial up after its second worker death, to keep this short)."""
from __future__ import annotations

import pytest
from test_study_contained_serial import CRASHED, check_contained, clean, drive  # noqa: F401 - the fixture

from orchestrator.apps.study.cluster import loopback_cluster

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.timeout(900)]


def test_a_trial_that_kills_its_dask_workers_is_an_error_row_and_the_study_goes_on(clean, tmp_path):  # noqa: F811
    study, crash_fmu, reference = clean
    out = tmp_path / "dask"
    with loopback_cluster(2, nanny=True, env={"DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "1"}) as address:
        hurt = drive(study, out, crash_fmu, crashed=CRASHED, scheduler=address)
    assert hurt.returncode == 0, hurt.stderr
    assert "Traceback" not in hurt.stderr
    assert "ran 4 reused 0 failures" in hurt.stdout, hurt.stdout
    contained = check_contained(out, reference, "dask worker died")
    assert all("KilledWorker" in e["message"] and "--workers" in e["message"] for e in contained), contained
