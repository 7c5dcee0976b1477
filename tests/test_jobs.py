"""``walkswap run --jobs N`` and the composite that renders the avatar itself.

A job run in 2 worker processes (its frame chunks shared out) writes the
very bytes a one-process run does; a job without render files
(``output.render: false``, the default) writes the passes, composite and
preview that one with them does; a ``--jobs 2`` run killed with SIGKILL
takes its workers with it, and its rerun ends with a one-process run's bytes
and no temporaries.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from run_helpers import cli, output_files, write_shot
from run_helpers import write_job as _write_job

from walkswap.cli import main
from walkswap.io.atomic import TMP_MARK
from walkswap.pipeline import MANIFEST_NAME, run_job

N_FRAMES = 40          # two chunks for 2 workers: 32 frames (a matte segment) and 8

JOB = """\
input:
  pattern: {shot}/frames/shot.####.png
camera:
  file: {shot}/camera.yaml
avatar:
  rig: {rig}
occlusion:
  mode: estimated
output:
  dir: out
  qc: true
{extra}"""


@pytest.fixture(scope="module")
def shot(tmp_path_factory):
    return write_shot(tmp_path_factory.mktemp("jobs"), n_frames=N_FRAMES, seed=3)


def write_job(root: Path, name: str, extra: str = "") -> Path:
    return _write_job(root, name, JOB, extra=extra)


@pytest.fixture(scope="module")
def reference(shot):
    """A one-process run (``--jobs 1``): the bytes every other way of running must give."""
    job = write_job(shot, "one")
    assert main(["run", str(job), "--jobs", "1", "-q"]) == 0
    files = output_files(job.parent / "out")
    assert len(files) > 4 * N_FRAMES
    assert not any(f.startswith("render") for f in files)       # no render files by default
    assert not any(".walkswap-cache" in f for f in files)       # the decoded frames removed
    return files


@pytest.mark.slow
def test_the_decode_cache_changes_no_byte(shot, reference):
    # the reference run read the frames back from its decode cache (an 8-bit
    # PNG shot: run.decode_cache auto); this one decodes them in every stage
    job = write_job(shot, "nocache", "run:\n  decode_cache: false\n")
    assert main(["run", str(job), "--jobs", "1", "-q"]) == 0
    assert output_files(job.parent / "out") == reference


@pytest.mark.slow
def test_two_workers_write_the_bytes_of_one(shot, reference):
    import json

    job = write_job(shot, "two")
    proc = cli("run", job, "--jobs", "2")
    assert output_files(job.parent / "out") == reference
    # the work was shared out: two chunks of the per-frame stages
    manifest = json.loads((job.parent / "out" / MANIFEST_NAME).read_text())
    for stage in ("matte", "refine", "qc", "composite"):
        assert sorted(manifest["stages"][stage]["chunks"]) == ["1001-1032", "1033-1040"], stage
    assert "composite 1033-1040: done" in proc.stdout
    assert "in 2 worker processes" in proc.stdout
    # up to date: nothing runs again, in any number of workers
    proc = cli("run", job, "--jobs", "2")
    assert "everything up to date" in proc.stdout
    # the job file's run.jobs is taken where --jobs is not given
    job3 = write_job(shot, "three", "run:\n  jobs: 2\n")
    proc = cli("run", job3)
    assert "in 2 worker processes" in proc.stdout
    assert output_files(job3.parent / "out") == reference


@pytest.mark.slow
def test_composite_without_render_files_equals_the_one_from_them(shot, reference):
    from walkswap.io import open_sequence, read_layers

    job = write_job(shot, "render", "  render: true\n")
    result = run_job(job, progress=False)
    assert result["stages"]["render"] == "ran"
    out = job.parent / "out"
    files = output_files(out)
    rendered = {k: v for k, v in files.items() if k.startswith("render")}
    assert len(rendered) == N_FRAMES
    # passes, composite PNGs, preview, mattes...: byte for byte
    assert {k: v for k, v in files.items() if k not in rendered} == reference
    # and the passes' avatar is the render files' avatar
    renders = open_sequence(str(out / "render" / "avatar.####.exr"))
    assert len(renders) == N_FRAMES
    for frame in (1005, 1030):
        render = read_layers(out / "render" / f"avatar.{frame}.exr")
        passes = read_layers(out / "passes" / f"walkswap.{frame}.exr")
        assert (render["A"] > 0).sum() > 20
        for c in "RGBA":
            assert (passes[f"avatar.{c}"] == render[c]).all()
        assert (passes["depth.Z"] == render["depth.Z"]).all()


def _children(pid: int) -> list:
    """The processes whose parent is ``pid`` (Linux /proc)."""
    kids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                kids.append(int(entry))
    return kids


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_killed_two_worker_run_takes_its_workers_and_resumes(shot, reference):
    job = write_job(shot, "killed")
    out = job.parent / "out"
    log = job.parent / "stderr.txt"
    with open(log, "wb") as err:
        proc = subprocess.Popen([sys.executable, "-m", "walkswap.cli", "run", str(job),
                                 "--jobs", "2", "-q"], stdout=subprocess.DEVNULL, stderr=err)
    try:
        deadline = time.monotonic() + 300
        # kill it while it composites
        while not any((out / "passes").glob("walkswap.*.exr")):
            assert proc.poll() is None, log.read_text()
            assert time.monotonic() < deadline
            time.sleep(0.05)
        workers = _children(proc.pid)       # the worker processes (and multiprocessing's)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=30)
    assert len(workers) >= 2
    gone = time.monotonic() + 30
    while any(_alive(p) for p in workers) and time.monotonic() < gone:
        time.sleep(0.1)
    assert not any(_alive(p) for p in workers)       # no worker writes on behind it
    assert main(["run", str(job), "--jobs", "2", "-q"]) == 0
    assert output_files(out) == reference
    assert not any(TMP_MARK in p.name for p in out.rglob("*"))


def test_jobs_must_be_a_positive_count(shot, capsys):
    job = write_job(shot, "bad")
    assert main(["run", str(job), "--jobs", "0"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--jobs" in err, err
    bad = write_job(shot, "bad_file", "run:\n  jobs: many\n")
    assert main(["run", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert "run.jobs" in err and str(bad) in err, err
    bad = write_job(shot, "bad_cache", "run:\n  decode_cache: sometimes\n")
    assert main(["run", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "run.decode_cache" in err, err


def test_chunk_sizes_follow_the_matte_segments():
    from walkswap.farm.pool import chunk_frames

    assert chunk_frames(40, 2) == 32
    assert chunk_frames(250, 2) == 32
    assert chunk_frames(1000, 2) == 128
    assert chunk_frames(250, 1) == 64
    for n, jobs in [(10, 1), (300, 3), (5000, 16)]:
        assert chunk_frames(n, jobs) % 32 == 0
