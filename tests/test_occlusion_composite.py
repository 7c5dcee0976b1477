"""Occlusion masks and compositing on a synthetic shot with a pillar in front
of the walking line (true occluder mask, true clean plate known)."""

import numpy as np
import pytest

from walkswap.composite import composite_frame, pass_layers
from walkswap.occlusion import estimate_occlusion, polygon_mask


@pytest.fixture(scope="module")
def pillar_case():
    from walkswap.background import build_plate
    from walkswap.background.histogram import HistogramModeBackground
    from walkswap.body.model import BodyModel
    from walkswap.body.raster import SilhouetteRasterizer
    from walkswap.match.track import fit_track
    from walkswap.matte import compute_matte
    from walkswap.testing import synthetic_walker

    shot = synthetic_walker(n_frames=80, width=640, height=360, occluder=True, seed=5)
    frames = [(f, im) for f, im in shot.frames()]
    plate = build_plate(HistogramModeBackground(), lambda: iter(frames))
    mattes = np.stack([compute_matte(im, plate) for _f, im in frames])
    track = fit_track(mattes, shot.frame_numbers, shot.setup)
    raster = SilhouetteRasterizer(shot.setup.camera,
                                  BodyModel(shot.setup.height_m, girth=track.summary["girth"]),
                                  shot.setup.walk, scale=1.0)
    models = [raster.render(p) > 0 for p in track.params]
    occ = estimate_occlusion(plate, mattes, models)
    true = np.stack([shot.true_matte(f) for f in shot.frame_numbers])
    rows = np.flatnonzero(true.any(axis=(0, 2)))
    cols = np.flatnonzero(true.any(axis=(0, 1)))
    band = np.zeros(true.shape[1:], bool)
    band[rows.min():rows.max() + 1, cols.min():cols.max() + 1] = True
    return shot, plate, mattes, track, occ, band


@pytest.mark.slow
def test_estimated_occlusion_matches_the_pillar(pillar_case):
    shot, plate, mattes, track, occ, band = pillar_case
    truth = shot.occluder_mask & band
    est = occ & band
    iou = (truth & est).sum() / (truth | est).sum()
    assert iou >= 0.8, iou
    # the walker's frames behind the pillar were interpolated, not lost
    assert np.all(np.isfinite(track.params))


@pytest.mark.slow
def test_composite_hides_the_avatar_behind_the_pillar(pillar_case):
    from pathlib import Path

    from walkswap.avatar import AvatarRenderer, load_rig
    from walkswap.io.color import linear_to_srgb

    shot, plate, mattes, track, occ, band = pillar_case
    rig = load_rig(Path(__file__).resolve().parents[1] / "samples" / "avatars" / "default"
                   / "avatar.yaml")
    renderer = AvatarRenderer(rig, track)
    true_plate8 = np.round(linear_to_srgb(np.clip(shot.plate, 0, 1)) * 255)
    behind = 0
    for i in range(0, len(track.frames), 3):
        rgba, depth = renderer.render(i)
        comp = composite_frame(plate, rgba, occ)
        comp8 = np.round(linear_to_srgb(np.clip(comp[..., :3], 0, 1)) * 255)
        avatar = rgba[..., 3] > 0
        # no avatar pixel inside the true occluder: there the composite is
        # the plate, exactly
        inside = shot.occluder_mask & avatar
        behind += int(inside.sum())
        np.testing.assert_array_equal(comp[inside][:, :3], plate[inside])
        # outside the avatar and the occluder: the true clean plate.  The shot
        # has sensor noise of about 6 code values in its darkest areas, so the
        # estimated plate is within 1 code almost everywhere, not everywhere.
        rest = ~avatar & ~occ
        err = np.abs(comp8[rest] - true_plate8[rest]).max(axis=1)
        assert np.mean(err <= 1) >= 0.98 and err.max() <= 8
    assert behind > 0      # the avatar did pass behind the pillar


def test_composite_layering_by_hand():
    plate = np.full((4, 4, 3), 0.5, np.float32)
    avatar = np.zeros((4, 4, 4), np.float32)
    avatar[1:3, 1:3] = [0.2, 0.1, 0.0, 0.5]          # premultiplied, half coverage
    occ = np.zeros((4, 4), bool)
    occ[2, 2] = True
    out = composite_frame(plate, avatar, occ)
    np.testing.assert_allclose(out[0, 0], [0.5, 0.5, 0.5, 1.0])
    np.testing.assert_allclose(out[1, 1, :3], [0.2 + 0.25, 0.1 + 0.25, 0.25])
    np.testing.assert_allclose(out[2, 2, :3], [0.5, 0.5, 0.5])     # the plate in front
    layers = pass_layers(composite=out, cleanplate=plate, matte=occ, avatar_rgba=avatar,
                         avatar_z=np.full((4, 4), np.inf, np.float32), occlusion=occ)
    assert list(layers)[:4] == ["R", "G", "B", "A"]
    assert {"cleanplate.R", "matte.A", "avatar.A", "avatar.Z", "occlusion.A"} <= set(layers)


def test_polygon_mask():
    m = polygon_mask([[[2, 2], [8, 2], [8, 6], [2, 6]]], 10, 8)
    assert m[4, 5] and not m[0, 0] and m.sum() == pytest.approx(6 * 4, abs=12)


def _write_passes(tmp_path):
    from walkswap.io import write_layers

    h, w = 8, 10
    comp = np.ones((h, w, 4), np.float32)
    layers = pass_layers(composite=comp, cleanplate=comp[..., :3], matte=np.zeros((h, w)),
                         avatar_rgba=np.zeros((h, w, 4), np.float32),
                         avatar_z=np.full((h, w), np.inf, np.float32),
                         occlusion=np.zeros((h, w)))
    path = tmp_path / "walkswap.1001.exr"
    write_layers(str(path), layers)
    return path, layers


def test_passes_exr_layers_read_back(tmp_path):
    from walkswap.io import read_layers

    path, layers = _write_passes(tmp_path)
    back = read_layers(str(path))
    assert set(back) == set(layers)
    assert np.all(np.isinf(back["avatar.Z"]))


def test_passes_exr_layers_in_oiiotool(tmp_path):
    import shutil
    import subprocess

    path, _ = _write_passes(tmp_path)
    tool = shutil.which("oiiotool")
    if tool is None:
        pytest.skip("oiiotool is not installed (Debian package openimageio-tools)")
    info = subprocess.run([tool, "--info", "-v", str(path)], capture_output=True, text=True,
                          check=True).stdout
    for name in ("cleanplate.R", "matte.A", "avatar.Z", "occlusion.A"):
        assert name in info
