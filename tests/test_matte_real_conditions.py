"""The adaptive matte under real conditions, scored against the true masks.

Shots from :mod:`walkswap.testing.conditions` (small, numpy-rendered): the
clean plate and its per-pixel noise come from the histogram-mode model run
over the shot, as in ``walkswap plate``; the matte is scored against the
walker's true coverage (at least half a pixel).
"""

from __future__ import annotations

import numpy as np
import pytest

from walkswap.background import HistogramModeBackground, build_plate, plate_noise
from walkswap.errors import InputError, PluginError
from walkswap.matte import (
    MatteOptions,
    MatteState,
    compute_matte,
    iter_mattes,
    read_noise,
    write_noise,
)
from walkswap.testing.conditions import condition_shot


def _plate(shot, model=None):
    model = model or HistogramModeBackground()
    frames = list(shot.frames())
    plate = build_plate(model, lambda: iter(frames))
    return plate, plate_noise(model, plate.shape)


def _score(shot, mattes):
    tp = fp = fn = 0
    for i, m in enumerate(mattes):
        t = shot.true_matte(i)
        tp += np.count_nonzero(m & t)
        fp += np.count_nonzero(m & ~t)
        fn += np.count_nonzero(~m & t)
    p, r = tp / max(1, tp + fp), tp / max(1, tp + fn)
    return p, r, 2 * p * r / max(p + r, 1e-12)


def _adaptive(shot, plate, noise, **options):
    return [m for _, m in iter_mattes(shot.frames(), plate, MatteOptions(**options),
                                      noise=noise)]


def _difference(shot, plate):
    return [compute_matte(f, plate) for _, f in shot.frames()]


@pytest.fixture(scope="module")
def low_contrast():
    # Clothing ~11 code values from the wall and floor, noise 4/255, +-3 % flicker,
    # and a patch of wall that changes every frame.
    shot = condition_shot(contrast=0.045, noise=4 / 255, flicker=0.03, busy=True, seed=1)
    return shot, *_plate(shot)


@pytest.fixture(scope="module")
def shadow_reflection():
    shot = condition_shot(noise=2 / 255, flicker=0.0, shadow=True, reflection=True, seed=2,
                          clothing={"shirt": (0.5, 0.1, 0.1), "trousers": (0.1, 0.15, 0.3)})
    return shot, *_plate(shot)


@pytest.fixture(scope="module")
def dark_trousers():
    shot = condition_shot(noise=2 / 255, flicker=0.0, floor=(0.6, 0.58, 0.55), shadow=True,
                          seed=3, clothing={"trousers": (0.03, 0.03, 0.033)})
    return shot, *_plate(shot)


def test_the_histogram_model_measures_the_noise(low_contrast):
    shot, plate, noise = low_contrast
    # Away from the walker's path and the busy patch the sensor noise is
    # 4 code values in sRGB: in linear units that is 4/255 times the slope.
    from walkswap.io.color import linear_to_srgb

    h, w = plate.shape[:2]

    def in_codes(rows, cols):
        p = plate[rows, cols]
        eps = 1e-3
        slope = (linear_to_srgb(p + eps) - linear_to_srgb(p - eps)) / (2 * eps)
        return np.median(noise[rows, cols] * slope) * 255

    quiet = in_codes(slice(int(0.05 * h), int(0.12 * h)), slice(int(0.05 * w), int(0.6 * w)))
    # 4 codes of noise plus the flicker's spread (up to 3 % of the value).
    assert 3.6 <= quiet <= 5.5
    # The busy patch (noise plus about 5 codes of wobble) is noisier, so it
    # takes a higher threshold.
    busy = in_codes(slice(int(0.05 * h), int(0.28 * h)), slice(int(0.72 * w), int(0.95 * w)))
    assert busy > 1.4 * quiet


