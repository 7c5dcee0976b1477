"""The compiled histogram kernels give the numpy path's plate, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_array_equal

import walkswap.background.histogram as histogram
from walkswap.background import HistogramModeBackground, MedianBackground, build_plate

jit = histogram._load_jit()
pytestmark = pytest.mark.skipif(jit is None, reason="numba is not installed (numpy path only)")


def hard_samples(seed, t=70, h=12, w=16, bins=32, range_max=1.0):
    """A noisy background, a crossing walker, and the values that test a quantiser.

    Some pixels sit exactly on bin edges (the first float32 of a bin and the
    last one below it), some are negative, HDR, infinite or NaN; NaN only in
    the first rows, away from the end of the frame where cv2's scalar loop
    bins NaN differently from its vector loop.
    """
    rng = np.random.default_rng(seed)
    background = rng.uniform(0.0, 0.9 * range_max, (h, w, 3))
    frames = background + 0.01 * range_max * rng.standard_normal((t, h, w, 3))
    for i in range(t):
        x = (i * w) // t
        frames[i, 3:9, max(0, x - 2):x + 1] = rng.uniform(0.0, range_max, 3)
    frames = frames.astype(np.float32)
    lower, _upper = HistogramModeBackground(bins=bins, range_max=range_max)._bin_bounds()
    edges = np.concatenate([lower[1:], np.nextafter(lower[1:], np.float32(-np.inf))])
    # pixels of row 9 and 10 take edge values, each its own mix over time
    for i in range(t):
        frames[i, 9:11].reshape(-1)[:] = rng.choice(edges, 2 * w * 3)
    frames[::3, 11, :4] = -0.02 * range_max
    frames[1::4, 11, 4:8] = 5.0 * range_max
    frames[2::9, 11, 8:10] = np.inf
    frames[5::7, 11, 10:12] = -np.inf
    frames[::2, 0, :3] = np.nan          # mostly NaN: the plate falls back to a bin centre
    frames[3::11, 1, :5] = np.nan        # a few NaN among real values
    return frames


def plates(model_cls, samples, monkeypatch, **options):
    frames = lambda: enumerate(samples)  # noqa: E731
    model = model_cls(**options)
    compiled = build_plate(model, frames)
    with monkeypatch.context() as m:
        m.setattr(histogram, "_load_jit", lambda: None)
        reference_model = model_cls(**options)
        reference = build_plate(reference_model, frames)
        assert reference_model._jit is None
    return model, compiled, reference


@pytest.mark.parametrize("model_cls", [HistogramModeBackground, MedianBackground])
@pytest.mark.parametrize("options", [{}, {"bins": 64}, {"refine": "center"},
                                     {"bins": 255, "range_max": 4.0}, {"threads": 2}])
def test_compiled_plate_equals_the_numpy_plate(model_cls, options, monkeypatch):
    samples = hard_samples(7, bins=options.get("bins", 32),
                           range_max=options.get("range_max", 1.0))
    model, compiled, reference = plates(model_cls, samples, monkeypatch, **options)
    assert model._jit is not None, "the compiled path was not taken"
    assert_array_equal(compiled, reference)
    assert np.isfinite(compiled).all()


def test_long_shot_with_batches_and_a_lingering_walker(monkeypatch):
    # More frames than a batch holds, a walker who stands still for a third of
    # the shot (so the hot bins swap), and a background that changes half-way.
    rng = np.random.default_rng(11)
    t, h, w = 150, 10, 9
    background = rng.uniform(0.02, 0.9, (h, w, 3)).astype(np.float32)
    samples = np.repeat(background[None], t, axis=0)
    samples += np.float32(0.02) * rng.standard_normal(samples.shape, dtype=np.float32)
    samples[:50, 2:6, 2:5] = (0.8, 0.2, 0.1)
    samples[80:, 7:, :] = 0.4
    monkeypatch.setattr(histogram, "_MAX_BATCH", 8)
    for model_cls in (HistogramModeBackground, MedianBackground):
        model, compiled, reference = plates(model_cls, samples, monkeypatch)
        assert model._jit is not None
        assert_array_equal(compiled, reference)


def test_no_jit_environment_variable_keeps_the_numpy_path(monkeypatch):
    monkeypatch.setenv(histogram.NO_JIT_ENV, "1")
    histogram._load_jit.cache_clear()
    try:
        model = HistogramModeBackground()
        build_plate(model, lambda: enumerate(np.full((3, 4, 5, 3), 0.3, np.float32)))
        assert model._jit is None
    finally:
        histogram._load_jit.cache_clear()


def test_a_quantiser_that_disagrees_is_not_used(monkeypatch):
    class Off:
        def __getattr__(self, name):
            return getattr(jit, name)

        @staticmethod
        def quantise(x, out, alpha, top):
            jit.quantise(x, out, alpha, top)
            out[0] = (out[0] + 1) % (top + 1)

    monkeypatch.setattr(histogram, "_load_jit", lambda: Off())
    model = HistogramModeBackground()
    plate = build_plate(model, lambda: enumerate(np.full((3, 4, 5, 3), 0.3, np.float32)))
    assert model._jit is None
    np.testing.assert_allclose(plate, 0.3, rtol=1e-6)


@pytest.mark.parametrize("model_cls", [HistogramModeBackground, MedianBackground])
@pytest.mark.parametrize("options", [{}, {"bins": 64}, {"threads": 2}])
def test_compiled_noise_equals_the_numpy_noise(model_cls, options, monkeypatch):
    """The adaptive matte's per-pixel noise, gathered in the same refining pass."""
    samples = hard_samples(11, bins=options.get("bins", 32))
    frames = lambda: enumerate(samples)  # noqa: E731
    model = model_cls(**options)
    build_plate(model, frames)
    with monkeypatch.context() as m:
        m.setattr(histogram, "_load_jit", lambda: None)
        reference = model_cls(**options)
        build_plate(reference, frames)
    assert model._jit is not None and reference._jit is None
    noise, expected = model.noise(), reference.noise()
    assert expected is not None and expected.shape == samples.shape[1:]
    np.testing.assert_allclose(noise, expected, rtol=1e-5, atol=1e-7)
    # rows 2-8 hold only the background's own noise (0.01) and the walker:
    # the window's spread is that noise
    assert 0.005 < float(np.median(expected[2:9])) < 0.02
