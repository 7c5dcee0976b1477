"""Occlusion masks and compositing on a synthetic shot with a pillar in front
of the walking line (true occluder mask, true clean plate known)."""

import numpy as np
import pytest

from walkswap.composite import composite_frame, pass_layers
from walkswap.occlusion import estimate_occlusion, polygon_mask

# The noisy shot's composite against the true plate, in 8-bit codes, outside
# the avatar and the occluder.  Measured with the default histogram-mode
# plate over every third frame: median 0, 99th percentile 2, 99.9th 3,
# worst 5 codes (98.7 % of the pixels within 1).  The bounds leave the worst
# case one code of room, no more.
NOISY_P99_CODES = 2
NOISY_MAX_CODES = 6


def _chain(shot, frames):
    """Plate, mattes, track and estimated occluder from a shot's frames, as `walkswap run`."""
    from walkswap.background import build_plate
    from walkswap.background.histogram import HistogramModeBackground
    from walkswap.body.model import BodyModel
    from walkswap.body.raster import SilhouetteRasterizer
    from walkswap.match.track import fit_track
    from walkswap.matte import compute_matte

    plate = build_plate(HistogramModeBackground(), lambda: iter(frames))
    # the pipeline keeps the plate as a half-float EXR and composites from that
    plate = plate.astype(np.float16).astype(np.float32)
    mattes = np.stack([compute_matte(im, plate) for _f, im in frames])
    track = fit_track(mattes, shot.frame_numbers, shot.setup)
    raster = SilhouetteRasterizer(shot.setup.camera,
                                  BodyModel(shot.setup.height_m, girth=track.summary["girth"]),
                                  shot.setup.walk, scale=1.0)
    models = [raster.render(p) > 0 for p in track.params]
    occ = estimate_occlusion(plate, mattes, models)
    return plate, mattes, track, occ


@pytest.fixture(scope="module")
def pillar_shots():
    """The pillar shot twice: with sensor noise (as a camera gives it) and without.

    The noise-free shot is the same scene and motion with ``noise=0`` (the
    generator's option); it shares the noisy shot's renderer, so each frame
    is rendered once and its clean and noisy versions come from that render.
    """
    import dataclasses

    from walkswap.testing import synthetic_walker

    shot = synthetic_walker(n_frames=80, width=640, height=360, occluder=True, seed=5)
    clean = dataclasses.replace(shot, noise=0.0)
    noisy_frames, clean_frames = [], []
    for f in shot.frame_numbers:
        noisy_frames.append((f, shot.render_frame(f)))
        clean_frames.append((f, clean.render_frame(f)))
    assert np.abs(clean_frames[0][1] - noisy_frames[0][1]).max() > 0.005   # it is noisy
    return {"noisy": (shot, *_chain(shot, noisy_frames)),
            "clean": (clean, *_chain(clean, clean_frames))}


@pytest.fixture(scope="module")
def pillar_case(pillar_shots):
    shot, plate, mattes, track, occ = pillar_shots["noisy"]
    true = np.stack([shot.true_matte(f) for f in shot.frame_numbers])
    rows = np.flatnonzero(true.any(axis=(0, 2)))
    cols = np.flatnonzero(true.any(axis=(0, 1)))
    band = np.zeros(true.shape[1:], bool)
    band[rows.min():rows.max() + 1, cols.min():cols.max() + 1] = True
    return shot, plate, mattes, track, occ, band


def _renderer(track):
    from walkswap.avatar import AvatarRenderer, default_rig_path, load_rig

    rig = load_rig(default_rig_path())
    return rig, AvatarRenderer(rig, track)


def _codes(linear):
    """8-bit sRGB codes exactly as the composite PNG stores them."""
    from walkswap.io.color import linear_to_srgb_codes

    return linear_to_srgb_codes(linear, 8).astype(int)


