"""End to end on a rendered 1280x720 walk: clean-plate PSNR and matte F-measure.

The acceptance numbers of the plate and matte stage: PSNR >= 40 dB against
the true background over the pixels the walker crossed, and a pooled matte
F-measure >= 0.95 against the true mattes, on a shot of 100 frames where
the walker never stands still.
"""

from __future__ import annotations

import numpy as np
import pytest

from walkswap.background import HistogramModeBackground, MedianBackground, build_plate
from walkswap.errors import RenderError
from walkswap.matte import MatteOptions, iter_mattes

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def shot():
    synthetic = pytest.importorskip("walkswap.testing.synthetic")
    try:
        rendered = synthetic.synthetic_walker(n_frames=100, width=1280, height=720)
    except RenderError as exc:  # no EGL / OpenGL on this machine
        pytest.skip(f"cannot render the synthetic shot: {exc}")
    with rendered:
        frames = list(rendered.frames())
        truth = np.stack([rendered.true_matte(n) for n, _ in frames])
        plate = rendered.plate
    return frames, truth, plate


def psnr(a, b):
    return 10.0 * np.log10(1.0 / np.mean((np.asarray(a, np.float64) - b) ** 2))


@pytest.mark.parametrize("model_cls", [HistogramModeBackground, MedianBackground])
def test_clean_plate_psnr_over_the_walkers_path(shot, model_cls):
    frames, truth, true_plate = shot
    plate = build_plate(model_cls(), lambda: iter(frames))
    crossed = truth.any(axis=0)
    assert crossed.mean() > 0.1  # the walk covers a real part of the frame
    assert psnr(plate[crossed], true_plate[crossed]) >= 40.0


def test_matte_f_measure(shot):
    frames, truth, _ = shot
    plate = build_plate(HistogramModeBackground(), lambda: iter(frames))
    tp = fp = fn = 0
    for (number, matte), gt in zip(iter_mattes(iter(frames), plate, MatteOptions()), truth):
        tp += np.count_nonzero(matte & gt)
        fp += np.count_nonzero(matte & ~gt)
        fn += np.count_nonzero(~matte & gt)
    precision, recall = tp / (tp + fp), tp / (tp + fn)
    f_measure = 2 * precision * recall / (precision + recall)
    assert f_measure >= 0.95, (precision, recall)
