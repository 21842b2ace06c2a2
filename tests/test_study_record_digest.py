"""A stored trial record carries the sha256 of its content and is checked before a resumed study reuses it:
a record edited (one number), cut short or without its digest refuses the study, naming the file and the
mend, and nothing is deleted for the user; deleting that file as the message says runs that trial again,
to the bytes of the undisturbed study. Real studies of three trials (one subject, one combination: ``small_study`` for subject 3)."""
from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest
from conftest import first_line, log_case, study_command
from test_isolate_study import small_study

from orchestrator.apps.study.model import StudyError, load_study
from orchestrator.apps.study.runner import run_study
from orchestrator.apps.study.store import DIGEST, record_digest

pytestmark = [pytest.mark.integration, pytest.mark.slow]

OUTPUTS = ("trials.csv", "combinations.csv", "practice.csv", "report.md")
EDITED = "s3-lisa-off-fb-velocity-test-01"


def run(study: Path, out: Path):
    return run_study(load_study(study).subset([3]), out, workers=1, progress=False)


@pytest.fixture(scope="module")
def clean(tmp_path_factory: pytest.TempPathFactory, built_fmus) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("digest")
    study = small_study(folder, measured=1)
    done = run(study, folder / "clean")
    assert (done.ran, done.reused) == (3, 0)
    return study, folder / "clean"


def copy_of(clean: Path, tmp_path: Path) -> Path:
    out = tmp_path / "study"
    shutil.copytree(clean, out)
    return out


def test_every_stored_record_carries_the_digest_of_its_content_and_a_resume_reuses_them(clean, tmp_path):
    study, reference = clean
    for path in (reference / "trials").glob("*.json"):
        record = json.loads(path.read_text())
        assert record[DIGEST] == record_digest(record), path.name
    out = copy_of(reference, tmp_path)
    again = run(study, out)
    assert (again.ran, again.reused) == (0, 3)
    for name in OUTPUTS:
        assert (out / name).read_bytes() == (reference / name).read_bytes(), name


def test_an_edited_number_refuses_the_resume_and_the_mend_reruns_that_trial(clean, tmp_path):
    study, reference = clean
    out = copy_of(reference, tmp_path)
    path = out / "trials" / f"{EDITED}.json"
    text = path.read_text()
    record = json.loads(text)
    tilt = record["summary"]["max_tilt_deg"]
    edited = text.replace(f'"max_tilt_deg": {json.dumps(tilt)}', f'"max_tilt_deg": {json.dumps(tilt / 2)}')
    assert edited != text
    path.write_text(edited)
    proc = subprocess.run(study_command(study, out, "--workers", "1"), capture_output=True, text=True,
                          timeout=300)
    log_case("a stored trial record with one number edited, resumed", proc.args, 2, proc.returncode,
             first_line(proc.stderr))
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert str(path) in proc.stderr and "does not match its 'record_sha256'" in proc.stderr, proc.stderr
    assert "delete this file" in proc.stderr
    assert path.read_text() == edited, "nothing is deleted or rewritten for the user"
    assert (out / "trials.csv").read_bytes() == (reference / "trials.csv").read_bytes()
    path.unlink()                                        # the mend the message gives
    again = run(study, out)
    assert (again.ran, again.reused) == (1, 2)
    for name in OUTPUTS:
        assert (out / name).read_bytes() == (reference / name).read_bytes(), name


@pytest.mark.parametrize("damage,says", [
    (lambda text: text[: len(text) // 2], "cannot be read"),
    (lambda text: json.dumps({k: v for k, v in json.loads(text).items() if k != DIGEST}, indent=2),
     f"has no '{DIGEST}'"),
    (lambda text: json.dumps({**json.loads(text), DIGEST: "0" * 64}, indent=2), "does not match"),
])
def test_a_record_cut_short_without_its_digest_or_with_another_is_refused(clean, tmp_path, damage, says):
    study, reference = clean
    out = copy_of(reference, tmp_path)
    path = out / "trials" / f"{EDITED}.json"
    damaged = damage(path.read_text())
    path.write_text(damaged)
    with pytest.raises(StudyError) as refused:
        run(study, out)
    log_case(f"a stored trial record damaged, resumed: {says}", "run_study", f"StudyError: {says}",
             f"StudyError: {says if says in str(refused.value) else 'another message'}",
             str(refused.value).splitlines()[-1])
    assert says in str(refused.value), str(refused.value)
    assert str(path) in str(refused.value) and "delete this file" in str(refused.value)
    assert path.read_text() == damaged
