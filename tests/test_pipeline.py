"""walkswap.jobfile and walkswap.pipeline: a job file run end to end, skipping, validation."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from walkswap.cleanup import read_gain
from walkswap.errors import InputError
from walkswap.jobfile import FORMATS, PASSES, load_job
from walkswap.pipeline import MANIFEST_NAME, run_job

HAVE_FFMPEG = shutil.which("ffmpeg") is not None
# the preview stage runs only where ffmpeg is installed
STAGES_RUN = ["plate", "matte", "track", "refine", "qc", "occlusion", "render", "composite"] \
    + (["preview"] if HAVE_FFMPEG else [])
PREVIEW = {"preview"} if HAVE_FFMPEG else set()
N_FRAMES = 30
FIRST = 1001

BASE_JOB = """\
input:
  pattern: {shot}/frames/shot.####.png
camera:
  file: {shot}/camera.yaml
avatar:
  rig: {rig}
output:
  dir: {out}
  qc: true
  render: true
"""


@pytest.fixture(scope="module")
def shot(tmp_path_factory):
    from walkswap.testing import synthetic_walker

    root = tmp_path_factory.mktemp("pipeline")
    paths = synthetic_walker(n_frames=N_FRAMES, width=320, height=180, occluder=True,
                             seed=1).write(root / "shot", fmt="png")
    return root, paths


def _write_job(folder: Path, *, out="out", rig=None, extra="") -> Path:
    from walkswap.avatar import default_rig_path as default_avatar_path

    folder.mkdir(parents=True, exist_ok=True)
    # relative paths: they resolve against the job file's folder
    shot_rel = os.path.relpath(folder.parent / "shot", folder)
    rig = rig or os.path.relpath(default_avatar_path(), folder)
    path = folder / "job.yaml"
    path.write_text(BASE_JOB.format(shot=shot_rel, rig=rig, out=out) + extra)
    return path


def _mtimes(folder: Path) -> dict:
    return {p: p.stat().st_mtime_ns for p in folder.rglob("*") if p.is_file()
            and p.name != MANIFEST_NAME}


@pytest.fixture(scope="module")
def first_run(shot):
    root, _paths = shot
    job = _write_job(root / "job1")
    result = run_job(job, progress=False)
    return job, result


def test_run_writes_every_output(shot, first_run):
    from walkswap.io import frame_path, read_layers, read_rgb
    from walkswap.io.images import read_image
    from walkswap.tracks import read_tracks

    _root, paths = shot
    job, result = first_run
    out = job.parent / "out"
    assert result["output"] == str(out)
    assert result["stages"] == {s: "ran" for s in STAGES_RUN}
    frames = range(FIRST, FIRST + N_FRAMES)
    for f in frames:
        for pattern in ("matte/matte.####.png", "passes/walkswap.####.exr",
                        "composite/composite.####.png", "qc/qc.####.png"):
            assert (out / frame_path(pattern, f)).is_file(), (pattern, f)
    for name in ("cleanplate.exr", "tracks.json", "tracks.bvh", "occlusion.png",
                 "qc/params.png", MANIFEST_NAME):
        assert (out / name).is_file(), name
    assert list(read_tracks(out / "tracks.json").frames) == list(frames)
    assert (out / "tracks.bvh").read_text().startswith("HIERARCHY")

    layers = read_layers(out / "passes" / "walkswap.1015.exr")
    assert set(layers) == {"R", "G", "B", "A", "cleanplate.R", "cleanplate.G", "cleanplate.B",
                           "cleanup.A", "matte.A", "avatar.R", "avatar.G", "avatar.B",
                           "avatar.A", "depth.Z", "occlusion.A", "shadow.A"}
    # the clean plate is the shot's true background (8-bit sRGB frames, half EXR)
    truth = read_rgb(paths["background"])
    plate = read_rgb(out / "cleanplate.exr")
    assert np.mean(np.abs(plate - truth)) < 0.01
    # the estimated occluder overlaps the pillar of the shot
    occ = read_image(out / "occlusion.png")[0][..., 0] > 0.5
    true_occ = read_image(paths["occluder"])[0][..., 0] > 0.5
    assert (occ & true_occ).sum() / (occ | true_occ).sum() > 0.5
    # the layering: the background (the shot's frame, the clean plate under
    # the cleanup matte) where neither avatar nor occluder (darkened by the
    # contact shadow near the feet), the background over the avatar where the
    # occluder stands, avatar where it is opaque and unoccluded
    comp = np.stack([layers[c] for c in "RGB"], axis=-1)
    cp = np.stack([layers[f"cleanplate.{c}"] for c in "RGB"], axis=-1)
    av = np.stack([layers[f"avatar.{c}"] for c in "RGB"], axis=-1)
    alpha, o = layers["avatar.A"], layers["occlusion.A"] > 0.5
    shadow, cu = layers["shadow.A"], layers["cleanup.A"][..., None]
    frame = read_rgb(frame_path(paths["frames"], 1015))
    gain = read_gain(out / "passes" / "walkswap.1015.exr")
    assert gain.shape == (3,) and np.all(np.abs(gain - 1) < 0.05), gain
    bg = frame * (1 - cu) + cp * gain * cu
    assert_allclose(layers["A"], 1.0)
    assert (alpha > 0.99).sum() > 100, "the avatar is on screen"
    assert shadow.max() > 0.2 and (shadow > 0.01).sum() > 20, "a contact shadow is cast"
    bare = (alpha == 0) & ~o
    assert_allclose(comp[bare & (shadow == 0)], bg[bare & (shadow == 0)], atol=2e-3)
    assert_allclose(comp[bare], bg[bare] * (1 - shadow[bare, None]), atol=2e-3)
    assert_allclose(comp[o], bg[o], atol=2e-3)
    assert_allclose(comp[(alpha == 1) & ~o], av[(alpha == 1) & ~o], atol=2e-3)
    # the cleanup matte covers the true walker (a clean plate where the
    # avatar does not reach) and leaves most of the frame to the frame itself
    walker = read_image(frame_path(paths["mattes"], 1015))[0][..., 0] > 0.5
    assert np.mean(cu[walker & ~true_occ, 0] == 1.0) > 0.99
    assert np.mean(cu == 0) > 0.5
    # the PNG composite is the shot's own frame, code for code, where the
    # cleanup matte, the avatar and its shadow are all 0
    own = (cu[..., 0] == 0) & (alpha == 0) & (shadow == 0)
    png = read_image(out / frame_path("composite/composite.####.png", 1015))[0]
    src = read_image(frame_path(paths["frames"], 1015))[0]
    assert own.sum() > 0.5 * own.size
    np.testing.assert_array_equal(png[own], src[own][:, :3])
    assert np.all(np.isinf(layers["depth.Z"][alpha == 0]))
    assert np.all(layers["depth.Z"][alpha == 1] > 0)
    # the shadow lies on the floor under the avatar: below the middle of the
    # frame, and never above the avatar's lowest pixel by more than its height
    rows = np.flatnonzero((shadow > 0.01).any(axis=1))
    arows = np.flatnonzero((alpha > 0).any(axis=1))
    assert rows.min() > arows.min() + 0.7 * (arows.max() - arows.min())

    if HAVE_FFMPEG:
        import cv2

        from walkswap.io.color import linear_to_srgb_codes

        assert result["files"]["preview"] == str(out / "preview.mp4")
        cap = cv2.VideoCapture(str(out / "preview.mp4"))
        try:
            assert cap.get(cv2.CAP_PROP_FPS) == pytest.approx(25.0)
            decoded = []
            while True:
                ok, bgr = cap.read()
                if not ok:
                    break
                decoded.append(bgr[..., ::-1])
        finally:
            cap.release()
        assert len(decoded) == N_FRAMES and decoded[0].shape == (180, 320, 3)
        codes = linear_to_srgb_codes(comp, 8).astype(int)
        assert np.abs(decoded[1015 - FIRST].astype(int) - codes).mean() < 3
    else:
        assert not (out / "preview.mp4").exists()


def test_second_run_does_nothing(first_run, capsys):
    job, _ = first_run
    before = _mtimes(job.parent / "out")
    result = run_job(job, progress=True)
    assert result["stages"] == {s: "skipped" for s in STAGES_RUN}
    text = capsys.readouterr().out
    for s in STAGES_RUN:
        assert f"{s}: up to date" in text
    assert _mtimes(job.parent / "out") == before


def _copy_job(first_run, folder: Path, **kwargs) -> Path:
    """A second job whose output folder starts as a copy of the first run's."""
    job, _ = first_run
    shutil.copytree(job.parent / "out", folder / "out", copy_function=shutil.copy2)
    return _write_job(folder, **kwargs)


