"""Bad input through the CLI: one line on stderr, exit 2, no output file left.

Each test feeds one kind of user mistake to ``walkswap.cli.main`` and checks
the standard: exactly one ``walkswap: error:`` line naming the file (and the
frame where there is one), no traceback, exit status 2, and neither the
output file nor a ``.tmp-`` file in the output folder.
"""

from __future__ import annotations

import errno
import json
import os
import re
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
from numpy.testing import assert_allclose

import walkswap.io.atomic as atomic_mod
import walkswap.io.images as images_mod
from walkswap.cli import main
from walkswap.errors import InputError, WalkswapError
from walkswap.io import read_rgb, write_image
from walkswap.io.atomic import TMP_MARK

from cli_checks import user_error

GOLDEN = Path(__file__).resolve().parents[1] / "tracks" / "golden" / "tracks-v1.json"
ENOSPC = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
BG = (0.2, 0.4, 0.6)


def _shot(tmp_path, *, n=5, size=(16, 20), ext="png", skip=(), name="shot"):
    """A constant-colour plate ``in/shot.####.<ext>`` (frames 1001...); returns the pattern."""
    d = tmp_path / "in"
    d.mkdir(exist_ok=True)
    img = np.empty(size + (3,), np.float32)
    img[:] = BG
    for i in range(n):
        if 1001 + i not in skip:
            write_image(d / f"{name}.{1001 + i:04d}.{ext}", img)
    return str(d / f"{name}.####.{ext}")


def _out(tmp_path, name="plate.exr") -> Path:
    d = tmp_path / "out"
    d.mkdir(exist_ok=True)
    return d / name


def _write_raw(path, pixels, names):
    """A file with exactly these channels, bypassing walkswap's writer."""
    h, w, c = pixels.shape
    fmt = oiio.HALF if str(path).endswith(".exr") else oiio.UINT8
    spec = oiio.ImageSpec(w, h, c, fmt)
    spec.channelnames = tuple(names)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec) and out.write_image(pixels) and out.close()


# -- sequences ----------------------------------------------------------------------


def test_missing_frames_listed_as_ranges(tmp_path, capsys):
    pattern = _shot(tmp_path, n=9, skip={1003, 1006, 1007})
    out = _out(tmp_path)
    line = user_error(main(["plate", pattern, "-o", str(out), "-q"]), capsys, pattern,
                       output=out)
    assert "missing frames 1003, 1006-1007" in line and "--allow-gaps" in line


def test_mixed_resolutions(tmp_path, capsys):
    pattern = _shot(tmp_path)
    bad = tmp_path / "in" / "shot.1004.png"
    write_image(bad, np.full((20, 16, 3), 0.5, np.float32))
    out = _out(tmp_path)
    line = user_error(main(["plate", pattern, "-o", str(out), "-q"]), capsys,
                       f"{bad} frame 1004", output=out)
    assert "16x20" in line and "20x16" in line


def test_grey_png_among_rgb_is_replicated(tmp_path, capsys):
    # read_rgb replicates a single grey channel to R, G, B (documented): accepted.
    pattern = _shot(tmp_path)
    write_image(tmp_path / "in" / "shot.1003.png", np.full((16, 20), 0.5, np.float32))
    grey = read_rgb(tmp_path / "in" / "shot.1003.png")
    assert grey.shape == (16, 20, 3)
    assert_allclose(grey[..., 0], grey[..., 2])
    out = _out(tmp_path)
    assert main(["plate", pattern, "-o", str(out), "-q"]) == 0
    # Four of five frames hold BG: the mode is BG (8-bit quantisation).
    assert_allclose(read_rgb(out), np.broadcast_to(BG, (16, 20, 3)), atol=0.01)


def test_two_channel_tiff_frame(tmp_path, capsys):
    d = tmp_path / "in"
    d.mkdir()
    for f in (1001, 1002, 1003):
        _write_raw(d / f"shot.{f}.tif", np.zeros((8, 8, 3), np.uint8), ["R", "G", "B"])
    bad = d / "shot.1002.tif"
    _write_raw(bad, np.zeros((8, 8, 2), np.uint8), ["R", "G"])
    out = _out(tmp_path)
    line = user_error(main(["plate", str(d / "shot.####.tif"), "-o", str(out), "-q"]),
                       capsys, f"{bad} frame 1002", output=out)
    assert "expected 3 channels, got 2" in line


