"""Colour management through OpenColorIO (walkswap.io.colour_management).

Reference values come from OCIO's own processors, built here from the config
independently of walkswap's code paths (lookup tables, fast paths).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from walkswap.cleanup import read_gain
from walkswap.errors import InputError
from walkswap.io import colour_management as cm
from walkswap.io import open_sequence, read_rgb, write_image

ocio = pytest.importorskip("PyOpenColorIO")

LOGC3 = "ARRI LogC3 (EI800)"
AP1 = (0.713, 0.293, 0.165, 0.830, 0.128, 0.044, 0.32168, 0.33767)
REC709 = (0.64, 0.33, 0.30, 0.60, 0.15, 0.06, 0.3127, 0.3290)


@pytest.fixture(autouse=True)
def _studio_config(monkeypatch):
    # the built-in config, whatever $OCIO the machine has
    monkeypatch.delenv("OCIO", raising=False)


def _processor(src, dst):
    config = ocio.Config.CreateFromFile("ocio://studio-config-latest")
    return config.getProcessor(src, dst).getDefaultCPUProcessor()


def _apply(proc, values):
    out = np.ascontiguousarray(values, dtype=np.float32).copy()
    proc.applyRGB(out)
    return out


def _write_codes(path, codes):
    """Integer codes straight to a file (OpenImageIO, no tag, no encoding)."""
    h, w, c = codes.shape
    fmt = oiio.UINT16 if codes.dtype == np.uint16 else oiio.UINT8
    spec = oiio.ImageSpec(w, h, c, fmt)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec) and out.write_image(codes) and out.close()


def _header(path):
    inp = oiio.ImageInput.open(str(path))
    try:
        spec = inp.spec()
        return spec.get_string_attribute("oiio:ColorSpace", ""), spec.getattribute(
            "chromaticities")
    finally:
        inp.close()


def _logc_codes(h=48, w=64):
    """16-bit LogC3 codes: three different ramps over the camera's usual range."""
    rng = np.random.default_rng(7)
    base = np.linspace(0.09, 0.92, h * w).reshape(h, w)
    codes = np.stack([base, base[::-1], rng.uniform(0.09, 0.92, (h, w))], axis=-1)
    return np.rint(codes * 65535).astype(np.uint16)


# -- decoding ---------------------------------------------------------------------------

@pytest.mark.parametrize("working", ["ACEScg", "lin_rec709_scene", "Linear ARRI Wide Gamut 3"])
def test_logc3_integer_plate_decodes_as_ocio(tmp_path, working):
    codes = _logc_codes()
    for f in (1, 2):
        _write_codes(tmp_path / f"plate.{f:04d}.png", codes)
    seq = open_sequence(str(tmp_path / "plate.####.png"), colorspace="arri_logc3_ei800",
                        working=working)
    got = seq.read(2)
    want = _apply(_processor(LOGC3, working), codes.astype(np.float64) / 65535.0)
    assert got.dtype == np.float32 and got.shape == codes.shape
    assert_allclose(got, want, rtol=1e-5, atol=1e-6)
    # not what walkswap's own sRGB decoding of the codes gives
    srgb = read_rgb(tmp_path / "plate.0001.png")
    assert np.abs(srgb - got).max() > 0.05


def test_logc3_lookup_table_only_without_a_change_of_primaries():
    # LogC3 -> linear AWG3 is a curve per channel: the table; -> ACEScg mixes channels
    assert cm._decode_lut(LOGC3, "Linear ARRI Wide Gamut 3", 16) is not None
    assert cm._decode_lut(LOGC3, "ACEScg", 16) is None


def test_16bit_png_keeps_its_precision(tmp_path):
    ramp = np.linspace(0.0, 1.0, 4096, dtype=np.float32)
    img = np.repeat(np.repeat(ramp[None, :, None], 3, axis=2), 4, axis=0)
    write_image(tmp_path / "ramp.png", img, bit_depth=16)
    inp = oiio.ImageInput.open(str(tmp_path / "ramp.png"))
    codes = inp.read_image(oiio.UINT16)
    inp.close()
    assert codes.dtype == np.uint16
    for working in (None, "ACEScg"):
        back = read_rgb(tmp_path / "ramp.png", working=working)
        assert len(np.unique(back[..., 1])) > 3000, working
        want = img if working is None else cm.convert(img, "lin_rec709_scene", "ACEScg")
        # 16-bit sRGB steps are below 1e-4 in linear light
        assert np.abs(back - want).max() < 1e-4, working


