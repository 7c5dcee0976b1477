"""read_mask: mattes read as coverage (no colour decoding), one channel, fast."""

import numpy as np
import OpenImageIO as oiio
import pytest

from walkswap.errors import SequenceError
from walkswap.io import open_sequence, write_image
from walkswap.io.images import read_mask


def _ramp(width=256):
    # every 8-bit code once per row: codes 0..255
    return np.tile(np.arange(width, dtype=np.float32) / 255.0, (4, 1))


def test_8bit_matte_splits_at_half_of_the_codes_not_at_linear_half(tmp_path):
    path = tmp_path / "m.png"
    spec = oiio.ImageSpec(256, 4, 1, oiio.UINT8)
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), spec)
    out.write_image(np.ascontiguousarray((_ramp() * 255).round().astype(np.uint8)[:, :, None]))
    out.close()
    mask = read_mask(path)
    assert mask.shape == (4, 256) and mask.dtype == bool
    # codes 128..255 are inside; an sRGB decode would have split at code 188
    assert np.array_equal(mask[0], np.arange(256) >= 128)


def test_16bit_and_float_mattes_and_the_threshold(tmp_path):
    m = np.zeros((6, 8), np.float32)
    m[2:4, 3:6] = 0.7
    m[0, 0] = 0.3
    for name in ("m16.png", "m.exr"):
        path = tmp_path / name
        write_image(path, m, bit_depth=16) if name.endswith(".png") else write_image(path, m)
        assert np.array_equal(read_mask(path), m > 0.5)
        assert np.array_equal(read_mask(path, threshold=0.2), m > 0.2)


def test_rgb_matte_uses_the_first_channel(tmp_path):
    rgb = np.zeros((5, 7, 3), np.float32)
    rgb[1:3, 2:4, 0] = 1.0
    rgb[4, 6, 1] = 1.0                      # green only: not the matte
    path = tmp_path / "m.png"
    write_image(path, rgb)
    assert np.array_equal(read_mask(path), rgb[..., 0] > 0.5)


def test_nan_in_a_float_matte_is_refused_naming_the_file(tmp_path):
    m = np.zeros((4, 4), np.float32)
    m[1, 1] = np.nan
    path = tmp_path / "m.exr"
    write_image(path, m)
    with pytest.raises(SequenceError, match="NaN") as err:
        read_mask(path, frame=1001)
    assert "m.exr" in str(err.value) and "1001" in str(err.value)


def test_sequence_read_mask_equals_thresholded_read_for_binary_mattes(tmp_path):
    rng = np.random.default_rng(1)
    for f in (1, 2, 3):
        write_image(tmp_path / f"matte.{f:04d}.png", (rng.random((9, 11)) > 0.6).astype(np.float32))
    seq = open_sequence(str(tmp_path / "matte.####.png"))
    for f in seq.frames:
        assert np.array_equal(seq.read_mask(f), seq.read(f)[..., 0] > 0.5)
