"""Multichannel EXR layers: names, order, depth precision, metadata, atomicity."""

from __future__ import annotations

import os

import numpy as np
import OpenImageIO as oiio
import pytest
from iotest_helpers import write_exr_oiio
from numpy.testing import assert_allclose, assert_array_equal

from walkswap.errors import InputError
from walkswap.io import read_layers, write_layers
from walkswap.io.layers import order_channels


def images_mod_openexr():
    from walkswap.io import images

    return images._openexr()


def _planes(rng, names, h=5, w=7):
    return {n: rng.random((h, w), dtype=np.float32) for n in names}


def _header(path):
    inp = oiio.ImageInput.open(str(path))
    try:
        spec = inp.spec()
        formats = [str(t) for t in spec.channelformats] or [str(spec.format)] * spec.nchannels
        return list(spec.channelnames), formats, spec.get_string_attribute("oiio:ColorSpace")
    finally:
        inp.close()


def test_layers_roundtrip_by_name(tmp_path, rng):
    names = ["cleanplate.R", "cleanplate.G", "cleanplate.B", "R", "G", "B", "A",
             "matte.A", "avatar.R", "avatar.G", "avatar.B", "avatar.A", "depth.Z", "occlusion.A"]
    layers = _planes(rng, names)
    layers["depth.Z"] = layers["depth.Z"] * 250.0 + 1000.0  # metres: beyond half precision
    layers["matte.A"] = layers["matte.A"] > 0.5  # bool matte
    path = tmp_path / "passes.exr"
    write_layers(path, layers)
    back = read_layers(path)
    assert set(back) == set(names)
    for n in names:
        assert back[n].shape == (5, 7) and back[n].dtype == np.float32
        if n == "depth.Z":
            assert_array_equal(back[n], layers[n])  # stored as float32
        else:
            assert_allclose(back[n], np.asarray(layers[n], np.float32), rtol=2.0 ** -11, atol=0)
    stored, formats, cs = _header(path)
    assert cs == "lin_rec709_scene"
    assert dict(zip(stored, formats))["depth.Z"] == "float"
    assert dict(zip(stored, formats))["R"] == "half"
    assert stored[:4] == ["R", "G", "B", "A"]


def test_channel_order():
    given = ["cleanplate.R", "A", "matte.A", "cleanplate.G", "R", "G", "B", "Y", "depth.Z"]
    assert order_channels(given) == ["R", "G", "B", "A", "Y", "cleanplate.R", "cleanplate.G",
                                     "matte.A", "depth.Z"]


def test_depth_half_when_asked(tmp_path, rng):
    layers = _planes(rng, ["R", "G", "B", "depth.Z"])
    write_layers(tmp_path / "a.exr", layers, depth_channels_float=False)
    _, formats, _ = _header(tmp_path / "a.exr")
    assert formats == ["half"] * 4
    write_layers(tmp_path / "b.exr", layers, half=False, compression="piz")
    _, formats, _ = _header(tmp_path / "b.exr")
    assert formats == ["float"] * 4
    assert_array_equal(read_layers(tmp_path / "b.exr")["G"], layers["G"])


def test_read_layers_of_foreign_file(tmp_path):
    # Written by OIIO directly in an odd order: read back by name.
    planes = np.stack([np.full((2, 3), v, np.float32) for v in (0.5, 0.25, 2.0)], axis=-1)
    write_exr_oiio(tmp_path / "x.exr", planes, ["matte.A", "B", "depth.Z"], fmt=oiio.FLOAT)
    back = read_layers(tmp_path / "x.exr")
    assert_allclose(back["matte.A"], 0.5)
    assert_allclose(back["B"], 0.25)
    assert_allclose(back["depth.Z"], 2.0)


def test_write_layers_checks(tmp_path, rng):
    with pytest.raises(ValueError, match="non-empty mapping"):
        write_layers(tmp_path / "a.exr", {})
    with pytest.raises(ValueError, match=r"layers\['B'\] has shape"):
        write_layers(tmp_path / "a.exr", {"R": np.zeros((2, 2)), "B": np.zeros((3, 2))})
    with pytest.raises(ValueError, match=r"must be \(H, W\)"):
        write_layers(tmp_path / "a.exr", {"R": np.zeros((2, 2, 1))})
    with pytest.raises(ValueError, match="invalid channel name"):
        write_layers(tmp_path / "a.exr", {"matte.": np.zeros((2, 2))})
    with pytest.raises(InputError, match="unknown EXR compression"):
        write_layers(tmp_path / "a.exr", {"R": np.zeros((2, 2))}, compression="gzip")
    assert os.listdir(tmp_path) == []


