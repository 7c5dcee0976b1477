"""``walkswap submit --farm opencue``: the demo job as an OpenCue job spec (pyoutline's XML)."""

from __future__ import annotations

import os
import shlex
import shutil
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from walkswap.cli import main
from walkswap.demo import DEMO_SHOT, write_demo_job
from walkswap.preview import find_ffmpeg

pytest.importorskip("outline", reason="opencue-pyoutline is not installed (walkswap[opencue])")

TOKENS = "#FRAME_START#-#FRAME_END#"
# The demo job's frames (DEMO_SHOT: 100 frames from 1001), on a small picture.
FIRST, LAST = DEMO_SHOT["first_frame"], DEMO_SHOT["first_frame"] + DEMO_SHOT["n_frames"] - 1


@pytest.fixture(scope="module")
def demo_job(tmp_path_factory):
    """The demo's job file (write_demo_job) over the demo shot's frames, 1001-1100.

    Submitting reads only the job file (and the camera file it names) and the
    frame numbers on disk, so the frames here are tiny grey PNGs and the
    camera is the repository's sample camera file: rendering the real sample
    shot would take most of this test's time.
    """
    import numpy as np

    from walkswap.io import frame_path, write_image

    out = tmp_path_factory.mktemp("demo")
    frames = out / "shot" / "frames" / "shot.####.png"
    frames.parent.mkdir(parents=True)
    grey = np.full((4, 4, 3), 0.5, np.float32)
    for f in range(FIRST, LAST + 1):
        write_image(frame_path(str(frames), f), grey)
    camera = out / "shot" / "camera.yaml"
    shutil.copyfile(Path(__file__).resolve().parents[1] / "samples" / "camera.yaml", camera)
    return write_demo_job(out, {"frames": str(frames), "camera": str(camera)})


def _spec(capsys, argv) -> ET.Element:
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert out.startswith("<?xml")
    return ET.fromstring(out.split("?>", 1)[1].split(">", 1)[1])   # past the DOCTYPE


def _layers(spec) -> dict:
    layers = {}
    for layer in spec.find("job").find("layers"):
        layers[layer.get("name")] = {"range": layer.findtext("range"),
                                     "chunk": int(layer.findtext("chunk")),
                                     "cmd": shlex.split(layer.findtext("cmd"))}
    return layers


def _depends(spec) -> set:
    return {(d.findtext("deplayer"), d.findtext("onlayer"), d.get("type"))
            for d in spec.find("depends")}


def _reachable(deps, start) -> set:
    """Layers that ``start`` waits on, directly or not."""
    seen, todo = set(), [start]
    while todo:
        name = todo.pop()
        for dep, on, _kind in deps:
            if dep == name and on not in seen:
                seen.add(on)
                todo.append(on)
    return seen


def test_demo_job_spec_has_the_stage_layers_ranges_chunks_and_dependencies(demo_job, capsys):
    spec = _spec(capsys, ["submit", str(demo_job), "--farm", "opencue", "--chunk", "25",
                          "--dry-run"])
    job = os.path.abspath(demo_job)
    layers = _layers(spec)
    # the demo job: qc on, the refined matte (default), estimated occlusion, a preview
    # (made where ffmpeg is, as walkswap run does)
    preview = find_ffmpeg() is not None
    assert list(layers) == ["plate_chunks", "plate_merge", "matte", "track", "refine", "qc",
                            "occlusion", "render", "composite"] + ["preview"] * preview
    chunked = {"plate_chunks": "plate", "matte": "matte", "refine": "refine", "qc": "qc",
               "render": "render", "composite": "composite"}
    whole = {"plate_merge": "plate", "track": "track", "occlusion": "occlusion",
             **({"preview": "preview"} if preview else {})}
    for name, stage in chunked.items():
        assert layers[name]["range"] == f"{FIRST}-{LAST}", name
        assert layers[name]["chunk"] == 25, name
        assert layers[name]["cmd"] == ["walkswap", "run", job, "--stage", stage,
                                       "--frames", TOKENS], name
    for name, stage in whole.items():
        assert layers[name]["range"] == str(FIRST), name     # one task
        assert layers[name]["chunk"] == 1, name
        assert layers[name]["cmd"] == ["walkswap", "run", job, "--stage", stage], name

    deps = _depends(spec)
    lol, fbf = "LAYER_ON_LAYER", "FRAME_BY_FRAME"
    assert deps == {
        ("plate_merge", "plate_chunks", lol),
        ("matte", "plate_merge", lol),
        ("track", "matte", lol),
        ("refine", "matte", fbf), ("refine", "track", lol),
        ("qc", "track", lol),
        ("occlusion", "plate_merge", lol), ("occlusion", "matte", lol),
        ("occlusion", "track", lol),
        ("render", "track", lol),
        ("composite", "plate_merge", lol), ("composite", "matte", fbf),
        ("composite", "refine", fbf), ("composite", "occlusion", lol),
        ("composite", "render", fbf), ("composite", "track", lol),
    } | ({("preview", "plate_merge", lol), ("preview", "occlusion", lol),
          ("preview", "render", lol), ("preview", "composite", lol),
          # the composite over the shot's frames: its cleanup matte follows the mattes
          ("preview", "matte", lol), ("preview", "refine", lol)} if preview else set())
    # the chain: plate chunks -> plate merge -> matte -> track -> render/composite
    # chunks -> preview, each waiting on everything before it
    chain = ["plate_chunks", "plate_merge", "matte", "track", "render", "composite"] \
        + ["preview"] * preview
    for i, name in enumerate(chain[1:], 1):
        assert set(chain[:i]) <= _reachable(deps, name), name
    assert spec.find("job").get("name") == "demo_job"


