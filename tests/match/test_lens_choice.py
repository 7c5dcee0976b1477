"""The lens the walk does not show, chosen by the body model's fit (fit_walkers).

A level camera watching a side-on walk: the head and foot points fix the
camera only up to its focal length, so the estimate assumes a 60° lens.
The silhouettes still show the perspective; the track stage tries
``LENS_FACTORS`` times the assumed focal length and keeps the best fit.
"""

import math
from types import SimpleNamespace

import pytest

from walkswap.camera import Camera, default_focal_px

pytestmark = pytest.mark.slow

W, H = 640, 360


def _shot(make_case, hfov_deg, distance, seed):
    f = 0.5 * W / math.tan(math.radians(hfov_deg) / 2)
    cam = Camera(width=W, height=H, focal_px=f, principal=(W / 2.0, H / 2.0),
                 position=(0.0, 1.0, distance), look_at=(0.0, 1.0, 0.0))
    # 80 frames: the walk crosses most of the picture, where the perspective
    # of wide and long lenses differs (a walker kept near the centre shows
    # the lens too little to choose it)
    case = make_case(n_frames=80, width=W, height=H, direction_deg=0.0, motion="curves",
                     seed=seed, camera=cam)
    seq = SimpleNamespace(frames=[int(x) for x in case.frames], pattern="lens.####.exr",
                          fps=25.0)
    return case, seq


@pytest.mark.parametrize("hfov_deg, distance", [(24.0, 12.0), (60.0, 4.8)])
def test_the_fit_chooses_the_lens_the_walk_does_not_show(make_case, hfov_deg, distance):
    from walkswap.match.track import LENS_FACTORS, fit_walkers

    case, seq = _shot(make_case, hfov_deg, distance, seed=7)
    (track,) = fit_walkers(seq, mattes=case.mattes)
    est = track.setup.extra["camera_estimate"]
    f0 = default_focal_px(W, H)  # the assumed 60 degrees
    f = track.setup.camera.focal_px
    assert min(LENS_FACTORS) < 2.5 < max(LENS_FACTORS)
    if hfov_deg < 30:
        # 24 degrees is 2.7 x the assumed focal length: the fit leaves the
        # assumed lens for a long one (measured: quick-fit IoU 0.784 at 1 x,
        # 0.817 at 2 x, 0.817 at 3 x)
        assert est["focal_source"] == "silhouette fit"
        assert 1.9 * f0 < f < 3.1 * f0
        assert any("chosen by the body model's fit" in n for n in track.summary["warnings"])
        assert not est["reliable"]
    else:
        # the assumed lens is the true one: it stays (0.829 against 0.822 at
        # 0.8 x and 1.4 x)
        assert f == pytest.approx(f0, rel=0.02)
        assert est["focal_source"] == "assumed"
    assert track.fitted.mean() > 0.9