def test_changing_only_the_avatar_reruns_render_and_composite(shot, first_run):
    from walkswap.avatar import default_rig_path as default_avatar_path

    root, _ = shot
    rig_dir = root / "rig2"
    shutil.copytree(os.path.dirname(default_avatar_path()), rig_dir)
    job = _copy_job(first_run, root / "job2", rig=os.path.relpath(rig_dir / "avatar.yaml",
                                                                  root / "job2"))
    before = _mtimes(job.parent / "out")
    result = run_job(job, progress=False)
    ran = {s for s, v in result["stages"].items() if v == "ran"}
    assert ran == {"render", "composite"} | PREVIEW
    after = _mtimes(job.parent / "out")
    changed = {p.relative_to(job.parent / "out").parts[0] for p in after
               if after[p] != before[p]}
    assert changed == {"render", "passes", "composite"} | ({"preview.mp4"} if HAVE_FFMPEG
                                                           else set())


def test_missing_output_and_output_options_rerun_composite_only(shot, first_run):
    root, _ = shot
    job = _copy_job(first_run, root / "job3")
    os.unlink(job.parent / "out" / "composite" / "composite.1010.png")
    result = run_job(job, progress=False)
    assert {s for s, v in result["stages"].items() if v == "ran"} == {"composite"}
    assert (job.parent / "out" / "composite" / "composite.1010.png").is_file()
    job.write_text(job.read_text() + "  compression: zip\n")
    result = run_job(job, progress=False)
    # the movie shows the same pixels: it is not encoded again
    assert {s for s, v in result["stages"].items() if v == "ran"} == {"composite"}
    if HAVE_FFMPEG:
        streamed = (job.parent / "out" / "preview.mp4").read_bytes()
        os.unlink(job.parent / "out" / "preview.mp4")
        result = run_job(job, progress=False)
        assert {s for s, v in result["stages"].items() if v == "ran"} == {"preview"}
        # encoded again from the PNGs on disk: the very movie encoded while
        # compositing (so a resumed run writes the same bytes)
        assert (job.parent / "out" / "preview.mp4").read_bytes() == streamed