def test_chunk_size_and_a_leaner_job(demo_job, capsys, tmp_path):
    text = Path(demo_job).read_text(encoding="utf-8")
    lean = tmp_path / "lean.yaml"
    shot = os.path.dirname(os.path.abspath(demo_job))
    lean.write_text(text.replace("pattern: shot/", f"pattern: {shot}/shot/")
                    .replace("file: shot/", f"file: {shot}/shot/")
                    .replace("mode: estimated", "mode: none")
                    .replace("qc: true", "qc: false\n  preview: false")
                    + "matte:\n  refine: false\n", encoding="utf-8")
    spec = _spec(capsys, ["submit", str(lean), "--dry-run", "--chunk", "30",
                          "--name", "lean", "--show", "walk", "--shot", "sh010"])
    layers = _layers(spec)
    assert list(layers) == ["plate_chunks", "plate_merge", "matte", "track", "occlusion",
                            "render", "composite"]
    assert {n: v["chunk"] for n, v in layers.items() if n in ("plate_chunks", "matte",
                                                                 "render", "composite")} \
        == dict.fromkeys(("plate_chunks", "matte", "render", "composite"), 30)
    deps = _depends(spec)
    # occlusion 'none' reads only the plate; the composite no refined matte
    assert ("occlusion", "plate_merge", "LAYER_ON_LAYER") in deps
    assert not {d for d in deps if d[0] == "occlusion" and d[1] != "plate_merge"}
    assert {on for dep, on, _ in deps if dep == "composite"} == {
        "plate_merge", "matte", "occlusion", "render", "track"}
    assert spec.findtext("show") == "walk" and spec.findtext("shot") == "sh010"
    assert spec.find("job").get("name") == "lean"


def test_bad_chunk_is_one_line(demo_job, capsys):
    assert main(["submit", str(demo_job), "--dry-run", "--chunk", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--chunk" in err[0]


def test_without_pyoutline_one_clear_line(demo_job, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "outline", None)     # import outline now fails
    assert main(["submit", str(demo_job), "--dry-run"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'walkswap[opencue]'" in err[0]


def test_submit_without_a_cuebot_is_one_line(demo_job, capsys):
    # nothing listens on port 1: pyoutline's launch fails to connect
    assert main(["submit", str(demo_job), "--cuebot", "127.0.0.1:1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "OpenCue did not take the job" in err[0], err
    assert "--dry-run" in err[0]


def test_chunks_are_cuebots_and_one_chunk_is_one_task(demo_job):
    from walkswap.farm.opencue import farm_layers
    from walkswap.jobfile import load_job

    job = load_job(demo_job)
    layers = {l.name: l for l in farm_layers(job, chunk=30)}
    # 100 frames in chunks of 30: Cuebot runs 1001-1030, ..., 1091-1100 from the one range
    assert layers["matte"].frames == tuple(range(FIRST, LAST + 1))
    assert layers["matte"].chunk == 30
    whole = {l.name: l for l in farm_layers(job, chunk=100)}
    # a chunk as long as the shot: no partials, each stage one task over every frame
    assert "plate_chunks" not in whole and whole["plate"].depends == ()
    assert all(l.frames is None and "--frames" not in l.command for l in whole.values())
    assert dict(whole["composite"].depends)["matte"] == "layer"