def _outside_avatar(rgba, px=2):
    """Pixels at least ``px`` pixels away from any avatar coverage (alpha > 0)."""
    import cv2

    avatar = (rgba[..., 3] > 0).astype(np.uint8)
    return ~cv2.dilate(avatar, np.ones((2 * px + 1, 2 * px + 1), np.uint8)).astype(bool)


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
    shot, plate, mattes, track, occ, band = pillar_case
    _rig, renderer = _renderer(track)
    true_plate8 = _codes(shot.plate)
    behind = 0
    for i in range(0, len(track.frames), 3):
        rgba, depth = renderer.render(i)
        comp = composite_frame(plate, rgba, occ)
        avatar = rgba[..., 3] > 0
        # no avatar pixel inside the true occluder: there the composite is
        # the plate, exactly
        inside = shot.occluder_mask & avatar
        behind += int(inside.sum())
        np.testing.assert_array_equal(comp[inside][:, :3], plate[inside])
        # Outside the avatar and the occluder the composite is the estimated
        # plate.  This shot has sensor noise (sigma 0.004 linear, about 6 codes
        # in its darkest areas) and the plate is estimated from the noisy
        # frames, so it is within the noise of the true plate, not exact: a
        # code or two almost everywhere, a few codes at worst.  The exact
        # criterion is checked on the noise-free shot below.
        rest = _outside_avatar(rgba) & ~shot.occluder_mask
        err = np.abs(_codes(comp[..., :3])[rest] - true_plate8[rest]).max(axis=1)
        assert np.percentile(err, 99) <= NOISY_P99_CODES
        assert err.max() <= NOISY_MAX_CODES
    assert behind > 0      # the avatar did pass behind the pillar


@pytest.mark.slow
def test_composite_is_the_true_plate_outside_avatar_and_occluder(pillar_shots):
    """Issue 5: outside the avatar and the occluder, the 8-bit composite equals
    the true clean plate within 1/255 (noise-free shot, plate estimated by the
    pipeline's default model and stored as half float, as `walkswap run` does)."""
    from walkswap.shadow import ContactShadow

    shot, plate, mattes, track, occ = pillar_shots["clean"]
    rig, renderer = _renderer(track)
    shadow = ContactShadow(rig, track)
    true_plate8 = _codes(shot.plate)
    checked = 0
    for i in range(0, len(track.frames), 3):
        rgba, _depth = renderer.render(i)
        rest = _outside_avatar(rgba) & ~shot.occluder_mask
        comp8 = _codes(composite_frame(plate, rgba, occ)[..., :3])
        diff = np.abs(comp8 - true_plate8).max(axis=2)
        assert diff[rest].max() <= 1, (i, np.argwhere(rest & (diff > 1))[:5])
        # with the contact shadow the same holds wherever the shadow does not reach
        s = shadow.render(i)
        comp8 = _codes(composite_frame(plate, rgba, occ, shadow=s)[..., :3])
        diff = np.abs(comp8 - true_plate8).max(axis=2)
        assert diff[rest & (s == 0)].max() <= 1
        assert (rest & (s > 0)).sum() > 0      # (and it does reach somewhere)
        checked += int(rest.sum())
    assert checked > 0.9 * 27 * shot.plate.shape[0] * shot.plate.shape[1]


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
    assert {"cleanplate.R", "matte.A", "avatar.A", "depth.Z", "occlusion.A"} <= set(layers)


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
    assert np.all(np.isinf(back["depth.Z"]))


def test_passes_exr_layers_in_oiiotool(tmp_path):
    import shutil
    import subprocess

    path, _ = _write_passes(tmp_path)
    tool = shutil.which("oiiotool")
    if tool is None:
        pytest.skip("oiiotool is not installed (Debian package openimageio-tools)")
    info = subprocess.run([tool, "--info", "-v", str(path)], capture_output=True, text=True,
                          check=True).stdout
    for name in ("cleanplate.R", "matte.A", "depth.Z", "occlusion.A"):
        assert name in info