def test_half_depth_passes_store_depth_as_half(shot, first_run):
    import OpenImageIO as oiio

    from walkswap.io import read_layers

    root, _ = shot
    job = _copy_job(first_run, root / "job_half")
    job.write_text(job.read_text() + "  depth: half\n")
    result = run_job(job, progress=False)
    assert {s for s, v in result["stages"].items() if v == "ran"} == {"composite"}
    out = job.parent / "out"

    def channel_formats(path):
        inp = oiio.ImageInput.open(str(path))
        try:
            spec = inp.spec()
            formats = spec.channelformats or (spec.format,) * spec.nchannels
            return dict(zip(spec.channelnames, (str(f) for f in formats)))
        finally:
            inp.close()

    formats = channel_formats(out / "passes" / "walkswap.1015.exr")
    assert set(formats.values()) == {"half"}, formats
    float_formats = channel_formats(first_run[0].parent / "out" / "passes" / "walkswap.1015.exr")
    assert float_formats["depth.Z"] == "float"
    # the stored depth is the render's float depth rounded to half
    render_z = read_layers(out / "render" / "avatar.1015.exr")["depth.Z"]
    z = read_layers(out / "passes" / "walkswap.1015.exr")["depth.Z"]
    seen = np.isfinite(render_z)
    assert seen.sum() > 50
    assert np.array_equal(np.isinf(z), np.isinf(render_z))
    assert np.max(np.abs(z[seen] - render_z[seen]) / render_z[seen]) <= 2.0 ** -11


