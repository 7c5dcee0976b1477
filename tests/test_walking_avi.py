"""Plate, matte and tracking on real footage: ../shared/realdata/walking/walking.avi.

A real side-view walk (320x240 MJPEG, 156 frames; the walker is in frames
35-115, right to left).  No ground-truth masks: the frames before the walker
enters show the true background, which is what the clean plate must equal.
"""

import numpy as np
import pytest

pytestmark = [pytest.mark.realdata, pytest.mark.slow]


@pytest.fixture(scope="module")
def walking(shared):
    from walkswap.io import open_sequence

    path = shared("realdata", "walking", "walking.avi")
    seq = open_sequence(str(path))
    frames = {f: img for f, img in seq}
    return seq, frames


@pytest.fixture(scope="module")
def plate_and_mattes(walking):
    from walkswap.background import build_plate
    from walkswap.background.histogram import HistogramModeBackground
    from walkswap.matte import compute_matte

    seq, frames = walking
    plate = build_plate(HistogramModeBackground(), lambda: iter(frames.items()))
    mattes = np.stack([compute_matte(img, plate) for img in frames.values()])
    return plate, mattes


def _psnr(a, b, mask):
    from walkswap.io.color import linear_to_srgb

    d = linear_to_srgb(np.clip(a, 0, 1)) - linear_to_srgb(np.clip(b, 0, 1))
    mse = float(np.mean(d[mask] ** 2))
    return 10 * np.log10(1.0 / mse)


def test_plate_has_no_trace_of_the_walker(walking, plate_and_mattes):
    seq, frames = walking
    plate, mattes = plate_and_mattes
    empty = np.mean([frames[f] for f in range(1, 31)], axis=0)   # before the walker
    crossed = mattes[40:110].any(axis=0)
    assert crossed.sum() > 2000        # the walker really crossed these pixels
    # over the pixels the walker crossed the plate equals the empty room
    assert _psnr(plate, empty, crossed) >= 30.0


def test_mattes_find_the_walker_only_when_present(walking, plate_and_mattes):
    seq, frames = walking
    _, mattes = plate_and_mattes
    area = mattes.reshape(len(mattes), -1).sum(axis=1)
    numbers = np.array(list(frames))
    inside = (numbers >= 45) & (numbers <= 105)
    assert np.all(area[inside] > 1500)                       # ~137 px tall walker
    assert np.all(area[numbers <= 25] < 50)                  # empty room
    assert np.all(area[numbers >= 135] < 50)


def test_track_walking_avi(walking, plate_and_mattes):
    from walkswap.camera import complete_setup
    from walkswap.match.track import fit_track

    seq, frames = walking
    _, mattes = plate_and_mattes
    setup, notes = complete_setup(None, mattes, width=320, height=240)
    track = fit_track(mattes, list(frames), setup)
    fitted = np.isfinite(track.params[:, 0])
    numbers = track.frames
    assert fitted[(numbers >= 45) & (numbers <= 105)].all()
    assert not fitted[numbers <= 25].any() and not fitted[numbers >= 135].any()
    assert np.mean(track.scores[fitted]) >= 0.65
    # position advances monotonically along the estimated walking line
    q = track.params[fitted, 0]
    assert np.all(np.diff(q) > -0.02)
    # the legs alternate: at least 5 footholds, left and right in turn
    feet = [f["foot"] for f in track.gait["footholds"]]
    assert len(feet) >= 5 and all(a != b for a, b in zip(feet, feet[1:]))
    # a walking cycle of 0.8-1.5 s at 25 fps
    assert 20 <= track.gait["period_frames"] <= 38


def test_entering_and_leaving_frames_are_fitted(walking, plate_and_mattes):
    """Frames 37-115, the walker walking in and out of the picture included.

    The track stage as ``walkswap track`` runs it (:func:`fit_shot`: the
    camera estimated, and the lens the walk does not show chosen by the
    body model's fit), scored against the refined matte (issue 12).
    """
    from walkswap.match.track import fit_shot, model_silhouettes
    from walkswap.matte_refine import refine_matte

    seq, frames = walking
    _, mattes = plate_and_mattes
    track = fit_shot(seq, mattes=mattes)
    numbers = track.frames
    span = (numbers >= 37) & (numbers <= 115)
    assert track.fitted[span].all(), numbers[span & ~track.fitted]
    # the walker is cut by the image border at both ends of the walk
    vis = track.visible_fraction
    assert vis[numbers == 37][0] < 0.6 and vis[numbers == 115][0] < 0.6
    assert np.all(vis[(numbers >= 50) & (numbers <= 100)] > 0.99)
    partly = [i for i in np.flatnonzero(span) if "partly_outside" in track.flags[i]]
    assert len(partly) >= 10 and all(vis[i] < 0.99 for i in partly)
    assert all(track.reasons[i] is None for i in partly)
    # frames before the walker comes in are "no person"
    assert all(track.reasons[i] == "no person" for i in np.flatnonzero(numbers <= 30))
    models = list(model_silhouettes(track))
    refined = [refine_matte(img, m, s) for img, m, s in zip(frames.values(), mattes, models)]

    def ious(against):
        return np.array([(m & s).sum() / max((m | s).sum(), 1)
                         for m, s in zip(against, models)])

    # measured 0.809 against the refined matte, 0.806 against the difference
    # matte, entering and leaving frames 0.77.  0.775 (difference matte)
    # before the feet stayed on the floor and the lens was chosen; with the
    # lens chosen among 0.8-2 x the assumed one, 0.810, then 0.796 once the
    # camera estimate modelled the head top as the top of the head's outline
    # (the camera moved 6 % in height, inside its own +-20 %): the fit's
    # quick IoU still rose at 2 x, the edge of that range.  This clip's lens
    # is about 23 degrees wide (3 x): 0.809.
    entering = span & (vis < 0.9)
    assert ious(refined)[span].mean() >= 0.8
    assert ious(mattes)[span].mean() >= 0.795
    assert ious(refined)[entering].mean() >= 0.74
