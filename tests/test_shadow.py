"""walkswap.shadow: the contact shadow of the default avatar walking the true motion
of a synthetic shot (no matching involved), through the shot's camera."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from walkswap.shadow import ContactShadow, ShadowOptions, contact_shadow

N = 24


@pytest.fixture(scope="module")
def case():
    from walkswap.avatar import default_rig_path, load_rig
    from walkswap.match.base import MatchResult
    from walkswap.match.track import result_to_track
    from walkswap.testing import synthetic_walker

    shot = synthetic_walker(n_frames=N, width=320, height=180, occluder=True, seed=0)
    result = MatchResult(params=np.array(shot.params), scores=np.ones(N),
                         reasons=(None,) * N, stance=tuple(shot.stance))
    track = result_to_track(result, shot.frame_numbers, shot.setup,
                            matcher={"name": "truth", "options": {}, "version": None},
                            source={"pattern": None, "first_frame": shot.frame_numbers[0],
                                    "last_frame": shot.frame_numbers[-1], "width": 320,
                                    "height": 180, "fps": shot.setup.fps})
    rig = load_rig(default_rig_path())
    shadow = ContactShadow(rig, track)
    shot.close()
    return shot, track, rig, shadow


def _feet(track, i):
    """Ground points (x, z) under the middle of each foot, and the ankles' heights."""
    from walkswap.avatar.pose import tracked_points

    pts = tracked_points(track, i)
    out = {}
    for s in "lr":
        mid = 0.5 * (pts[f"ankle_{s}"] + pts[f"toe_{s}"])
        out[s] = (mid[[0, 2]], float(pts[f"ankle_{s}"][1]))
    return out


def _grid_value(g, xz):
    dens, x0, z0, cell = g
    i = int(round((xz[0] - x0) / cell))
    j = int(round((xz[1] - z0) / cell))
    return float(dens[j, i])


def _swing_frame(track):
    """The frame whose swinging ankle is highest above the planted one."""
    lift = [abs(_feet(track, i)["l"][1] - _feet(track, i)["r"][1]) for i in range(N)]
    return int(np.argmax(lift))


def test_darkest_under_the_stance_foot(case):
    shot, track, _rig, shadow = case
    i = _swing_frame(track)
    feet = _feet(track, i)
    stance = "l" if feet["l"][1] < feet["r"][1] else "r"
    swing = "r" if stance == "l" else "l"
    assert feet[swing][1] - feet[stance][1] > 0.05, "the chosen frame has a lifted foot"
    g = shadow.ground_density(i)
    dens = g[0]
    under_stance = _grid_value(g, feet[stance][0])
    under_swing = _grid_value(g, feet[swing][0])
    # under the planted sole the ground is as dark as the shadow gets (a foot
    # is about two blur radii wide, so the soft shadow peaks at 0.6-0.8) ...
    assert under_stance > 0.6 and under_stance >= 0.95 * dens.max()
    # ... under the lifted foot it is fainter (faded and spread with height)
    assert under_swing < 0.8 * under_stance
    # and the darkest cell lies within a foot's length of the planted foot
    j, k = np.unravel_index(np.argmax(dens), dens.shape)
    darkest = np.array([g[1] + k * g[3], g[2] + j * g[3]])
    assert np.linalg.norm(darkest - feet[stance][0]) < 0.2


def test_zero_far_from_the_feet(case):
    shot, track, _rig, shadow = case
    cam = track.setup.camera
    for i in (0, N // 2, N - 1):
        s = shadow.render(i)
        assert s.dtype == np.float32 and s.shape == (180, 320)
        assert 0.0 <= s.min() and s.max() <= shadow.options.strength + 1e-6
        assert s.max() > 0.3
        # ground points more than 1.5 m from both feet get exactly nothing
        ys, xs = np.mgrid[0:180, 0:320]
        g = cam.unproject_to_plane(np.stack([xs, ys], axis=-1).astype(float))
        feet = _feet(track, i)
        d = np.min([np.hypot(g[..., 0] - f[0][0], g[..., 2] - f[0][1])
                    for f in feet.values()], axis=0)
        far = ~np.isfinite(d) | (d > 1.5)
        assert far.sum() > 0.5 * far.size
        assert np.all(s[far] == 0.0)
        # nothing above the horizon or on the upper body
        assert np.all(s[:60] == 0.0)


def test_shadow_is_not_drawn_on_the_occluder(case):
    from walkswap.composite import composite_frame

    shot, track, _rig, shadow = case
    occ = shot.occluder_mask
    plate = shot.plate
    hits = 0
    for i in range(N):
        s = shadow.render(i)
        on_pillar = occ & (s > 0.01)
        if not on_pillar.any():
            continue
        hits += 1
        comp = composite_frame(plate, np.zeros(plate.shape[:2] + (4,), np.float32), occ,
                               shadow=s)
        # the pillar in front is drawn back as it is, shadow or not
        assert_allclose(comp[occ][:, :3], plate[occ])
        # beside it the floor is darkened by exactly the shadow
        floor = ~occ & (s > 0.01)
        assert_allclose(comp[floor][:, :3], plate[floor] * (1 - s[floor, None]), rtol=1e-6)
    assert hits > 0, "the shadow reached the pillar's pixels in some frame"


def test_options_and_unfitted_rows(case):
    shot, track, rig, shadow = case
    i = _swing_frame(track)
    base = shadow.density(i)
    # strength only scales
    weak = ContactShadow(rig, track, options=ShadowOptions(strength=0.25)).render(i)
    assert_allclose(weak, 0.25 * base, atol=1e-6)
    # a wider blur spreads the same shadow over more pixels
    wide = ContactShadow(rig, track, options=ShadowOptions(radius_m=0.15)).density(i)
    assert (wide > 0.05).sum() > 1.3 * (base > 0.05).sum()
    # a half-size output is the same shadow, half the size
    half = contact_shadow(rig, track, i, width=160)
    assert half.shape == (90, 160)
    assert abs(half.mean() - shadow.render(i).mean()) < 0.1 * shadow.render(i).mean()

    from dataclasses import replace

    params = np.array(track.params)
    params[3] = np.nan
    scores = np.array(track.scores)
    scores[3] = 0.0
    reasons = list(track.reasons)
    reasons[3] = "not fitted"
    gap = replace(track, params=params, scores=scores, reasons=tuple(reasons))
    assert not np.any(ContactShadow(rig, gap).render(3))

    for bad in ({"strength": 1.5}, {"radius_m": 0}, {"falloff_m": -1}, {"spread": "x"}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            ShadowOptions(**bad)


def test_shadow_pass_in_the_exr(case, tmp_path):
    from walkswap.composite import composite_frame, pass_layers
    from walkswap.io import read_layers, write_layers

    shot, track, _rig, shadow = case
    s = shadow.render(0)
    plate = shot.plate
    comp = composite_frame(plate, np.zeros(plate.shape[:2] + (4,), np.float32), shadow=s)
    path = tmp_path / "walkswap.1001.exr"
    write_layers(path, pass_layers(composite=comp, cleanplate=plate, shadow=s))
    back = read_layers(path)
    assert "shadow.A" in back
    assert_allclose(back["shadow.A"], s, atol=1e-3)      # half float
    # a compositor redoes the composite from the passes
    cp = np.stack([back[f"cleanplate.{c}"] for c in "RGB"], axis=-1)
    rgb = np.stack([back[c] for c in "RGB"], axis=-1)
    assert_allclose(rgb, cp * (1 - back["shadow.A"][..., None]), atol=2e-3)