def test_five_channel_exr_frame_without_rgb(tmp_path, capsys):
    pattern = _shot(tmp_path, ext="exr", n=3)
    bad = tmp_path / "in" / "shot.1003.exr"
    _write_raw(bad, np.zeros((16, 20, 5), np.float32), ["c0", "c1", "c2", "c3", "c4"])
    out = _out(tmp_path)
    line = user_error(main(["plate", pattern, "-o", str(out), "-q"]), capsys,
                       f"{bad} frame 1003", output=out)
    assert "expected 3 channels, got 5" in line


def test_five_channel_tiff_with_rgb_names_is_accepted(tmp_path):
    # A TIFF's 5th channel is an extra one after R, G, B, A: read_rgb takes
    # R, G, B by name (as for a layered EXR), so the frame is usable.
    path = tmp_path / "x.tif"
    px = np.zeros((4, 6, 5), np.uint8)
    px[..., 1] = 255
    _write_raw(path, px, ["R", "G", "B", "A", "extra"])
    assert_allclose(read_rgb(path), np.broadcast_to([0.0, 1.0, 0.0], (4, 6, 3)))


@pytest.mark.parametrize("kind", ["zero-byte", "truncated", "text"])
def test_broken_png_frame(tmp_path, capsys, kind):
    pattern = _shot(tmp_path)
    bad = tmp_path / "in" / "shot.1003.png"
    if kind == "zero-byte":
        bad.write_bytes(b"")
    elif kind == "truncated":
        data = bad.read_bytes()
        bad.write_bytes(data[: len(data) // 2])
    else:
        bad.write_text("frame 1003 was never rendered\n" * 10)
    out = _out(tmp_path)
    line = user_error(main(["plate", pattern, "-o", str(out), "-q"]), capsys,
                       f"{bad} frame 1003", output=out)
    if kind == "zero-byte":
        assert "empty file (0 bytes)" in line


def test_exr_frame_with_nan_and_inf(tmp_path, capsys):
    pattern = _shot(tmp_path, ext="exr", n=3)
    bad = tmp_path / "in" / "shot.1002.exr"
    img = np.full((16, 20, 3), 0.3, np.float32)
    img[2, 3, 0] = np.nan
    img[5, 7, 1] = np.inf
    write_image(bad, img)
    out = _out(tmp_path)
    line = user_error(main(["plate", pattern, "-o", str(out), "-q"]), capsys,
                       f"{bad} frame 1002", output=out)
    assert re.search(r"nan|inf|non-finite", line, re.IGNORECASE)


def test_pattern_matches_nothing(tmp_path, capsys):
    pattern = str(tmp_path / "in" / "nothing.####.exr")
    out = _out(tmp_path)
    line = user_error(main(["plate", pattern, "-o", str(out), "-q"]), capsys, pattern,
                       output=out)
    assert "no file matches the pattern" in line


def test_movie_the_decoder_cannot_open(tmp_path, capsys):
    movie = tmp_path / "shot.mp4"
    movie.write_bytes(np.random.default_rng(7).bytes(4096))
    out = _out(tmp_path)
    line = user_error(main(["plate", str(movie), "-o", str(out), "-q"]), capsys, movie,
                       output=out)
    assert "cannot open movie" in line


def test_frame_range_outside_the_shot(tmp_path, capsys):
    pattern = _shot(tmp_path)
    out = _out(tmp_path)
    line = user_error(main(["plate", pattern, "--frames", "1-5000", "-o", str(out), "-q"]),
                       capsys, pattern, output=out)
    assert "1-1000, 1006-5000 are outside" in line and "1001-1005" in line


# -- camera files ------------------------------------------------------------------

_CAMERA = """\
camera:
  width: 20
  height: 16
  focal_px: 30.0
  principal: [10.0, 8.0]
  position: [0.0, 1.4, 6.0]
  look_at: [0.0, 0.9, 0.0]
fps: 25
"""


@pytest.mark.parametrize("case, text, expected", [
    ("invalid-yaml", "camera: {width: 20, height: [16\n", "invalid YAML"),
    ("missing-fields", _CAMERA.replace("  focal_px: 30.0\n", "").replace(
        "  look_at: [0.0, 0.9, 0.0]\n", ""), "missing field(s) ['focal_px', 'look_at']"),
    ("negative-focal", _CAMERA.replace("30.0", "-30.0"), "focal_px must be positive"),
    ("non-numeric-height", _CAMERA.replace("height: 16", "height: tall"), "'tall'"),
])
def test_bad_camera_file(tmp_path, capsys, case, text, expected):
    pattern = _shot(tmp_path, n=3)
    cam = tmp_path / "camera.yaml"
    cam.write_text(text)
    out = _out(tmp_path, "tracks.json")
    line = user_error(main(["track", pattern, "--camera", str(cam), "-o", str(out), "-q"]),
                       capsys, f"{cam}:", output=out)
    assert expected in line


def test_camera_file_with_infinite_width(tmp_path, capsys):
    pattern = _shot(tmp_path, n=3)
    cam = tmp_path / "camera.yaml"
    cam.write_text(_CAMERA.replace("width: 20", "width: .inf"))
    out = _out(tmp_path, "tracks.json")
    try:
        code = main(["track", pattern, "--camera", str(cam), "-o", str(out), "-q"])
    except Exception as exc:  # noqa: BLE001 - a traceback is the failure
        pytest.fail(f"raised {type(exc).__name__}: {exc}")
    user_error(code, capsys, f"{cam}:", output=out)


# -- plugins ------------------------------------------------------------------------


def test_unknown_plugin_name_did_you_mean(tmp_path, capsys):
    pattern = _shot(tmp_path, n=3)
    out = _out(tmp_path)
    line = user_error(main(["plate", pattern, "--model", "histogram-mod", "-o", str(out),
                             "-q"]), capsys, "plugin 'histogram-mod'", output=out)
    assert "did you mean 'histogram-mode'?" in line


def test_unknown_plugin_option(tmp_path, capsys):
    pattern = _shot(tmp_path, n=3)
    out = _out(tmp_path)
    line = user_error(main(["plate", pattern, "--option", "bnis=40", "-o", str(out), "-q"]),
                       capsys, "plugin 'histogram-mode'", output=out)
    assert "unknown option 'bnis'; did you mean 'bins'?" in line


# -- tracks files (walkswap export) ----------------------------------------------------


def _golden() -> dict:
    return json.loads(GOLDEN.read_text(encoding="utf-8"))


def test_tracks_file_from_a_newer_walkswap(tmp_path, capsys):
    doc = _golden()
    doc["version"] = 99
    tracks = tmp_path / "tracks.json"
    tracks.write_text(json.dumps(doc))
    out = _out(tmp_path, "walk.bvh")
    line = user_error(main(["export", str(tracks), "-o", str(out)]), capsys, tracks,
                       output=out)
    assert "tracks version 99" in line and "upgrade walkswap" in line


def test_tracks_file_failing_the_schema(tmp_path, capsys):
    doc = _golden()
    doc["frames"][1]["score"] = "high"
    tracks = tmp_path / "tracks.json"
    tracks.write_text(json.dumps(doc))
    out = _out(tmp_path, "walk.glb")
    line = user_error(main(["export", str(tracks), "-o", str(out)]), capsys,
                       f"{tracks} frame {doc['frames'][1]['frame']}", output=out)
    assert 'frames[1].score: expected number, got string "high"' in line


# -- outputs ------------------------------------------------------------------------


@pytest.mark.parametrize("command", ["plate", "matte", "export"])
def test_output_directory_is_a_regular_file(tmp_path, capsys, command):
    # Tests run as root here, where permissions do not block writes; a path
    # under a regular file cannot be written by anyone.
    blocker = tmp_path / "file.txt"
    blocker.write_text("not a folder")
    pattern = _shot(tmp_path, n=3)
    if command == "plate":
        out = blocker / "out.exr"
        argv = ["plate", pattern, "-o", str(out)]
    elif command == "matte":
        plate = _out(tmp_path)
        write_image(plate, np.broadcast_to(BG, (16, 20, 3)).astype(np.float32))
        out = blocker / "matte.####.png"
        argv = ["matte", pattern, "--plate", str(plate), "-o", str(out)]
    else:
        out = blocker / "walk.bvh"
        argv = ["export", str(GOLDEN), "-o", str(out)]
    user_error(main(argv + ["-q"]), capsys, blocker)
    assert blocker.read_text() == "not a folder"
    assert [p.name for p in tmp_path.iterdir() if TMP_MARK in p.name] == []


def test_unsupported_plate_format_refused_before_the_work(tmp_path, capsys, monkeypatch):
    import walkswap.background as background

    def no_work(*_a, **_k):
        raise AssertionError("frames were read before the output was checked")

    monkeypatch.setattr(background, "build_plate", no_work)
    pattern = _shot(tmp_path, n=3)
    out = _out(tmp_path, "plate.tif")
    user_error(main(["plate", pattern, "-o", str(out), "-q"]), capsys, out, output=out)


# -- disk full, interruption ---------------------------------------------------------


class _DiskFullOutput:
    """A real OIIO ImageOutput whose pixel write fails with ENOSPC after ``after`` images."""

    calls = 0

    def __init__(self, real, after):
        self._real = real
        self._after = after

    def open(self, name, spec):
        return self._real.open(name, spec)

    def write_image(self, pixels):
        type(self).calls += 1
        if type(self).calls > self._after:
            self._real.write_image(pixels)  # bytes are on disk under the temporary name
            raise ENOSPC
        return self._real.write_image(pixels)

    def close(self):
        return self._real.close()

    @property
    def has_error(self):
        return self._real.has_error

    def geterror(self):
        return self._real.geterror()


class _DiskFullOpenEXR:
    """The real OpenEXR bindings, whose file write fails like a full disk after ``after`` images."""

    def __init__(self, real, after):
        self._real, self._after = real, after
        outer = self

        class File:
            def __init__(self, *args):
                self._file = real.File(*args)

            def __enter__(self):
                return self

            def __exit__(self, *exc):
                return self._file.__exit__(*exc)

            def write(self, fh):
                _DiskFullOutput.calls += 1
                self._file.write(fh)  # bytes are on disk under the temporary name
                if _DiskFullOutput.calls > outer._after:
                    raise ENOSPC

        self.File = File

    def __getattr__(self, name):
        return getattr(self._real, name)


def _fill_disk_after(monkeypatch, after):
    real_create = oiio.ImageOutput.create
    _DiskFullOutput.calls = 0
    monkeypatch.setattr(images_mod.oiio.ImageOutput, "create",
                        staticmethod(lambda path: _DiskFullOutput(real_create(path), after)))
    real_exr = images_mod._openexr()
    if real_exr is not None:  # EXR files go through the OpenEXR bindings
        fake = _DiskFullOpenEXR(real_exr, after)
        monkeypatch.setattr(images_mod, "_openexr", lambda: fake)


def test_disk_full_while_writing_an_image(tmp_path, monkeypatch):
    _fill_disk_after(monkeypatch, 0)
    out = _out(tmp_path)
    with pytest.raises(InputError) as err:
        write_image(out, np.zeros((4, 4, 3), np.float32))
    msg = str(err.value)
    assert msg.startswith(f"{out}: ") and "\n" not in msg
    assert "no space left on device" in msg.lower()
    assert os.listdir(out.parent) == []


def test_disk_full_while_writing_the_plate(tmp_path, capsys, monkeypatch):
    pattern = _shot(tmp_path, n=3)
    _fill_disk_after(monkeypatch, 0)
    out = _out(tmp_path)
    line = user_error(main(["plate", pattern, "-o", str(out), "-q"]), capsys, out,
                       output=out)
    assert "no space left on device" in line.lower()


def test_disk_full_half_way_through_the_mattes(tmp_path, capsys, monkeypatch):
    pattern = _shot(tmp_path, n=4)
    plate = _out(tmp_path)
    write_image(plate, np.broadcast_to(BG, (16, 20, 3)).astype(np.float32))
    _fill_disk_after(monkeypatch, 2)
    mdir = tmp_path / "mattes"
    bad = mdir / "matte.1003.png"
    line = user_error(main(["matte", pattern, "--plate", str(plate), "-o",
                             str(mdir / "matte.####.png"), "-q"]), capsys, bad, output=bad)
    assert "no space left on device" in line.lower()
    # The frames before are complete files; nothing of the failed one remains.
    assert sorted(os.listdir(mdir)) == ["matte.1001.png", "matte.1002.png"]
    assert read_rgb(mdir / "matte.1001.png").shape == (16, 20, 3)


class _FullFile:
    """A binary file that takes half the data, then fails as a full disk does."""

    def __init__(self, fh):
        self._fh = fh

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._fh.close()

    def write(self, data):
        self._fh.write(data[: len(data) // 2])
        raise ENOSPC

    def __getattr__(self, name):
        return getattr(self._fh, name)


def _fill_disk_for_atomic_writes(monkeypatch):
    real_open = open

    def full_open(path, mode="r", *args, **kwargs):
        fh = real_open(path, mode, *args, **kwargs)
        return _FullFile(fh) if "w" in mode else fh

    # atomic_write_bytes looks ``open`` up in its module first.
    monkeypatch.setattr(atomic_mod, "open", full_open, raising=False)


def test_disk_full_while_writing_a_tracks_file(tmp_path, monkeypatch):
    from walkswap.tracks import read_tracks, write_tracks

    track = read_tracks(GOLDEN)
    _fill_disk_for_atomic_writes(monkeypatch)
    out = _out(tmp_path, "tracks.json")
    with pytest.raises(InputError) as err:
        write_tracks(out, track)
    msg = str(err.value)
    assert msg.startswith(f"{out}: ") and "\n" not in msg
    assert "no space left on device" in msg.lower()
    assert os.listdir(out.parent) == []


@pytest.mark.parametrize("name", ["walk.bvh", "walk.glb"])
def test_disk_full_while_exporting(tmp_path, capsys, monkeypatch, name):
    _fill_disk_for_atomic_writes(monkeypatch)
    out = _out(tmp_path, name)
    try:
        code = main(["export", str(GOLDEN), "-o", str(out), "-q"])
    except OSError as exc:
        assert not os.listdir(out.parent), "temporary file left behind"
        pytest.fail(f"raised {exc!r}")
    line = user_error(code, capsys, out, output=out)
    assert "no space left on device" in line.lower()


def test_interrupt_while_writing_leaves_no_temp_file(tmp_path, capsys, monkeypatch):
    pattern = _shot(tmp_path, n=3)
    real_create = oiio.ImageOutput.create

    class Interrupted(_DiskFullOutput):
        def write_image(self, pixels):
            self._real.write_image(pixels)
            raise KeyboardInterrupt

    monkeypatch.setattr(images_mod.oiio.ImageOutput, "create",
                        staticmethod(lambda path: Interrupted(real_create(path), 0)))
    real_exr = images_mod._openexr()
    if real_exr is not None:  # EXR files go through the OpenEXR bindings
        class InterruptedEXR(_DiskFullOpenEXR):
            def __init__(self, real):
                super().__init__(real, 0)
                base = self.File

                class File(base):
                    def write(self, fh):
                        self._file.write(fh)
                        raise KeyboardInterrupt

                self.File = File

        fake = InterruptedEXR(real_exr)
        monkeypatch.setattr(images_mod, "_openexr", lambda: fake)
    out = _out(tmp_path)
    assert main(["plate", pattern, "-o", str(out), "-q"]) == 130
    assert capsys.readouterr().err.strip() == "walkswap: interrupted"
    assert os.listdir(out.parent) == []


def test_stale_temp_file_of_a_killed_run_is_ignored(tmp_path, capsys):
    # A killed run leaves at most a hidden .tmp- file beside the frames.
    pattern = _shot(tmp_path, n=3)
    (tmp_path / "in" / f".shot.1004.png{TMP_MARK}k1ll3d.png").write_bytes(b"\x89PNG half")
    out = _out(tmp_path)
    assert main(["plate", pattern, "-o", str(out), "-q"]) == 0
    # only the warning that 3 frames make a plate with the walker in it
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("walkswap: warning: the clean plate is built "
                                               "from only 3 frame(s)")
    from walkswap.io import open_sequence

    assert open_sequence(pattern).frames == (1001, 1002, 1003)


def test_walkswap_errors_are_one_line():
    # Library messages (YAML's, OpenImageIO's) span lines; the error joins them.
    err = WalkswapError("line one\n  line two\n", path="cam.yaml", frame=3)
    assert str(err) == "cam.yaml frame 3: line one; line two"
