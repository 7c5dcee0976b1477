"""Single-image read/write: formats, bit depths, sRGB, alpha, metadata, atomic writes."""

from __future__ import annotations

import contextlib
import os

import cv2
import numpy as np
import OpenImageIO as oiio
import pytest
from iotest_helpers import (
    gradient,
    srgb_decode_reference,
    srgb_encode_reference,
    write_codes_cv2,
    write_exr_oiio,
)
from numpy.testing import assert_allclose, assert_array_equal

from walkswap.errors import InputError, SequenceError
from walkswap.io import (
    EXR_COMPRESSIONS,
    linear_to_srgb,
    read_header,
    read_image,
    read_rgb,
    srgb_to_linear,
    write_image,
)
from walkswap.io import images as images_mod
from walkswap.io.atomic import TMP_MARK


def _colorspace(path) -> str:
    inp = oiio.ImageInput.open(str(path))
    assert inp is not None, oiio.geterror()
    try:
        return inp.spec().get_string_attribute("oiio:ColorSpace", "")
    finally:
        inp.close()


def _spec_attr(path, name):
    inp = oiio.ImageInput.open(str(path))
    try:
        spec = inp.spec()
        return spec.getattribute(name), str(spec.format), list(spec.channelnames), \
            [str(t) for t in spec.channelformats]
    finally:
        inp.close()


# --- colour transfer functions -------------------------------------------------------


def test_srgb_curves_known_values():
    # Hand-computed: ((0.5 + 0.055) / 1.055) ** 2.4 = 0.21404114...
    assert_allclose(srgb_to_linear(np.array([0.0, 0.5, 1.0])), [0.0, 0.21404114, 1.0], rtol=1e-7)
    # Linear segment below the knee: 0.02 / 12.92.
    assert_allclose(srgb_to_linear(np.array([0.02])), [0.02 / 12.92], rtol=1e-12)
    # The two knees map onto each other.
    assert_allclose(srgb_to_linear(np.array([0.04045])), [0.04045 / 12.92], rtol=1e-12)
    assert_allclose(linear_to_srgb(np.array([0.0031308])), [0.0031308 * 12.92], rtol=1e-12)
    assert_allclose(linear_to_srgb(np.array([0.21404114, 1.0])), [0.5, 1.0], rtol=1e-7)


def test_srgb_curves_invert_and_keep_float32():
    x = np.linspace(0, 1, 1001, dtype=np.float32)
    y = srgb_to_linear(x)
    assert y.dtype == np.float32
    assert_allclose(linear_to_srgb(y), x, atol=2e-6)
    assert np.all(np.diff(y) > 0)


# --- PNG -------------------------------------------------------------------------------


def test_png8_roundtrip_within_one_code(tmp_path, rng):
    img = rng.random((9, 11, 3), dtype=np.float32)
    write_image(tmp_path / "a.png", img)
    back, names = read_image(tmp_path / "a.png")
    assert names == ["R", "G", "B"]
    assert back.dtype == np.float32 and back.shape == img.shape
    # Within half a code value in the encoded domain.
    assert_allclose(srgb_encode_reference(back), srgb_encode_reference(img), atol=0.5 / 255 + 1e-6)


def test_png16_roundtrip_tighter(tmp_path, rng):
    img = rng.random((9, 11, 3), dtype=np.float32)
    write_image(tmp_path / "a.png", img, bit_depth=16)
    assert _spec_attr(tmp_path / "a.png", "oiio:ColorSpace")[1] == "uint16"
    back = read_rgb(tmp_path / "a.png")
    assert_allclose(srgb_encode_reference(back), srgb_encode_reference(img),
                    atol=0.5 / 65535 + 1e-6)
    assert_allclose(back, img, atol=2e-5)


