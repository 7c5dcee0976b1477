"""Two people walking one after another: ../shared/realdata/outdoor/two_walkers.mp4.

A portrait phone clip (720x1280, 30 fps, 211 frames): the first walker
crosses in frames 28-112, the second in 113-201 (trees in the wind, hard
sun shadows).  No ground truth: the checks are that each walker gets a
track of its own, fitted where it is in the matte.
"""

import numpy as np
import pytest

pytestmark = [pytest.mark.realdata, pytest.mark.slow]


@pytest.fixture(scope="module")
def clip(shared):
    from walkswap.matte import compute_mattes
    from walkswap.io import open_sequence

    seq = open_sequence(str(shared("realdata", "outdoor", "two_walkers.mp4")))
    _plate, mattes = compute_mattes(seq)
    return seq, mattes


def _planted_slide(track) -> float:
    """Largest drift (m) of the planted ankle within one of the track's own
    stance intervals, over its fitted frames."""
    from walkswap.testing.scoring import stance_sliding

    stance = [None] * len(track.frames)
    for fh in track.gait["footholds"]:
        for i, f in enumerate(track.frames):
            if fh["frame_on"] <= f <= fh["frame_off"] and track.fitted[i]:
                stance[i] = fh["foot"]
    assert sum(s is not None for s in stance) >= 0.9 * track.fitted.sum()
    return stance_sliding(track.joints3d["ankle_l"], track.joints3d["ankle_r"], stance)


def test_each_walker_gets_a_track(clip):
    from walkswap.match.track import fit_walkers, model_silhouettes
    from walkswap.matte_refine import refine_matte

    seq, mattes = clip
    assert seq.fps == 30.0
    images = [img for _f, img in seq]
    spans = []
    for k, track in enumerate(fit_walkers(seq, mattes=mattes), start=1):
        w = track.walker
        assert w["index"] == k and w["count"] == 2
        rows = (track.frames >= w["first_frame"]) & (track.frames <= w["last_frame"])
        assert rows.sum() >= 60                       # about 3 s of walk each
        assert track.fitted[rows].mean() >= 0.9
        assert not track.fitted[~rows].any()          # the other walker is not this one
        assert track.setup.fps == 30.0
        # every frame with at least 30 % of the walker in the picture is fitted
        seen = track.visible_fraction >= 0.3
        assert seen.sum() >= 60 and track.fitted[seen].all()
        # the model's silhouette against the refined matte (measured 0.742
        # and 0.739; 0.719 and 0.726 against the difference matte)
        rows = np.flatnonzero(track.fitted)
        ious = []
        for i, model in zip(rows, model_silhouettes(track, rows=list(rows))):
            refined = refine_matte(images[i], mattes[i], model)
            ious.append((refined & model).sum() / max((refined | model).sum(), 1))
        assert np.mean(ious) >= 0.7
        # the planted foot stays put (measured 0.0 cm: the gait plan plants it)
        assert _planted_slide(track) <= 0.02
        spans.append((w["first_frame"], w["last_frame"]))
    (a0, a1), (b0, b1) = spans
    assert a1 < b0 + 5 and 20 <= a0 <= 35 and 190 <= b1 <= 205