def test_low_contrast_noise_and_flicker(low_contrast):
    shot, plate, noise = low_contrast
    p, r, f = _score(shot, _adaptive(shot, plate, noise))
    assert f >= 0.9, (p, r, f)
    assert p >= 0.95
    # The shot is hard for one global threshold (the issue measured F = 0.43).
    assert _score(shot, _difference(shot, plate))[2] < 0.5


def test_low_contrast_without_a_noise_model(low_contrast):
    # A background model that gives no noise: one level per frame and channel.
    shot, plate, _ = low_contrast
    p, r, f = _score(shot, _adaptive(shot, plate, None))
    assert f >= 0.88, (p, r, f)


def test_shadow_and_reflection_are_not_the_walker(shadow_reflection):
    shot, plate, noise = shadow_reflection
    assert sum(shot.shadow_mask(i).sum() for i in range(len(shot))) > 5000
    assert sum(shot.reflection_mask(i).sum() for i in range(len(shot))) > 2000
    p, r, _ = _score(shot, _adaptive(shot, plate, noise))
    assert p >= 0.95 and r >= 0.95, (p, r)
    # Without the suppression the shadow and the reflection join the matte.
    p_off, _, _ = _score(shot, _adaptive(shot, plate, noise, shadows=False, reflections=False))
    assert p_off < 0.85


def test_the_contact_line_is_found_under_the_feet(shadow_reflection):
    shot, plate, noise = shadow_reflection
    state = MatteState(plate, noise=noise)
    rows = []
    for i, (_, frame) in enumerate(shot.frames()):
        state.matte(frame)
        if shot.true_matte(i).sum() > 1500 and state.last["contact_row"] is not None:
            rows.append(state.last["contact_row"] - shot.contact_rows[i])
    assert len(rows) >= 15
    assert np.median(np.abs(rows)) <= 2.0


def test_dark_trousers_survive_the_shadow_test(dark_trousers):
    shot, plate, noise = dark_trousers

    def trouser_recall(mattes):
        hit = total = 0
        for i, m in enumerate(mattes):
            t = shot.part_mask(i, "trousers")
            hit += np.count_nonzero(m & t)
            total += np.count_nonzero(t)
        return hit / total

    on = _adaptive(shot, plate, noise)
    off = _adaptive(shot, plate, noise, shadows=False)
    assert trouser_recall(on) >= 0.97
    assert trouser_recall(on) >= trouser_recall(off) - 0.002
    p, r, _ = _score(shot, on)
    assert p >= 0.95 and r >= 0.95, (p, r)


def test_a_change_of_exposure_is_not_a_walker():
    rng = np.random.default_rng(0)
    plate = rng.uniform(0.05, 0.8, (120, 160, 3)).astype(np.float32)
    noise = np.full(plate.shape, 0.004, np.float32)
    frame = (plate * np.float32(1.3) + np.float32(0.01)
             + 0.004 * rng.standard_normal(plate.shape).astype(np.float32))
    assert not compute_matte(frame, plate, options=MatteOptions(), noise=noise).any()
    assert compute_matte(frame, plate).mean() > 0.2         # the plain difference matte
    state = MatteState(plate, noise=noise)
    state.matte(frame)
    np.testing.assert_allclose(state.last["gain"], 1.3, atol=0.01)


def test_noise_file_beside_the_plate(tmp_path):
    plate_path = tmp_path / "shot_plate.exr"
    plate_path.write_bytes(b"")
    noise = np.random.default_rng(1).uniform(0.001, 0.02, (8, 12, 3)).astype(np.float32)
    written = write_noise(plate_path, noise)
    assert written.endswith("shot_plate.noise.exr")
    np.testing.assert_allclose(read_noise(plate_path), noise, rtol=1e-6)
    assert read_noise(plate_path, (4, 4, 3)) is None           # another plate's size
    write_noise(plate_path, None)                               # a model without noise
    assert read_noise(plate_path) is None


class _BadNoise(HistogramModeBackground):
    name = "bad-noise"

    def noise(self):
        return -super().noise()


