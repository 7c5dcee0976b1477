"""``walkswap run --scheduler local``: the stage graph as Dask tasks, one job or several."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from run_helpers import cli, output_files, write_shot
from run_helpers import write_job as _write_job

from walkswap.errors import InputError
from walkswap.pipeline import run_job

N_FRAMES = 24

JOB = """\
input:
  pattern: {shot}/frames/shot.####.png
camera:
  file: {shot}/camera.yaml
avatar:
  rig: {rig}
matte:
  refine: true
output:
  dir: out
"""


@pytest.fixture(scope="module")
def shot(tmp_path_factory):
    return write_shot(tmp_path_factory.mktemp("dask"), n_frames=N_FRAMES, seed=5)


def write_job(root: Path, name: str) -> Path:
    return _write_job(root, name, JOB)


@pytest.fixture(scope="module")
def reference(shot):
    job = write_job(shot, "plain")
    run_job(job, progress=False)
    return output_files(job.parent / "out")


def walkswap(*args) -> subprocess.CompletedProcess:
    return cli(*args, check=False, timeout=900)


def test_a_clear_line_where_dask_is_missing(shot, monkeypatch, capsys):
    from walkswap.cli import main

    monkeypatch.setitem(sys.modules, "distributed", None)     # import fails
    job = write_job(shot, "nodask")
    assert main(["run", str(job), "--scheduler", "local"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pip install walkswap[dask]" in err, err
    assert not (job.parent / "out").exists()


def test_scheduler_argument_errors(shot, capsys):
    from walkswap.cli import main
    from walkswap.farm.dask_runner import run_on_dask

    job = write_job(shot, "args")
    assert main(["run", str(job), "--scheduler", "local", "--stage", "matte"]) == 2
    assert "leave out --scheduler" in capsys.readouterr().err
    assert main(["run", str(job), "--chunk", "8"]) == 2
    assert "--chunk needs --scheduler" in capsys.readouterr().err
    with pytest.raises(InputError, match="tcp://HOST"):
        run_on_dask([job], scheduler="somewhere:8786")
    with pytest.raises(InputError, match="given twice"):
        run_on_dask([job, job], scheduler="local")
    other = job.parent / "other.yaml"            # another job file, the same output folder
    other.write_text(job.read_text())
    with pytest.raises(InputError, match="same output folder"):
        run_on_dask([job, other], scheduler="local")


@pytest.mark.slow
def test_local_cluster_gives_the_plain_runs_outputs(shot, reference):
    job = write_job(shot, "cluster")
    proc = walkswap("run", job, "--scheduler", "local", "--workers", 2, "--chunk", 12)
    assert proc.returncode == 0, proc.stderr
    assert "matte@1013-1024: ran" in proc.stdout
    assert output_files(job.parent / "out") == reference


@pytest.mark.slow
def test_three_jobs_on_one_cluster(shot, reference):
    jobs = [write_job(shot, f"shot{k}") for k in (1, 2, 3)]
    proc = walkswap("run", *jobs, "--scheduler", "local", "--workers", 2, "-q")
    assert proc.returncode == 0, proc.stderr
    for job in jobs:
        assert output_files(job.parent / "out") == reference, job
        # all done: a plain run of each has nothing left
        assert set(run_job(job, progress=False)["stages"].values()) == {"skipped"}