def test_a_killed_runs_temporaries_are_removed_by_the_next_run(shot, first_run):
    from walkswap.io.atomic import TMP_MARK

    root, _ = shot
    job = _copy_job(first_run, root / "job_stale")
    out = job.parent / "out"
    # what SIGKILL during the composite (and during a manifest save) leaves
    stale = [out / "passes" / f".walkswap.1005.exr{TMP_MARK}k1ll3d_1.exr",
             out / "passes" / f".walkswap.1006.exr{TMP_MARK}k1ll3d_2.exr",
             out / "composite" / f".composite.1005.png{TMP_MARK}k1ll3d_3.png",
             out / f".{MANIFEST_NAME}{TMP_MARK}k1ll3d_4.json"]
    foreign = [out / "passes" / f".notes{TMP_MARK}k1ll3d_5.txt",   # not a stage's output
               out / "passes" / ".walkswap.1005.exr.bak"]
    for p in stale + foreign:
        p.write_bytes(b"\x76\x2f\x31\x01 partial")
    before = {p: p.read_bytes() for p in (out / "passes").iterdir() if not p.name.startswith(".")}
    result = run_job(job, progress=False)
    assert set(result["stages"].values()) == {"skipped"}
    assert not any(p.exists() for p in stale)
    assert all(p.exists() for p in foreign)
    assert {p: p.read_bytes() for p in before} == before
    # and where the stage reruns (an output missing), the same bytes again
    for p in stale[:2]:
        p.write_bytes(b"partial")
    os.unlink(out / "passes" / "walkswap.1005.exr")
    result = run_job(job, progress=False)
    assert {s for s, v in result["stages"].items() if v == "ran"} == {"composite"}
    assert not any(p.exists() for p in stale)
    assert {p: p.read_bytes() for p in before} == before


def test_force_reruns_everything(shot, first_run):
    root, _ = shot
    job = _copy_job(first_run, root / "job4")
    result = run_job(job, force=True, progress=False)
    assert result["stages"] == {s: "ran" for s in STAGES_RUN}


def test_defaults_and_relative_paths(shot):
    from walkswap.avatar import default_rig_path as default_avatar_path

    root, _ = shot
    folder = root / "defaults"
    folder.mkdir()
    job_path = folder / "job.yaml"
    job_path.write_text("input: {pattern: ../shot/frames/shot.####.png}\n")
    job = load_job(job_path)
    assert job.input.spec == str(root / "shot" / "frames" / "shot.####.png")
    assert job.camera.estimate and job.camera.file is None
    assert job.avatar.rig == default_avatar_path()
    assert job.output.dir == str(folder / "walkswap-out")
    assert job.output.passes == PASSES and job.output.formats == FORMATS
    assert job.output.compression == "piz" and job.output.qc is False
    assert job.output.depth == "float"
    assert job.output.preview is True
    assert job.shadow.enabled and job.shadow.strength == 0.6
    # short forms; without composite frames there is no preview by default
    job_path.write_text("input: {pattern: ../shot/frames/shot.####.png}\nshadow: false\n"
                        "output: {formats: [exr], passes: [avatar, matte]}\n")
    job = load_job(job_path)
    assert job.shadow.enabled is False and job.output.preview is False
    assert job.occlusion.mode == "estimated"
    assert job.matcher.name == "stepwise" and job.matcher.options["refine_sweeps"] == 2
    assert job.background.model == "histogram-mode"


GOOD = "input: {pattern: ../shot/frames/shot.####.png}\n"