def test_png_codes_are_srgb_encoded_and_alpha_is_not(tmp_path):
    rgba = np.zeros((2, 3, 4), np.float32)
    rgba[..., 0] = 0.5
    rgba[..., 1] = 0.2
    rgba[..., 2] = 0.0
    rgba[..., 3] = 0.5
    write_image(tmp_path / "a.png", rgba)
    raw = cv2.imread(str(tmp_path / "a.png"), cv2.IMREAD_UNCHANGED)  # independent reader, BGRA
    # sRGB(0.5) = 0.7354 -> 188; sRGB(0.2) = 0.4845 -> 124; alpha 0.5 -> 128 (not encoded).
    assert_array_equal(raw[0, 0], [0, 124, 188, 128])
    back, names = read_image(tmp_path / "a.png")
    assert names == ["R", "G", "B", "A"]
    assert_allclose(back[0, 0, 3], 128 / 255, rtol=1e-6)  # alpha decoded linearly
    # Colour is straight, not premultiplied by alpha.
    assert_allclose(back[0, 0, 0], srgb_decode_reference(188, 255), rtol=1e-6)


def test_single_channel_matte_png_not_encoded(tmp_path):
    matte = np.zeros((4, 5), bool)
    matte[1:3, 2:4] = True
    write_image(tmp_path / "m.png", matte)
    raw = cv2.imread(str(tmp_path / "m.png"), cv2.IMREAD_UNCHANGED)
    assert_array_equal(raw, matte.astype(np.uint8) * 255)
    soft = np.full((2, 2), 0.25, np.float32)
    write_image(tmp_path / "s.png", soft)
    # 0.25 * 255 = 63.75 -> 64, no sRGB curve.
    assert cv2.imread(str(tmp_path / "s.png"), cv2.IMREAD_UNCHANGED)[0, 0] == 64
    back, names = read_image(tmp_path / "s.png")
    assert names == ["Y"]
    assert_allclose(back[..., 0], 64 / 255, rtol=1e-6)


def test_uint8_matte_input(tmp_path):
    matte = np.array([[0, 255], [128, 0]], np.uint8)
    write_image(tmp_path / "m.png", matte)
    assert_array_equal(cv2.imread(str(tmp_path / "m.png"), cv2.IMREAD_UNCHANGED), matte)


# --- EXR -------------------------------------------------------------------------------


def test_exr_half_roundtrip(tmp_path, rng):
    img = rng.random((7, 9, 3), dtype=np.float32) * 4.0  # scene-linear, above 1 too
    write_image(tmp_path / "a.exr", img)
    back, names = read_image(tmp_path / "a.exr")
    assert names == ["R", "G", "B"]
    _, fmt, _, _ = _spec_attr(tmp_path / "a.exr", "compression")
    assert fmt == "half"
    assert_allclose(back, img, rtol=2.0 ** -11, atol=0)
    assert_array_equal(back, img.astype(np.float16).astype(np.float32))


def test_exr_float_roundtrip_exact(tmp_path, rng):
    img = rng.random((5, 6, 4), dtype=np.float32) * 1000.0
    write_image(tmp_path / "a.exr", img, half=False)
    back, names = read_image(tmp_path / "a.exr")
    assert names == ["R", "G", "B", "A"]
    assert_array_equal(back, img)


def test_exr_custom_channel_names_and_z_float(tmp_path, rng):
    img = rng.random((4, 5, 3), dtype=np.float32)
    img[..., 2] *= 1234.5  # depth in metres
    write_image(tmp_path / "a.exr", img, channels=["matte.A", "Y", "Z"])
    back, names = read_image(tmp_path / "a.exr")
    got = {n: back[..., i] for i, n in enumerate(names)}
    assert set(got) == {"matte.A", "Y", "Z"}
    assert_array_equal(got["Z"], img[..., 2])  # float, exact
    assert_allclose(got["matte.A"], img[..., 0], rtol=2.0 ** -11)


@pytest.mark.parametrize("compression", EXR_COMPRESSIONS)
def test_exr_compressions(tmp_path, compression):
    img = gradient(16, 32, 3)
    write_image(tmp_path / "a.exr", img, compression=compression)
    stored, *_ = _spec_attr(tmp_path / "a.exr", "compression")
    assert stored == compression
    back = read_rgb(tmp_path / "a.exr")
    lossy = compression in ("b44", "b44a", "dwaa", "dwab")
    assert_allclose(back, img, atol=0.02 if lossy else 5e-4)


def test_exr_channel_order_remapped_by_name(tmp_path):
    h, w = 3, 4
    planes = np.stack([np.full((h, w), v, np.float32) for v in (0.1, 0.2, 0.3)], axis=-1)
    write_exr_oiio(tmp_path / "bgr.exr", planes, ["B", "G", "R"])
    rgb = read_rgb(tmp_path / "bgr.exr")
    assert_allclose(rgb[0, 0], [0.3, 0.2, 0.1], rtol=1e-3)


