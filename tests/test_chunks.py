"""Frame chunks: a job run chunk by chunk in separate processes equals a one-process run.

The plate as partial statistics merged, the per-frame stages as frame
chunks (``walkswap run JOB --stage NAME --frames A-B``), the manifest's
per-chunk records under a lock, and two runs of one job at once.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from run_helpers import cli, output_files, write_shot
from run_helpers import write_job as _write_job

from walkswap.cli import main
from walkswap.pipeline import MANIFEST_NAME, run_job, stage_graph

N_FRAMES = 40          # more than one 32-frame segment of the matte's temporal chain
FIRST = 1001
CHUNKS = [(1001, 1010), (1011, 1020), (1021, 1030), (1031, 1040)]

JOB = """\
input:
  pattern: {shot}/frames/shot.####.png
camera:
  file: {shot}/camera.yaml
avatar:
  rig: {rig}
matte:
  refine: true
occlusion:
  mode: estimated
output:
  dir: out
  qc: true
  render: true
"""


@pytest.fixture(scope="module")
def shot(tmp_path_factory):
    return write_shot(tmp_path_factory.mktemp("chunks"), n_frames=N_FRAMES, seed=3)


def write_job(root: Path, name: str) -> Path:
    return _write_job(root, name, JOB)


@pytest.fixture(scope="module")
def reference(shot):
    """A one-process run of the job: the outputs every other way of running must give."""
    job = write_job(shot, "whole")
    run_job(job, progress=False)
    files = output_files(job.parent / "out")
    assert len(files) > 5 * N_FRAMES
    return files


def at_once(argvs) -> list:
    """Start one ``walkswap`` process per argument list together; wait for all."""
    procs = [subprocess.Popen([sys.executable, "-m", "walkswap.cli", *map(str, a)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for a in argvs]
    done = []
    for p in procs:
        out, err = p.communicate(timeout=600)
        done.append((p.returncode, out, err))
    return done


def test_stage_graph_chunks_and_dependencies(shot):
    job = write_job(shot, "graph")
    tasks = stage_graph(job, chunk=10)
    ids = [t.id for t in tasks]
    assert len(ids) == len(set(ids))
    seen = set()
    for t in tasks:                      # in an order that respects the dependencies
        assert set(t.deps) <= seen, t
        seen.add(t.id)
    by = {t.id: t for t in tasks}
    assert [by[f"plate@{a}-{b}"].frames for a, b in CHUNKS] == CHUNKS
    assert set(by["plate"].deps) == {f"plate@{a}-{b}" for a, b in CHUNKS}
    for stage in ("matte", "refine", "qc", "render", "composite"):
        assert [t.frames for t in tasks if t.stage == stage] == CHUNKS
    assert by["matte@1011-1020"].deps == ("plate",)
    assert set(by["track"].deps) == {f"matte@{a}-{b}" for a, b in CHUNKS}
    assert set(by["composite@1021-1030"].deps) >= {"render@1021-1030", "refine@1021-1030",
                                                  "matte@1021-1030", "occlusion", "plate"}
    assert [t.stage for t in tasks if t.frames is None] == \
        ["plate", "track", "occlusion"] + (["preview"] if "preview" in by else [])
    assert by["render@1001-1010"].command(job) == ["run", str(job), "--stage", "render",
                                                   "--frames", "1001-1010"]
    # no chunk size: one task per stage
    assert [t.id for t in stage_graph(job)][:3] == ["plate", "matte", "track"]


@pytest.mark.parametrize("model,options", [("histogram-mode", {}),
                                           ("histogram-mode", {"refine": "center"}),
                                           ("median", {"bins": 16})])
def test_plate_partials_merge_to_the_whole_plate(shot, model, options):
    from walkswap.background import build_partial, build_plate, plate_noise
    from walkswap.io import open_sequence
    from walkswap.plugins import create_plugin

    seq = open_sequence(str(shot / "shot" / "frames" / "shot.####.png"))
    whole = create_plugin("background", model, options)
    expected = build_plate(whole, lambda: iter(seq))
    # uneven chunks, the last of one frame
    cuts = [(1001, 1013), (1014, 1020), (1021, 1039), (1040, 1040)]
    parts = [build_partial(create_plugin("background", model, options),
                           iter(open_sequence(seq.pattern, frames=f"{a}-{b}")))
             for a, b in cuts]
    merged_model = create_plugin("background", model, options)
    merged = build_plate(merged_model, lambda: iter(seq), partials=parts)
    assert np.array_equal(merged, expected)
    a, b = plate_noise(whole, expected.shape), plate_noise(merged_model, merged.shape)
    assert (a is None) == (b is None) and (a is None or np.array_equal(a, b))
    # and the partials are not all the same plate: the walker moves between chunks
    assert not np.array_equal(parts[0]["counts"], parts[1]["counts"])


def test_a_stage_alone_needs_its_upstream_done(shot, capsys):
    job = write_job(shot, "upstream")
    assert main(["run", str(job), "--stage", "render", "--frames", "1001-1010", "-q"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "'track'" in err and "--stage track" in err, err
    assert main(["run", str(job), "--frames", "1001-1010"]) == 2
    assert "--frames needs --stage" in capsys.readouterr().err
    assert main(["run", str(job), "--stage", "track", "--frames", "1001-1010"]) == 2
    assert "whole shot" in capsys.readouterr().err
    assert main(["run", str(job), "--stage", "plate", "--frames", "1-9"]) == 2
    assert "none of the shot's frames" in capsys.readouterr().err
    assert main(["run", str(job), "--stage", "mat", "-q"]) == 2
    assert "unknown stage 'mat'" in capsys.readouterr().err

    # matte for two of four chunks: the track, which needs every frame, refuses
    assert main(["run", str(job), "--stage", "plate", "-q"]) == 0
    for a, b in CHUNKS[:2]:
        assert main(["run", str(job), "--stage", "matte", "--frames", f"{a}-{b}", "-q"]) == 0
    assert main(["run", str(job), "--stage", "track", "-q"]) == 2
    assert "stage 'track' needs stage 'matte' done" in capsys.readouterr().err
    manifest = json.loads((job.parent / "out" / MANIFEST_NAME).read_text())
    assert sorted(manifest["stages"]["matte"]["chunks"]) == ["1001-1010", "1011-1020"]
    # the other two chunks complete the stage: a plain run finds it done
    for a, b in CHUNKS[2:]:
        assert main(["run", str(job), "--stage", "matte", "--frames", f"{a}-{b}", "-q"]) == 0
    result = run_job(job, stages=["plate", "matte"], progress=False)
    assert result["stages"] == {"plate": "skipped", "matte": "skipped"}


@pytest.mark.slow
def test_chunks_in_separate_processes_equal_a_one_process_run(shot, reference):
    job = write_job(shot, "chunked")
    out = job.parent / "out"
    per_chunk = "refine,qc,render,composite"
    # each wave's chunks run at once, as on a farm: they share the manifest
    waves = [[("--stage", "plate", "--frames", f"{a}-{b}") for a, b in CHUNKS],
             [("--stage", "plate")],
             [("--stage", "matte", "--frames", f"{a}-{b}") for a, b in CHUNKS],
             [("--stage", "track")],
             [("--stage", "occlusion")],
             [("--stage", per_chunk, "--frames", f"{a}-{b}") for a, b in CHUNKS],
             [("--stage", "preview")]]
    for wave in waves:
        for code, _out, err in at_once([("run", job, *args, "-q") for args in wave]):
            assert code == 0, err
    assert not (out / "partials").exists()         # merged into the plate, then removed
    assert output_files(out) == reference
    manifest = json.loads((out / MANIFEST_NAME).read_text())
    assert sorted(manifest["stages"]["render"]["chunks"]) == [f"{a}-{b}" for a, b in CHUNKS]
    # every stage counts as done: a plain run has nothing left to do
    assert set(run_job(job, progress=False)["stages"].values()) == {"skipped"}


@pytest.mark.slow
def test_two_runs_of_one_job_at_once(shot, reference):
    job = write_job(shot, "twice")
    results = at_once([("run", job), ("run", job)])
    for code, _out, err in results:
        assert code == 0 and "Traceback" not in err, err
    # the second waited for the first, stage by stage, and found each done
    text = "".join(out for _c, out, _e in results)
    assert "waiting for another run" in text and "done by another run" in text
    assert output_files(job.parent / "out") == reference


def test_a_model_without_partials_has_its_plate_computed_whole(shot):
    from walkswap.background import write_plate
    from walkswap.io import open_sequence, read_rgb

    job = write_job(shot, "nopartial")
    job.write_text(job.read_text() + "background:\n  model: temporal-mean\n")
    lines = []
    for a, b in CHUNKS[:2]:
        result = run_job(job, stages=["plate"], frames=(a, b), log=lines.append)
        assert result["stages"] == {"plate": "skipped"}
    assert any("has no partial statistics" in line for line in lines), lines
    out = job.parent / "out"
    assert not (out / "partials").exists()
    assert run_job(job, stages=["plate"], progress=False)["stages"] == {"plate": "ran"}
    expected = write_plate(open_sequence(str(shot / "shot" / "frames" / "shot.####.png")),
                           shot / "expected.exr", model="temporal-mean")
    assert np.array_equal(read_rgb(out / "cleanplate.exr"), read_rgb(shot / "expected.exr"))
    assert expected.shape == (90, 160, 3)