@pytest.mark.parametrize("text, expected", [
    ("input: [unclosed\n", "invalid YAML at line 2, column 1"),
    ("input:\n  pattern: a\n   frames: 3\n", "invalid YAML at line 3"),
    (GOOD + "matcher: {options: {refine_sweep: 3}}\n",
     "matcher.options.refine_sweep: unknown key; did you mean 'refine_sweeps'?"),
    (GOOD + "outptu: {dir: x}\n", "outptu: unknown key; did you mean 'output'?"),
    (GOOD + "output: {qc: 'yes'}\n", "output.qc: expected true or false, got a string"),
    (GOOD + "output: {formats: [exr, jpg]}\n", "output.formats[1]: expected one of exr, png"),
    (GOOD + "output: {compression: lzma}\n", "output.compression: unknown EXR compression"),
    (GOOD + "output: {depth: double}\n", "output.depth: expected one of float, half"),
    (GOOD + "camera: {estimate: true, focal_px: -800}\n",
     "camera.focal_px: must be positive, got -800"),
    (GOOD + "camera: {height_m: tall}\n", "camera.height_m: expected a number, got a string"),
    (GOOD + "matte: {threshold: 1.5}\n", "matte.threshold: must be between 0 and 1"),
    ("input: {pattern: ../shot/frames/shot.####.png, frames: 990-1010}\n", "input.frames: "),
    (GOOD + "matcher: {options: {refine_sweeps: two}}\n",
     "matcher.options.refine_sweeps: option 'refine_sweeps' must be an integer"),
    (GOOD + "background: {model: histogram-mod}\n",
     "background.model: unknown background plugin 'histogram-mod'; did you mean "
     "'histogram-mode'?"),
    ("input: {pattern: ../nowhere/shot.####.png}\n",
     "input.pattern: no file matches the pattern"),
    ("camera: {estimate: true}\n", "input: missing"),
    (GOOD + "avatar: {rig: missing/avatar.yaml}\n",
     "avatar.rig: file not found: missing/avatar.yaml"),
    (GOOD + "camera: {file: nocamera.yaml}\n", "camera.file: file not found: nocamera.yaml"),
    (GOOD + "occlusion: {mode: given}\n", "occlusion: mode 'given' needs exactly one of"),
    (GOOD + "occlusion: {mode: given, polygons: [[[0, 0], [1, 0]]]}\n",
     "occlusion.polygons[0]: expected a list of at least 3"),
    (GOOD + "occlusion: {mode: guess}\n", "occlusion.mode: expected one of none, given, "
                                          "estimated"),
    (GOOD + "shadow: {strength: 2}\n", "shadow.strength: must be between 0 and 1, got 2"),
    (GOOD + "shadow: {enabled: 'yes'}\n", "shadow.enabled: expected true or false"),
    (GOOD + "shadow: {radius: 0.1}\n", "shadow.radius: unknown key; did you mean 'radius_m'?"),
    (GOOD + "output: {formats: [exr], passes: [avatar], preview: true}\n",
     "output.preview: needs the composite frames"),
])
def test_job_file_errors_name_file_and_key(shot, text, expected):
    root, _ = shot
    folder = root / "bad"
    folder.mkdir(exist_ok=True)
    path = folder / "job.yaml"
    path.write_text(text)
    with pytest.raises(InputError) as info:
        load_job(path)
    assert info.value.path == str(path)
    assert str(info.value).startswith(f"{path}: {expected}"), str(info.value)


def test_given_polygon_occlusion(shot, first_run):
    from walkswap.io.images import read_image

    root, _ = shot
    job = _copy_job(first_run, root / "job5",
                    extra="occlusion:\n  mode: given\n  polygons: [[[10, 20], [60, 20], "
                          "[60, 120], [10, 120]]]\n")
    result = run_job(job, progress=False)
    assert {s for s, v in result["stages"].items() if v == "ran"} == {"occlusion",
                                                                       "composite"} | PREVIEW
    occ = read_image(job.parent / "out" / "occlusion.png")[0][..., 0] > 0.5
    expected = np.zeros((180, 320), bool)
    expected[20:121, 10:61] = True   # the outline's pixels belong to the mask
    assert np.array_equal(occ, expected)