def test_bad_noise_from_a_model_is_a_plugin_error():
    shot = condition_shot(n_frames=6, width=48, height=36, noise=2 / 255, seed=4)
    model = _BadNoise()
    plate = build_plate(model, lambda: shot.frames())
    with pytest.raises(PluginError, match="noise\\(\\) returned negative"):
        plate_noise(model, plate.shape)
    one_pass = HistogramModeBackground(refine="center")
    build_plate(one_pass, lambda: shot.frames())
    assert plate_noise(one_pass) is None


@pytest.mark.parametrize("kwargs, message", [
    ({"method": "grabcut"}, "method: expected 'adaptive' or 'difference'"),
    ({"noise_k": 0}, "noise_k: expected a positive number"),
    ({"smooth_px": 40}, "smooth_px: expected an integer from 0 to 16"),
    ({"shadows": "yes"}, "shadows: expected true or false"),
    ({"shadow_range": (0.9, 0.5)}, "shadow_range: expected 0 < low < high < 1"),
])
def test_bad_adaptive_options_name_the_argument(kwargs, message):
    with pytest.raises(InputError, match=message):
        MatteOptions(**kwargs)


def test_job_file_matte_section(tmp_path):
    from walkswap.jobfile import _Checker, _matte

    c = _Checker("job.yaml", str(tmp_path))
    section = _matte(c, {"method": "adaptive", "noise_k": 6, "shadows": False})
    opts = section.options()
    assert opts.noise_k == 6.0 and opts.shadows is False and opts.reflections is True
    assert _matte(c, None).options() == MatteOptions()
    with pytest.raises(InputError, match="matte.method"):
        _matte(c, {"method": "magic"})
    with pytest.raises(InputError, match="matte.gain"):
        _matte(c, {"gain": 1})


def test_plate_writes_the_noise_and_matte_uses_it(tmp_path):
    from walkswap.cli import main
    from walkswap.io import write_image
    from walkswap.io.images import read_mask

    shot = condition_shot(n_frames=16, width=128, height=96, contrast=0.05, noise=3 / 255,
                          flicker=0.02, seed=5)
    for n, frame in shot.frames():
        write_image(tmp_path / f"f.{n:04d}.png", frame, bit_depth=8)
    plate = tmp_path / "plate.exr"
    assert main(["plate", str(tmp_path / "f.####.png"), "-o", str(plate), "-q"]) == 0
    noise = read_noise(plate)
    assert noise is not None and noise.shape == (96, 128, 3)
    assert 1.0 < np.median(noise) * 255 * 3 < 12.0      # a few code values, in linear units
    scores = {}
    for method in ("adaptive", "difference"):
        out = tmp_path / method
        out.mkdir()
        assert main(["matte", str(tmp_path / "f.####.png"), "--plate", str(plate),
                     "--method", method, "-o", str(out / "m.####.png"), "-q"]) == 0
        scores[method] = _score(shot, [read_mask(out / f"m.{n:04d}.png")
                                       for n in shot.frame_numbers])
    assert scores["adaptive"][0] >= 0.9
    assert scores["adaptive"][2] >= scores["difference"][2] + 0.2, scores
    assert main(["matte", str(tmp_path / "f.####.png"), "--plate", str(plate),
                 "--method", "magic", "-o", str(tmp_path / "x.####.png"), "-q"]) == 2


def test_a_darker_shadow_under_a_reflection_in_noise_and_flicker():
    # Shadows taking 65 % of the light, overlapping the reflection, noise
    # 4/255 and +-3 % flicker: the floor there is dimmed *and* mirrors the leg.
    shot = condition_shot(noise=4 / 255, flicker=0.03, shadow=True, reflection=True,
                          shadow_strength=0.65, seed=6,
                          clothing={"shirt": (0.5, 0.1, 0.1), "trousers": (0.1, 0.15, 0.3)})
    plate, noise = _plate(shot)
    p, r, _ = _score(shot, _adaptive(shot, plate, noise))
    assert p >= 0.95 and r >= 0.95, (p, r)