def test_write_layers_failure_is_atomic(tmp_path, monkeypatch):
    from walkswap.io import images as images_mod

    write_layers(tmp_path / "a.exr", {"R": np.zeros((2, 2))})
    before = (tmp_path / "a.exr").read_bytes()

    class Boom:
        has_error = True

        def open(self, name, spec):
            return False

        def write_image(self, pixels):  # pragma: no cover - never reached
            return False

        def close(self):
            return True

        def geterror(self):
            return "simulated open failure"

    monkeypatch.setattr(images_mod, "_openexr", lambda: None)  # through OpenImageIO
    monkeypatch.setattr(images_mod.oiio.ImageOutput, "create", staticmethod(lambda _p: Boom()))
    with pytest.raises(InputError, match="simulated open failure"):
        write_layers(tmp_path / "a.exr", {"R": np.ones((2, 2))})
    assert os.listdir(tmp_path) == ["a.exr"]
    assert (tmp_path / "a.exr").read_bytes() == before


def test_read_layers_multipart(tmp_path):
    # Two parts whose channels are both called R, G, B (as some writers do):
    # the later part's channels get its part name as layer prefix.
    path = str(tmp_path / "mp.exr")
    first = oiio.ImageSpec(3, 2, 3, oiio.FLOAT)
    first.attribute("oiio:subimagename", "rgba")
    second = oiio.ImageSpec(3, 2, 3, oiio.FLOAT)
    second.attribute("oiio:subimagename", "cleanplate")
    out = oiio.ImageOutput.create(path)
    assert out.open(path, (first, second))
    assert out.write_image(np.full((2, 3, 3), 0.5, np.float32))
    assert out.open(path, second, "AppendSubimage")
    assert out.write_image(np.full((2, 3, 3), 0.25, np.float32))
    assert out.close()
    back = read_layers(path)
    assert sorted(back) == ["B", "G", "R", "cleanplate.B", "cleanplate.G", "cleanplate.R"]
    assert_allclose(back["G"], 0.5)
    assert_allclose(back["cleanplate.G"], 0.25)


def _passes_like(rng, h=37, w=53):
    """The passes' channel set, with values that test a half conversion."""
    names = ["R", "G", "B", "A", "cleanplate.R", "cleanplate.G", "cleanplate.B", "matte.A",
             "avatar.R", "avatar.G", "avatar.B", "avatar.A", "depth.Z", "occlusion.A",
             "shadow.A"]
    layers = _planes(rng, names, h, w)
    layers["R"][0, :6] = [np.nan, np.inf, -np.inf, 7e4, -0.0, 3e-8]  # beyond half, subnormal
    layers["cleanplate.G"] *= 40.0                                    # HDR
    layers["depth.Z"] = layers["depth.Z"] * 250.0 + 1000.0
    layers["matte.A"] = layers["matte.A"] > 0.5
    return layers


@pytest.mark.skipif(images_mod_openexr() is None, reason="the OpenEXR bindings are not installed")
@pytest.mark.parametrize("compression", ["none", "zips", "zip", "piz", "dwaa"])
@pytest.mark.parametrize("depth_float", [True, False])
def test_openexr_writer_stores_what_openimageio_stores(tmp_path, rng, monkeypatch, compression,
                                                       depth_float):
    from walkswap.io import images as images_mod

    layers = _passes_like(rng)
    fast, slow = tmp_path / "fast.exr", tmp_path / "slow.exr"
    write_layers(fast, layers, compression=compression, depth_channels_float=depth_float)
    with monkeypatch.context() as m:
        m.setattr(images_mod, "_openexr", lambda: None)
        write_layers(slow, layers, compression=compression, depth_channels_float=depth_float)
    assert _header(fast) == _header(slow)
    a, b = read_layers(fast), read_layers(slow)
    assert set(a) == set(b) == set(layers)
    for name in layers:
        assert_array_equal(a[name], b[name], err_msg=name)  # NaN == NaN here
    inp = oiio.ImageInput.open(str(fast))
    assert inp.spec().get_string_attribute("compression") == compression
    inp.close()


@pytest.mark.skipif(images_mod_openexr() is None, reason="the OpenEXR bindings are not installed")
def test_openexr_bytes_do_not_depend_on_threads(tmp_path, rng, monkeypatch):
    from walkswap.io import images as images_mod

    layers = _passes_like(rng, h=300, w=64)  # several zip blocks of 16 lines
    written = []
    for threads in (1, 3, 1):
        monkeypatch.setattr(images_mod, "EXR_THREADS", threads)
        write_layers(tmp_path / "a.exr", layers)
        written.append((tmp_path / "a.exr").read_bytes())
    assert written[0] == written[1] == written[2]