def test_exr_data_window_placed_in_display_window(tmp_path):
    spec = oiio.ImageSpec(3, 2, 3, oiio.FLOAT)
    spec.x, spec.y = 4, 1
    spec.full_x, spec.full_y, spec.full_width, spec.full_height = 0, 0, 8, 5
    path = str(tmp_path / "bbox.exr")
    out = oiio.ImageOutput.create(path)
    assert out.open(path, spec)
    assert out.write_image(np.ones((2, 3, 3), np.float32))
    assert out.close()
    rgb = read_rgb(path)
    expected = np.zeros((5, 8, 3), np.float32)
    expected[1:3, 4:7] = 1.0
    assert_array_equal(rgb, expected)
    assert read_header(path)["width"] == 8 and read_header(path)["height"] == 5


# --- other formats, channel layouts --------------------------------------------------


@pytest.mark.parametrize("ext,top,dtype", [(".tif", 255, np.uint8), (".tif", 65535, np.uint16),
                                             (".png", 65535, np.uint16)])
def test_integer_files_decoded_from_srgb(tmp_path, ext, top, dtype):
    codes = np.array([[[0, top // 2, top], [top // 4, top // 8, 3]]], dtype=dtype)
    write_codes_cv2(tmp_path / f"c{ext}", codes)
    rgb = read_rgb(tmp_path / f"c{ext}")
    assert_allclose(rgb, srgb_decode_reference(codes, top), rtol=1e-6, atol=1e-9)


def test_jpeg_decoded_from_srgb(tmp_path):
    codes = np.full((16, 16, 3), (200, 100, 50), np.uint8)
    assert cv2.imwrite(str(tmp_path / "c.jpg"), codes[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, 100])
    rgb = read_rgb(tmp_path / "c.jpg")
    expect = srgb_decode_reference(np.array([200, 100, 50]), 255)
    assert_allclose(rgb.reshape(-1, 3).mean(axis=0), expect, rtol=0.03)


def test_grey_replicated_and_rgba_drops_alpha(tmp_path):
    grey = np.array([[0, 128], [255, 64]], np.uint8)
    write_codes_cv2(tmp_path / "g.png", grey)
    rgb = read_rgb(tmp_path / "g.png")
    assert rgb.shape == (2, 2, 3)
    for k in range(3):
        assert_allclose(rgb[..., k], srgb_decode_reference(grey, 255), rtol=1e-6)
    rgba = np.zeros((2, 2, 4), np.float32)
    rgba[..., :3] = 0.25
    rgba[..., 3] = 0.75
    write_image(tmp_path / "a.exr", rgba)
    assert_allclose(read_rgb(tmp_path / "a.exr"), 0.25)


def test_multilayer_exr_takes_unprefixed_rgb(tmp_path):
    planes = np.stack([np.full((2, 2), v, np.float32) for v in (0.9, 0.1, 0.2, 0.3, 0.5)], -1)
    write_exr_oiio(tmp_path / "l.exr", planes, ["cleanplate.R", "R", "G", "B", "A"])
    assert_allclose(read_rgb(tmp_path / "l.exr")[0, 0], [0.1, 0.2, 0.3], rtol=1e-3)


@pytest.mark.parametrize("names", [["U", "V"], ["a.R", "a.G", "a.B", "b.R", "b.G"]])
def test_wrong_channel_count(tmp_path, names):
    write_exr_oiio(tmp_path / "x.exr", np.zeros((2, 2, len(names))), names)
    with pytest.raises(SequenceError, match=f"expected 3 channels, got {len(names)}") as err:
        read_rgb(tmp_path / "x.exr", frame=12)
    assert err.value.frame == 12 and err.value.path.endswith("x.exr")


# --- broken files --------------------------------------------------------------------


def _broken(tmp_path, kind):
    good = tmp_path / "good.png"
    write_image(good, gradient(32, 32))
    data = good.read_bytes()
    path = tmp_path / f"{kind}.png"
    if kind == "zero":
        path.write_bytes(b"")
    elif kind == "text":
        path.write_text("this is not an image\n" * 20)
    elif kind == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif kind == "corrupt":
        mid = len(data) // 2
        path.write_bytes(data[:mid] + b"\x13" * 64 + data[mid + 64:])
    return path


@pytest.mark.parametrize("kind", ["zero", "text", "truncated", "corrupt", "missing"])
def test_broken_files_raise_sequence_error(tmp_path, kind):
    path = _broken(tmp_path, kind) if kind != "missing" else tmp_path / "missing.png"
    with pytest.raises(SequenceError) as err:
        read_rgb(path, frame=7)
    assert str(err.value).startswith(f"{path} frame 7: ")


# --- writing: metadata, errors, atomicity ----------------------------------------------


def test_colorspace_metadata_on_written_files(tmp_path):
    img = gradient(4, 4, 3)
    write_image(tmp_path / "a.exr", img)
    write_image(tmp_path / "a.png", img)
    write_image(tmp_path / "m.png", img[..., 0])
    write_image(tmp_path / "t.png", img, colorspace="lin_rec709_scene")
    assert _colorspace(tmp_path / "a.exr") == "lin_rec709_scene"
    assert _colorspace(tmp_path / "a.png") == "srgb_rec709_scene"
    assert _colorspace(tmp_path / "m.png") == "lin_rec709_scene"
    assert _colorspace(tmp_path / "t.png") == "lin_rec709_scene"
    # Independent of OIIO's reader: the PNG chunks themselves.
    assert b"sRGB" in (tmp_path / "a.png").read_bytes()[:200]
    gama = (tmp_path / "m.png").read_bytes()
    i = gama.index(b"gAMA")
    assert int.from_bytes(gama[i + 4:i + 8], "big") == 100000  # gamma 1.0
    assert b"colorInteropID" in (tmp_path / "a.exr").read_bytes()[:2000]
    # A PNG tagged linear holds the values unencoded, and reads back as such.
    raw = cv2.imread(str(tmp_path / "t.png"), cv2.IMREAD_UNCHANGED)[:, :, ::-1]
    assert_array_equal(raw, np.rint(img * 255).astype(np.uint8))
    assert_allclose(read_rgb(tmp_path / "t.png"), img, atol=0.5 / 255 + 1e-6)


def test_written_file_mode_follows_umask(tmp_path):
    write_image(tmp_path / "a.png", gradient(2, 2))
    mode = os.stat(tmp_path / "a.png").st_mode & 0o777
    old = os.umask(0)
    os.umask(old)
    assert mode == 0o666 & ~old


def _listing(d):
    return sorted(os.listdir(d))


def test_invalid_compression_leaves_nothing(tmp_path):
    with pytest.raises(InputError, match="unknown EXR compression 'lzma'"):
        write_image(tmp_path / "a.exr", gradient(), compression="lzma")
    assert _listing(tmp_path) == []


def test_invalid_bit_depth(tmp_path):
    with pytest.raises(InputError, match="bit depth must be 8 or 16"):
        write_image(tmp_path / "a.png", gradient(), bit_depth=12)
    assert _listing(tmp_path) == []


def test_unsupported_format(tmp_path):
    with pytest.raises(InputError, match="unsupported output format"):
        write_image(tmp_path / "a.bmp", gradient())


class _FailingOutput:
    """Stands in for an OIIO ImageOutput whose write fails half-way."""

    def __init__(self, mode):
        self.mode = mode
        self.has_error = False

    def open(self, name, spec):
        with open(name, "wb") as fh:  # a partial file under the temporary name
            fh.write(b"\x76\x2f\x31\x01partial")
        return True

    def write_image(self, pixels):
        if self.mode == "raise":
            raise RuntimeError("simulated crash in the writer")
        self.has_error = True
        return False

    def close(self):
        return True

    def geterror(self):
        return "simulated: no space left on device"


@pytest.mark.parametrize("mode", ["raise", "fail"])
@pytest.mark.parametrize("name", ["a.exr", "a.png"])
def test_failed_write_leaves_no_target_and_no_temp(tmp_path, monkeypatch, mode, name):
    monkeypatch.setattr(images_mod, "_openexr", lambda: None)  # EXR through OpenImageIO too
    monkeypatch.setattr(images_mod.oiio.ImageOutput, "create",
                        staticmethod(lambda _path: _FailingOutput(mode)))
    expected = RuntimeError if mode == "raise" else InputError
    with pytest.raises(expected) as err:      # RGBA: 8-bit RGB PNGs have a writer of their own
        write_image(tmp_path / name, gradient(c=4))
    if mode == "fail":
        assert "no space left on device" in str(err.value)
        assert str(err.value).startswith(str(tmp_path / name))
    assert _listing(tmp_path) == []


def test_failed_write_keeps_previous_target(tmp_path, monkeypatch):
    write_image(tmp_path / "a.png", np.zeros((2, 2, 4), np.float32))
    before = (tmp_path / "a.png").read_bytes()
    monkeypatch.setattr(images_mod.oiio.ImageOutput, "create",
                        staticmethod(lambda _path: _FailingOutput("fail")))
    with pytest.raises(InputError):
        write_image(tmp_path / "a.png", np.ones((2, 2, 4), np.float32))
    assert (tmp_path / "a.png").read_bytes() == before
    assert not [n for n in _listing(tmp_path) if TMP_MARK in n]


def test_a_full_disk_during_an_rgb_png_leaves_the_previous_file(tmp_path, monkeypatch):
    write_image(tmp_path / "a.png", np.zeros((8, 8, 3), np.float32))
    before = (tmp_path / "a.png").read_bytes()
    real_open = open

    class _Full:
        def __init__(self, fh):
            self.fh = fh

        def write(self, data):
            self.fh.write(bytes(data)[:3])
            raise OSError(28, "No space left on device")

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()

    monkeypatch.setattr(images_mod, "open", lambda p, mode="r", *a, **k: _Full(real_open(
        p, mode, *a, **k)), raising=False)
    with pytest.raises(InputError) as err:
        write_image(tmp_path / "a.png", np.ones((8, 8, 3), np.float32))
    assert str(err.value).startswith(str(tmp_path / "a.png"))
    assert "No space left on device" in str(err.value)
    assert (tmp_path / "a.png").read_bytes() == before
    assert _listing(tmp_path) == ["a.png"]


class _FailingOpenEXR:
    """Stands in for the OpenEXR bindings: the write leaves a partial file and fails."""

    scanlineimage = object()

    class Compression:
        ZIP_COMPRESSION = "zip"

    class File:
        def __init__(self, header, channels, threads):
            self.header, self.channels = header, channels

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def write(self, fh):
            fh.write(b"\x76\x2f\x31\x01partial")
            raise OSError(28, "No space left on device")


def test_failed_openexr_write_is_an_input_error_and_leaves_no_temp(tmp_path, monkeypatch):
    write_image(tmp_path / "a.exr", gradient())
    before = (tmp_path / "a.exr").read_bytes()
    monkeypatch.setattr(images_mod, "_openexr", lambda: _FailingOpenEXR)
    with pytest.raises(InputError, match="No space left on device") as err:
        write_image(tmp_path / "a.exr", np.ones((2, 2, 3), np.float32))
    assert str(err.value).startswith(str(tmp_path / "a.exr"))
    assert _listing(tmp_path) == ["a.exr"]
    assert (tmp_path / "a.exr").read_bytes() == before


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full here")
def test_a_full_disk_is_reported_by_the_openexr_writer(tmp_path, monkeypatch):
    # /dev/full fails every write with ENOSPC, as a full disk does; the
    # bindings' own file writer would not notice
    from walkswap.io import atomic as atomic_mod

    if images_mod._openexr() is None:
        pytest.skip("the OpenEXR bindings are not installed")

    @contextlib.contextmanager
    def to_dev_full(path, suffix=None):
        yield "/dev/full"

    monkeypatch.setattr(images_mod, "atomic_path", to_dev_full)
    assert atomic_mod.atomic_path is not to_dev_full
    with pytest.raises(InputError, match="No space left on device"):
        write_image(tmp_path / "a.exr", gradient())
    assert os.listdir(tmp_path) == []


def test_missing_directory(tmp_path):
    target = tmp_path / "nope" / "a.exr"
    with pytest.raises(InputError, match="does not exist") as err:
        write_image(target, gradient())
    assert err.value.path == str(target)


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0,
                    reason="root ignores directory permissions")
def test_unwritable_directory(tmp_path):
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o500)
    try:
        with pytest.raises(InputError, match="cannot write") as err:
            write_image(d / "a.png", gradient())
        assert err.value.path == str(d / "a.png")
    finally:
        d.chmod(0o700)


def test_argument_checks(tmp_path):
    with pytest.raises(ValueError, match="channels has 2 names"):
        write_image(tmp_path / "a.exr", gradient(), channels=["R", "G"])
    with pytest.raises(TypeError, match="image must be float, bool or uint8"):
        write_image(tmp_path / "a.exr", np.zeros((2, 2), np.int32))
    with pytest.raises(ValueError, match=r"shape \(H, W\) or \(H, W, C\)"):
        write_image(tmp_path / "a.exr", np.zeros((2, 2, 2, 2), np.float32))
    with pytest.raises(ValueError, match="channels must be given"):
        write_image(tmp_path / "a.exr", np.zeros((2, 2, 5), np.float32))
    assert _listing(tmp_path) == []


@pytest.fixture(params=["compiled", "numpy"])
def srgb_path(request, monkeypatch):
    """The 8-bit encoder's compiled loop, and its numpy path (the fallback)."""
    from walkswap.io import color

    if request.param == "compiled":
        if color._load_jit() is None:
            pytest.skip("numba is not available: only the numpy path runs here")
    else:
        monkeypatch.setattr(color, "_load_jit", lambda: None)
    return request.param


def test_srgb_codes_match_reference_exactly(rng, srgb_path):
    from walkswap.io.color import linear_to_srgb_codes

    x = np.concatenate([rng.random(200000, dtype=np.float32),
                        rng.random(200000, dtype=np.float32) ** 6,  # dense near black
                        np.array([np.nan, -1.0, 0.0, 1.0, 2.0, np.inf], np.float32)])
    clean = np.clip(np.nan_to_num(x.astype(np.float64), nan=0.0), 0, 1)
    for bits, top in ((8, 255), (16, 65535)):
        codes = linear_to_srgb_codes(x, bits)
        assert codes.dtype == (np.uint8 if bits == 8 else np.uint16)
        assert_array_equal(codes, np.rint(srgb_encode_reference(clean) * top))


def test_srgb8_codes_exact_at_every_code_boundary(srgb_path):
    """The 8-bit encoder's table: the floats on both sides of every code
    boundary (where a table off by one ulp would show), -0.0, the largest
    floats and NaNs of either sign, in odd shapes and strides."""
    from walkswap.io.color import linear_to_srgb_codes

    top = float(np.nextafter(np.float32(1.0), np.float32(0.0)))
    codes = np.arange(256)
    # the boundaries from the reference curve's inverse, bisected in float64
    lo, hi = np.zeros(255), np.full(255, top)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        above = np.rint(srgb_encode_reference(mid) * 255) >= codes[1:]
        hi, lo = np.where(above, mid, hi), np.where(above, lo, mid)
    b = hi.astype(np.float32).view(np.uint32).astype(np.int64)
    near = (b[:, None] + np.arange(-4, 5)).ravel().astype(np.uint32).view(np.float32)
    special = np.array([-0.0, 0.0, 1e-45, 1.0, np.nextafter(np.float32(1), np.float32(2)),
                        3.4e38, np.inf, -np.inf, np.nan, -np.nan, -1e-45], np.float32)
    x = np.concatenate([near, special])
    want = np.rint(srgb_encode_reference(np.clip(np.nan_to_num(x.astype(np.float64), nan=0.0),
                                                 0, 1)) * 255)
    assert_array_equal(linear_to_srgb_codes(x, 8), want)
    assert_array_equal(linear_to_srgb_codes(x[::-3], 8), want[::-3])
    assert_array_equal(linear_to_srgb_codes(x[:2300].reshape(-1, 4, 5)[..., ::2], 8),
                       want[:2300].reshape(-1, 4, 5)[..., ::2])
    assert linear_to_srgb_codes(np.float32(0.5), 8) == 188
    assert linear_to_srgb_codes(np.float64(0.5), 8).shape == ()


def test_half_to_float_has_numpys_values():
    from walkswap.io.images import _from_half

    every = np.arange(1 << 16, dtype=np.uint32).astype(np.uint16).view(np.float16)
    for plane in (every.reshape(256, 256), every.reshape(256, 256)[::3, 1::2], every[:0]):
        want, got = plane.astype(np.float32), _from_half(plane)
        assert got.dtype == np.float32 and got.shape == plane.shape
        nan = np.isnan(want)
        assert np.array_equal(np.isnan(got), nan)
        assert np.array_equal(got[~nan].view(np.uint32), want[~nan].view(np.uint32))


def test_half_conversion_has_numpys_bits(rng):
    from walkswap.io.images import _to_half

    special = np.array([-0.0, 0.0, 1e-45, -1e-45, 2.9e-8, 3e-8, 6e-8, 6.1e-5, 65504.0,
                        65519.99, 65520.0, -65520.0, 1e30, np.inf, -np.inf, 0.1, 1 / 3],
                       np.float32)
    bits = rng.integers(0, 2 ** 32, 417 * 960 - 17, dtype=np.uint64).astype(np.uint32)
    values = np.concatenate([special, bits.view(np.float32)]).reshape(-1, 417)
    with np.errstate(over="ignore", invalid="ignore"):
        want = values.astype(np.float16)
    for plane in (values, np.asfortranarray(values), np.dstack([values, values])[:, :, 1]):
        got = _to_half(plane)
        assert got.dtype == np.float16 and got.flags.c_contiguous
        nan = np.isnan(values)
        assert np.array_equal(np.isnan(got), nan)
        assert_array_equal(got.view(np.uint16)[~nan], want.view(np.uint16)[~nan])


def test_srgb_png_of_codes_is_write_images_file(tmp_path, rng):
    from walkswap.io.color import linear_to_srgb_codes
    from walkswap.io.images import write_srgb_png

    img = rng.random((21, 34, 3), dtype=np.float32) * 1.1
    write_image(tmp_path / "linear.png", img)
    write_srgb_png(tmp_path / "codes.png", linear_to_srgb_codes(img, 8))
    assert (tmp_path / "codes.png").read_bytes() == (tmp_path / "linear.png").read_bytes()
    back, names = read_image(tmp_path / "codes.png")
    assert names == ["R", "G", "B"]
    assert_allclose(back, np.clip(img, 0, 1), atol=0.006)
    with pytest.raises(ValueError, match="uint8"):
        write_srgb_png(tmp_path / "bad.png", img)


def test_an_rgb_png_is_huffman_coded_with_openimageios_tags(tmp_path, rng):
    """8-bit RGB (composites, QC images): the pixels and tags of OpenImageIO's
    own file, in a smaller one for a grainy frame (no strings to match)."""
    import cv2

    from walkswap.io.images import _png_chunks, _png_spec, _write_atomic, write_srgb_png

    yy, xx = np.mgrid[0:90, 0:160]
    smooth = np.stack([xx * 1.5, yy * 2.5, xx + yy], axis=-1)
    codes = np.clip(smooth + rng.normal(0, 6, smooth.shape), 0, 255).astype(np.uint8)
    write_srgb_png(tmp_path / "ours.png", codes)
    theirs = tmp_path / "oiio.png"
    _write_atomic(theirs, _png_spec(160, 90, ["R", "G", "B"], np.uint8, "sRGB"), codes)
    ours = (tmp_path / "ours.png").read_bytes()
    chunks = {kind: raw for kind, raw in _png_chunks(ours)}
    for kind, raw in _png_chunks(theirs.read_bytes()):
        if kind not in (b"IDAT", b"IEND"):
            assert chunks.get(kind) == raw, kind            # IHDR, sRGB, gAMA, cHRM...
    assert b"sRGB" in chunks
    assert len(ours) < 0.95 * theirs.stat().st_size
    back = cv2.imread(str(tmp_path / "ours.png"), cv2.IMREAD_UNCHANGED)[..., ::-1]
    assert np.array_equal(back, codes)
    img, names = read_image(tmp_path / "ours.png")
    assert names == ["R", "G", "B"]
    ref, _ = read_image(theirs)
    assert np.array_equal(img, ref)
    assert read_header(tmp_path / "ours.png")["format"] == "uint8"