def test_run_command_line(tmp_path, capsys):
    from walkswap.cli import main

    bad = tmp_path / "bad.yaml"
    bad.write_text("input: [unclosed\n")
    assert main(["run", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.yaml" in err and len(err.strip().splitlines()) == 1
    assert main(["run", "--help"]) == 0


def test_shadow_off_and_no_preview(shot, first_run):
    from walkswap.io import read_layers

    root, _ = shot
    job = _copy_job(first_run, root / "job6",
                    extra="  preview: false\nshadow:\n  enabled: false\n")
    if HAVE_FFMPEG:
        os.unlink(job.parent / "out" / "preview.mp4")
    result = run_job(job, progress=False)
    assert {s for s, v in result["stages"].items() if v == "ran"} == {"composite"}
    assert "preview" not in result["stages"] and "preview" not in result["files"]
    assert not (job.parent / "out" / "preview.mp4").exists()
    layers = read_layers(job.parent / "out" / "passes" / "walkswap.1015.exr")
    assert "shadow.A" not in layers
    comp = np.stack([layers[c] for c in "RGB"], axis=-1)
    cp = np.stack([layers[f"cleanplate.{c}"] for c in "RGB"], axis=-1)
    bare = (layers["avatar.A"] == 0) & (layers["occlusion.A"] < 0.5)
    # no shadow: the background itself wherever the avatar is not: the clean
    # plate under the cleanup matte, elsewhere the frame (half-float EXR)
    from walkswap.io import frame_path, read_rgb

    cu = layers["cleanup.A"][..., None]
    frame = read_rgb(frame_path(shot[1]["frames"], 1015))
    gain = read_gain(job.parent / "out" / "passes" / "walkswap.1015.exr")
    bg = frame * (1 - cu) + cp * gain * cu
    assert_allclose(comp[bare], bg[bare], atol=2e-3)
    clean = bare & (cu[..., 0] == 1)
    assert clean.sum() > 20
    assert_allclose(comp[clean], (cp * gain)[clean], atol=2e-3)


def test_composite_over_the_clean_plate(shot, first_run):
    """``output.over: cleanplate``: the still clean plate in every frame, as before
    the cleanup matte; ``cleanup.A`` is then 1 everywhere."""
    from walkswap.io import read_layers

    root, _ = shot
    job = _copy_job(first_run, root / "job6b",
                    extra="  preview: false\n  over: cleanplate\nshadow:\n  enabled: false\n")
    result = run_job(job, progress=False)
    assert {s for s, v in result["stages"].items() if v == "ran"} == {"composite"}
    layers = read_layers(job.parent / "out" / "passes" / "walkswap.1015.exr")
    comp = np.stack([layers[c] for c in "RGB"], axis=-1)
    cp = np.stack([layers[f"cleanplate.{c}"] for c in "RGB"], axis=-1)
    bare = (layers["avatar.A"] == 0) & (layers["occlusion.A"] < 0.5)
    assert_allclose(comp[bare], cp[bare], atol=1e-6)
    assert np.all(layers["cleanup.A"] == 1.0)
    assert read_gain(job.parent / "out" / "passes" / "walkswap.1015.exr") is None


def test_missing_ffmpeg_warns_and_skips_the_preview(shot, first_run, monkeypatch, capsys):
    root, _ = shot
    job = _copy_job(first_run, root / "job7")
    if HAVE_FFMPEG:
        os.unlink(job.parent / "out" / "preview.mp4")
    monkeypatch.setenv("PATH", str(root / "no-tools-here"))
    result = run_job(job, progress=False)
    assert "preview" not in result["stages"]
    assert {s for s, v in result["stages"].items() if v == "ran"} == set()
    assert not (job.parent / "out" / "preview.mp4").exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("warning: ffmpeg is not on PATH")


def test_stages_are_records_in_run_order():
    from walkswap.pipeline import PIPELINE, STAGES

    assert STAGES == tuple(s.name for s in PIPELINE) == (
        "plate", "matte", "track", "refine", "qc", "occlusion", "render", "composite", "preview")
    seen = set()
    for stage in PIPELINE:
        # a stage's inputs are declared stages that run before it
        inputs = stage.inputs if not callable(stage.inputs) else ("plate", "matte", "track")
        assert set(inputs) <= seen, (stage.name, inputs)
        seen.add(stage.name)
    per_frame = {s.name for s in PIPELINE if s.per_frame}
    assert per_frame == {"matte", "refine", "qc", "render", "composite"}
