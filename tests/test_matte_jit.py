"""The adaptive matte's compiled front end and its boxes equal the numpy reference.

The compiled loops (walkswap/_matte_jit.py) must give the numpy path's bits,
and the steps that now look only at the box around the walker (the shadow
tests, the hysteresis, the clean-up, the edge refinement) the whole frame's
results.  Both are checked on shots with what makes each step work: sensor
noise, flicker (the gain), shadows and a floor reflection, NaN and infinite
pixels in frame and plate.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

import walkswap.matte as matte_mod
from walkswap.background import HistogramModeBackground, build_plate, plate_noise
from walkswap.matte import MatteOptions, MatteState
from walkswap.testing.conditions import condition_shot

jit = pytest.importorskip("walkswap._matte_jit", reason="numba is not installed")


def _shot(**kw):
    shot = condition_shot(n_frames=24, width=160, height=120, **kw)
    model = HistogramModeBackground()
    frames = [f for _, f in shot.frames()]
    plate = build_plate(model, lambda: iter(enumerate(frames)))
    return shot, frames, plate, plate_noise(model, plate.shape)


@pytest.fixture(scope="module")
def shadowed():
    return _shot(noise=4 / 255, flicker=0.03, shadow=True, reflection=True, seed=6,
                 clothing={"shirt": (0.5, 0.1, 0.1), "trousers": (0.1, 0.15, 0.3)})


def _broken(frames, plate, seed=0, values=(np.nan, np.inf, -np.inf)):
    """Copies with NaN and infinite pixels in some frames and NaN in the plate."""
    rng = np.random.default_rng(seed)
    out = []
    for i, f in enumerate(frames):
        f = f.copy()
        if i % 3 == 1:
            for value in values:
                ys = rng.integers(0, f.shape[0], 40)
                xs = rng.integers(0, f.shape[1], 40)
                f[ys, xs, rng.integers(0, 3, 40)] = value
        out.append(f)
    plate = plate.copy()
    plate[5:9, 20:30, 1] = np.nan
    return out, plate


def _fronts(frame, plate, noise, opts):
    state = MatteState(plate, noise=noise, options=opts)
    shot = matte_mod._ShotArrays(state.plate, state.noise, opts.noise_floor)
    ref = matte_mod._front_numpy(frame, state.plate, state.valid, state.noise, opts)
    new = matte_mod._front_jit(jit, frame, shot, state.valid, opts)
    return ref, new


@pytest.mark.parametrize("with_noise", [True, False], ids=["noise model", "frame's noise"])
@pytest.mark.parametrize("gain", [True, False])
def test_the_compiled_front_end_gives_the_numpy_bits(shadowed, gain, with_noise):
    # Without a noise model (plates of the median, MOG2... models) each
    # frame's noise level is estimated from the frame; in a plate with NaN
    # pixels that level is NaN, on both paths alike.
    _, frames, plate, noise = shadowed
    frames, plate = _broken(frames, plate)
    noise = noise if with_noise else None
    opts = MatteOptions(gain=gain)
    for frame in frames[:6]:
        ref, new = _fronts(frame, plate, noise, opts)
        # assert_array_equal treats NaN as equal to NaN, as the bits are.
        np.testing.assert_array_equal(np.moveaxis(ref.z, 2, 0), new.z)
        for name in ("zr", "absz", "adelta", "finite", "gain", "offset"):
            np.testing.assert_array_equal(getattr(ref, name), getattr(new, name), err_msg=name)
        for a, b in zip(ref.region(10, 90, 30, 120), new.region(10, 90, 30, 120)):
            np.testing.assert_array_equal(a, b)
    assert not ref.finite.all()  # the broken pixels were there


def _mattes(frames, plate, noise, monkeypatch, *, compiled):
    with monkeypatch.context() as m:
        if not compiled:
            m.setattr(matte_mod, "_load_jit", lambda: None)
        state = MatteState(plate, noise=noise)
        out = [state.matte(f) for f in frames]
        return out, state.last


@pytest.mark.parametrize("with_noise", [True, False], ids=["noise model", "frame's noise"])
def test_mattes_equal_with_and_without_numba(shadowed, monkeypatch, with_noise):
    shot, frames, plate, noise = shadowed
    noise = noise if with_noise else None
    # (-inf, which nan_to_num makes the most negative float, overflows the
    # reflection test's squares: the front end's test has it.)
    frames, plate = _broken(frames, plate, seed=1, values=(np.nan, np.inf))
    ref, ref_last = _mattes(frames, plate, noise, monkeypatch, compiled=False)
    new, new_last = _mattes(frames, plate, noise, monkeypatch, compiled=True)
    for i, (a, b) in enumerate(zip(ref, new)):
        assert np.array_equal(a, b), f"frame {i}: {np.count_nonzero(a != b)} pixels differ"
    assert ref_last == new_last
    # And the mattes are the walker's, not empty: every step ran.
    true = shot.true_matte(len(frames) // 2)
    mid = ref[len(frames) // 2]
    assert np.count_nonzero(mid & true) > 0.8 * np.count_nonzero(true)


def _hysteresis_whole_frame(strong, weak, min_seed):
    n, labels = cv2.connectedComponents((weak | strong).astype(np.uint8), connectivity=8)
    counts = np.bincount(labels[strong], minlength=n)
    keep = counts >= max(1, min_seed)
    keep[0] = False
    return keep[labels]


def test_the_boxed_steps_equal_their_whole_frame_versions():
    rng = np.random.default_rng(3)
    opts = MatteOptions()
    for trial in range(20):
        h, w = 90 + trial, 130
        weak = np.zeros((h, w), bool)
        for _ in range(4):  # blobs, some touching the border
            y, x = rng.integers(0, h), rng.integers(0, w)
            weak[max(0, y - 9):y + rng.integers(3, 20), max(0, x - 7):x + rng.integers(2, 15)] = True
        weak &= rng.random((h, w)) < 0.9
        strong = weak & (rng.random((h, w)) < 0.05)
        assert np.array_equal(matte_mod._hysteresis(strong, weak, 3),
                              _hysteresis_whole_frame(strong, weak, 3))
        assert np.array_equal(matte_mod._clean(weak, opts),
                              matte_mod._clean_box(weak, opts, weak.size))
        n, _, stats, _ = cv2.connectedComponentsWithStats(weak.astype(np.uint8), connectivity=8)
        i = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        x, y, bw, bh = stats[i, :4]
        assert matte_mod._main_box(weak) == (y, y + bh, x, x + bw)
    assert matte_mod._main_box(np.zeros((10, 10), bool)) is None


def test_the_shadow_tests_in_a_box_equal_the_whole_frame(shadowed):
    _, frames, plate, noise = shadowed
    opts = MatteOptions()
    f = frames[12]
    sigma = np.maximum(noise, 1e-3).astype(np.float32)
    full = matte_mod._shadow_pixels(f, plate, sigma, opts, 2)
    y0, y1, x0, x1 = 30, 110, 0, 70  # touches the left border
    r = 2
    part = matte_mod._shadow_pixels(f[y0:y1, x0:x1], plate[y0:y1, x0:x1],
                                    sigma[y0:y1, x0:x1], opts, r)
    for a, b in zip(full, part):
        assert np.array_equal(a[y0 + r:y1 - r, x0:x1 - r], b[r:-r, :-r])