def test_acescg_tag_is_the_default_input_colour_space(tmp_path):
    rgb = np.random.default_rng(1).uniform(0, 1, (6, 8, 3)).astype(np.float32)
    write_image(tmp_path / "a.exr", rgb, colorspace="ACEScg", half=False)
    assert _header(tmp_path / "a.exr")[0] == "lin_ap1_scene"
    # read in ACEScg: as stored; in the default working space: converted by OCIO
    assert_array_equal(read_rgb(tmp_path / "a.exr", working="ACEScg"), rgb)
    assert_allclose(read_rgb(tmp_path / "a.exr"), _apply(_processor("ACEScg", "lin_rec709_scene"),
                                                         rgb), rtol=1e-5, atol=1e-6)
    # an explicit input colour space wins over the tag
    assert_array_equal(read_rgb(tmp_path / "a.exr", colorspace="lin_rec709_scene"), rgb)


def test_default_files_keep_walkswap_decoding(tmp_path):
    """Untagged and sRGB/linear-tagged files decode as before OCIO (the exact LUTs)."""
    from walkswap.io.color import srgb_decode_lut

    codes = np.random.default_rng(2).integers(0, 256, (5, 7, 3), dtype=np.uint8)
    _write_codes(tmp_path / "u.png", codes)
    lut = srgb_decode_lut(8)
    assert_array_equal(read_rgb(tmp_path / "u.png"), lut[codes])
    assert_array_equal(read_rgb(tmp_path / "u.png", colorspace="sRGB - Texture"), lut[codes])
    assert_array_equal(read_rgb(tmp_path / "u.png", colorspace="srgb_rec709_scene",
                                working="lin_rec709"), lut[codes])


# -- writing and tags -------------------------------------------------------------------

def test_exr_output_colour_space_converts_and_tags(tmp_path):
    rgb = np.random.default_rng(3).uniform(0, 1, (6, 8, 3)).astype(np.float32)
    write_image(tmp_path / "w.exr", rgb, working="ACEScg", colorspace="lin_rec709",
                half=False)
    tag, chroma = _header(tmp_path / "w.exr")
    assert tag == "lin_rec709_scene"
    assert_allclose(chroma, REC709, atol=1e-6)
    stored = read_rgb(tmp_path / "w.exr", colorspace="lin_rec709_scene")
    assert_allclose(stored, _apply(_processor("ACEScg", "lin_rec709_scene"), rgb),
                    rtol=1e-5, atol=1e-6)
    # and back into ACEScg on read, from the tag
    assert_allclose(read_rgb(tmp_path / "w.exr", working="ACEScg"), rgb, atol=1e-5)


def test_default_exr_carries_rec709_chromaticities(tmp_path):
    write_image(tmp_path / "d.exr", np.zeros((2, 2, 3), np.float32))
    tag, chroma = _header(tmp_path / "d.exr")
    assert tag == "lin_rec709_scene"
    assert_allclose(chroma, REC709, atol=1e-6)


def test_png_through_display_and_view(tmp_path):
    rgb = np.random.default_rng(4).uniform(0, 2, (6, 8, 3)).astype(np.float32)
    display, view = "sRGB - Display", "ACES 2.0 - SDR 100 nits (Rec.709)"
    write_image(tmp_path / "d.png", rgb, working="ACEScg", display=display, view=view)
    config = ocio.Config.CreateFromFile("ocio://studio-config-latest")
    proc = config.getProcessor(ocio.DisplayViewTransform(src="ACEScg", display=display,
                                                         view=view)).getDefaultCPUProcessor()
    want = np.rint(np.clip(_apply(proc, rgb), 0, 1) * 255)
    inp = oiio.ImageInput.open(str(tmp_path / "d.png"))
    got = inp.read_image(oiio.UINT8)
    inp.close()
    assert np.abs(got.astype(int) - want).max() <= 1
    assert cm.display_tag(display, view) == "srgb_rec709_display"


# -- names and errors -------------------------------------------------------------------

def test_unknown_colour_space_is_one_line_naming_the_option():
    with pytest.raises(InputError) as err:
        cm.resolve_colorspace("ACEScgg", what="input.colorspace")
    text = str(err.value)
    assert "input.colorspace: unknown colour space 'ACEScgg'" in text
    assert "ocio://studio-config-latest" in text and "'ACEScg'" in text
    assert "\n" not in text


