"""The add-on's runner outside Blender (it needs no bpy): the job the import's modal operator polls
reads the binary's `--progress json` lines, and a failure comes back as the binary's message."""

import importlib.util
import shutil
import time

import pytest

from conftest import ROOT, wingfit_bin

SAMPLE = ROOT / "examples" / "sample"


@pytest.fixture(scope="module")
def runner():
    spec = importlib.util.spec_from_file_location("wingfit_addon_runner", ROOT / "blender_addon" / "runner.py")
    m = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(m)
    return m


def test_a_job_reports_progress_while_it_runs_and_ends_with_the_fit(runner, tmp_path):
    job = runner.Job(wingfit_bin(), "run", SAMPLE / "session.toml", "--out", tmp_path / "fit")
    seen = set()
    # As the modal operator does: poll on a timer, show the task, until the process ends.
    while job.poll() is None:
        seen.add(job.progress[0])
        time.sleep(0.005)
    seen.add(job.progress[0])
    job.result()
    assert (tmp_path / "fit" / "wing.glb").is_file()
    task, done, total = job.progress
    assert total > 0 and done == total and job.fraction() == 1.0, job.progress
    assert seen - {"starting"}, "no progress line was read"
    assert job.status().startswith("wingfit: ")


def test_a_failed_job_carries_the_binarys_message(runner, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("fps = 0\n")
    job = runner.Job(wingfit_bin(), "run", bad, "--out", tmp_path / "fit")
    job.wait()
    with pytest.raises(runner.WingfitError) as e:
        job.result()
    assert str(e.value).startswith("wingfit: ") and "bad.toml" in str(e.value)
    assert not (tmp_path / "fit").exists()


def test_the_binary_is_found_or_the_setting_is_refused(runner, tmp_path, monkeypatch):
    monkeypatch.setenv("WINGFIT_BIN", wingfit_bin())
    monkeypatch.setenv("PATH", str(tmp_path))
    assert runner.find_binary("") in (wingfit_bin(), str(ROOT / "target" / "release" / "wingfit"))
    with pytest.raises(runner.WingfitError, match="preferences"):
        runner.find_binary(str(tmp_path / "nowhere" / "wingfit"))
    # Installed away from a checkout, with nothing on PATH or in $WINGFIT_BIN: the message says
    # where to put the binary.
    monkeypatch.delenv("WINGFIT_BIN")
    (tmp_path / "addon").mkdir()
    shutil.copy(ROOT / "blender_addon" / "runner.py", tmp_path / "addon" / "runner.py")
    spec = importlib.util.spec_from_file_location("wingfit_addon_runner_copy", tmp_path / "addon" / "runner.py")
    installed = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(installed)
    with pytest.raises(installed.WingfitError, match="PATH"):
        installed.find_binary("")


def test_the_import_checks_the_fit_against_its_manifest(runner, tmp_path):
    # What the import's _finish runs before it reads the fit: a whole fit passes, a fit with a file
    # from elsewhere is refused with the file's name.
    fit = tmp_path / "fit"
    runner.run(wingfit_bin(), "run", SAMPLE / "session.toml", "--out", fit)
    assert "whole" in runner.run(wingfit_bin(), "check", fit)
    (fit / "report.json").write_text((fit / "report.json").read_text().replace('"side": "right"', '"side": "left"'))
    with pytest.raises(runner.WingfitError) as e:
        runner.run(wingfit_bin(), "check", fit)
    assert "report.json" in str(e.value) and "manifest" in str(e.value)
    src = (ROOT / "blender_addon" / "capture_import.py").read_text()
    assert 'runner.run(self._binary, "check", self._fit)' in src