def test_working_space_must_be_scene_linear():
    with pytest.raises(InputError, match="not a scene-linear"):
        cm.check_working("ACEScct", what="color.working")
    assert cm.check_working("lin_ap1_scene") == "ACEScg"


def test_config_from_ocio_environment(tmp_path, monkeypatch):
    config = ocio.Config.CreateFromFile("ocio://studio-config-latest")
    path = tmp_path / "show.ocio"
    config.setName("a show")
    path.write_text(config.serialize())
    monkeypatch.setenv("OCIO", str(path))
    assert cm.get_config().getName() == "a show"
    with pytest.raises(InputError, match=r"\$OCIO="):
        cm.resolve_colorspace("nope")


def test_cli_bad_input_colorspace_exits_2(tmp_path, capsys):
    from walkswap.cli import main

    _write_codes(tmp_path / "p.0001.png", np.zeros((4, 4, 3), np.uint8))
    rc = main(["plate", str(tmp_path / "p.####.png"), "-o", str(tmp_path / "plate.exr"),
               "--input-colorspace", "LogC9"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and "--input-colorspace: unknown colour space 'LogC9'" in err[0]


def test_cli_plate_decodes_logc3(tmp_path):
    from walkswap.cli import main

    codes = _logc_codes(12, 16)
    for f in range(1, 6):
        _write_codes(tmp_path / f"p.{f:04d}.png", codes)
    rc = main(["-q", "plate", str(tmp_path / "p.####.png"), "-o", str(tmp_path / "plate.exr"),
               "--input-colorspace", LOGC3, "--model", "median"])
    assert rc == 0
    want = _apply(_processor(LOGC3, "lin_rec709_scene"), codes / 65535.0)
    # the plate of five identical frames, stored as half
    assert_allclose(read_rgb(tmp_path / "plate.exr"), want, rtol=2e-3, atol=1e-4)


def test_jobfile_colour_keys(tmp_path):
    from walkswap.jobfile import parse_job

    _write_codes(tmp_path / "p.0001.png", np.zeros((4, 4, 3), np.uint8))
    base = {"input": {"pattern": "p.####.png", "colorspace": "lin_ap1"},
            "camera": {"estimate": True}, "output": {"dir": "out"}}
    job = parse_job({**base, "color": {"working": "lin_ap1"},
                     "output": {"dir": "out", "colorspace": "ACES2065-1",
                                "display": "sRGB - Display"}},
                    path=str(tmp_path / "job.yaml"))
    colour = job.colour
    assert (colour.input, colour.working, colour.output) == ("ACEScg", "ACEScg", "ACES2065-1")
    assert (colour.display, colour.view) == ("sRGB - Display",
                                             "ACES 2.0 - SDR 100 nits (Rec.709)")
    assert parse_job(base, path=str(tmp_path / "job.yaml")).colour.working == "lin_rec709_scene"
    for bad, key in ((dict(base, input={"pattern": "p.####.png", "colorspace": "AcesCGG"}),
                      "input.colorspace"),
                     (dict(base, color={"working": "ACEScct"}), "color.working"),
                     (dict(base, output={"dir": "out", "view": "Nope"}), "output.view")):
        with pytest.raises(InputError) as err:
            parse_job(bad, path=str(tmp_path / "job.yaml"))
        assert f"job.yaml: {key}" in str(err.value)


# -- an ACEScg plate through walkswap run ------------------------------------------------

N = 24
JOB = """\
input:
  pattern: frames/shot.####.exr
  colorspace: ACEScg
color:
  working: ACEScg
camera:
  file: camera.yaml
output:
  dir: out
  preview: false
  render: true
  display: sRGB - Display
  view: Un-tone-mapped
"""


@pytest.mark.slow
def test_acescg_plate_through_walkswap_run(tmp_path):
    from walkswap.cli import main
    from walkswap.io import frame_path, read_layers
    from walkswap.testing import synthetic_walker

    to_ap1 = _processor("lin_rec709_scene", "ACEScg")
    with synthetic_walker(n_frames=N, width=160, height=90, seed=5) as shot:
        paths = shot.write(tmp_path, fmt="png")
        background = _apply(to_ap1, shot.plate)
        os.makedirs(tmp_path / "frames", exist_ok=True)
        walker = np.zeros(shot.plate.shape[:2], bool)
        for f, image in shot.frames():
            # the plate as an ACEScg EXR (tagged lin_ap1_scene)
            write_image(tmp_path / "frames" / f"shot.{f}.exr", _apply(to_ap1, image),
                        colorspace="ACEScg", half=False)
            walker |= shot.true_matte(f)
    assert Path(paths["camera"]).is_file()
    (tmp_path / "job.yaml").write_text(JOB)
    assert main(["-q", "run", str(tmp_path / "job.yaml")]) == 0
    out = tmp_path / "out"

    # the clean plate: tagged ACEScg, and the input's background in ACEScg
    tag, chroma = _header(out / "cleanplate.exr")
    assert tag == "lin_ap1_scene" and cm.resolve_colorspace(tag) == "ACEScg"
    assert_allclose(chroma, AP1, atol=1e-6)
    plate = read_rgb(out / "cleanplate.exr", working="ACEScg")
    err = np.abs(plate - background)[~walker]
    assert err.mean() < 0.003 and np.percentile(err, 99) < 0.02
    # a plate left in Rec.709 (or converted twice) would be far off
    assert np.abs(shot.plate - background)[~walker].mean() > 5 * err.mean()

    first = shot.frame_numbers[0]
    render = read_layers(out / frame_path("render/avatar.####.exr", first + 10))
    for f in (first, first + 10):
        passes = out / frame_path("passes/walkswap.####.exr", f)
        tag, chroma = _header(passes)
        assert tag == "lin_ap1_scene"
        assert_allclose(chroma, AP1, atol=1e-6)
        layers = read_layers(passes)
        cp = np.stack([layers[f"cleanplate.{c}"] for c in "RGB"], axis=-1)
        assert_array_equal(cp, plate.astype(np.float16).astype(np.float32))
        comp = np.stack([layers[c] for c in "RGB"], axis=-1)
        alpha, shadow = layers["avatar.A"], layers["shadow.A"]
        bare = (alpha == 0) & (layers["occlusion.A"] < 0.5) & (shadow == 0)
        assert bare.sum() > 1000
        # the background: the input frame (ACEScg, the working space), the
        # clean plate under the cleanup matte
        frame = read_rgb(tmp_path / "frames" / f"shot.{f}.exr", working="ACEScg")
        cu = layers["cleanup.A"][..., None]
        gain = read_gain(passes)
        assert_allclose(comp[bare], (frame * (1 - cu) + cp * gain * cu)[bare], atol=2e-3)
    # the avatar (rendered in Rec.709) is converted into the working space
    av709 = np.stack([render[c] for c in "RGB"], axis=-1)
    av = np.stack([layers[f"avatar.{c}"] for c in "RGB"], axis=-1)
    assert (layers["avatar.A"] > 0.99).sum() > 20
    assert_allclose(av, _apply(to_ap1, av709), rtol=2e-3, atol=2e-4)
    # the PNG: sRGB display, un-tone-mapped: the sRGB curve of the composite in Rec.709
    from walkswap.io.color import linear_to_srgb_codes

    inp = oiio.ImageInput.open(str(out / frame_path("composite/composite.####.png", first + 10)))
    png = inp.read_image(oiio.UINT8)
    inp.close()
    want = linear_to_srgb_codes(_apply(_processor("ACEScg", "lin_rec709_scene"), comp), 8)
    assert np.abs(png.astype(int) - want.astype(int)).max() <= 1


def test_movie_frames_decoded_from_their_codes(tmp_path):
    """A LogC3 movie: OCIO on the decoder's 8-bit codes, in the working space."""
    import cv2

    from walkswap.io.color import linear_to_srgb_codes

    path = tmp_path / "walk.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 24, (64, 48))
    for level in (60, 140, 220):
        writer.write(np.full((48, 64, 3), level, np.uint8))
    writer.release()
    plain = open_sequence(path)
    logc = open_sequence(path, colorspace=LOGC3, working="ACEScg")
    proc = _processor(LOGC3, "ACEScg")
    for (f, srgb), (g, image) in zip(plain, logc):
        assert f == g
        # the decoder's codes, from walkswap's exact sRGB decoding of them
        codes = linear_to_srgb_codes(srgb, 8)
        assert_allclose(image, _apply(proc, codes / 255.0), rtol=1e-5, atol=1e-6)
        assert_allclose(logc.read(f), image)
    assert np.abs(image - srgb).max() > 0.1
